"""Run a compositor node group on numpy arrays (tests, benchmarks, batch checks).

A scratch scene gets a compositor tree made of Image nodes (one per array input),
the group node and the output; with no Render Layers node the compositor runs
without rendering the scene. The result is written as an uncompressed 32-bit EXR
and read back. Arrays are ``(H, W, C)`` float32 with row 0 the bottom row
(Blender's pixel order, as in the numpy core); 2-D arrays (depth, weights) go in
through the red channel.
"""

import os
import tempfile
import time

import bpy
import numpy as np

from .. import compat


def _image(name, array):
    arr = np.asarray(array, np.float32)
    if arr.ndim == 2:
        arr = arr[..., None]
    h, w, c = arr.shape
    rgba = np.ones((h, w, 4), np.float32)
    if c == 1:
        rgba[..., :3] = arr
    else:
        rgba[..., :c] = arr
    img = bpy.data.images.new(name, w, h, alpha=True, float_buffer=True)
    img.colorspace_settings.is_data = True
    img.pixels.foreach_set(rgba.ravel())
    return img


def _read_exr(path):
    img = bpy.data.images.load(path)
    try:
        w, h = img.size
        out = np.empty(w * h * 4, np.float32)
        img.pixels.foreach_get(out)
        return out.reshape(h, w, 4)
    finally:
        bpy.data.images.remove(img)


class Scratch:
    """A scratch scene with a compositor tree; removes everything it made on close."""

    def __init__(self, width, height):
        self.scene = bpy.data.scenes.new("RTFX scratch")
        self.scene.render.resolution_x = width
        self.scene.render.resolution_y = height
        self.scene.render.resolution_percentage = 100
        compat.set_exr(self.scene.render.image_settings, codec="NONE", depth="32")
        self.tree = compat.compositor_tree(self.scene)
        self.images = []
        self.folder = tempfile.mkdtemp(prefix="rtfx-run-")

    def source(self, name, array):
        """An output socket carrying ``array``."""
        img = _image(f"rtfx in {name}", array)
        self.images.append(img)
        node = self.tree.nodes.new("CompositorNodeImage")
        node.image = img
        if np.asarray(array).ndim == 2:
            sep = self.tree.nodes.new("CompositorNodeSeparateColor")
            self.tree.links.new(node.outputs["Image"], sep.inputs[0])
            return sep.outputs[0]
        return node.outputs["Image"]

    def group(self, group, inputs):
        """Add a group node fed from ``inputs`` (name -> array or number)."""
        node = self.tree.nodes.new(compat.group_node_type(compat.COMPOSITOR))
        node.node_tree = group
        for name, value in inputs.items():
            sock = compat.find_socket(node.inputs, name)
            if isinstance(value, np.ndarray):
                self.tree.links.new(self.source(name, value), sock)
            else:
                sock.default_value = value
        return node

    def render(self):
        """Composite once; returns ``(array (H, W, 4), seconds of the render call)``."""
        path = os.path.join(self.folder, "out.exr")
        self.scene.render.filepath = path
        start = time.perf_counter()
        bpy.ops.render.render(write_still=True, scene=self.scene.name)
        seconds = time.perf_counter() - start
        return _read_exr(path), seconds

    def close(self):
        tree = self.tree if compat.IS_5X else None
        for img in self.images:
            bpy.data.images.remove(img)
        bpy.data.scenes.remove(self.scene)
        if tree is not None:
            bpy.data.node_groups.remove(tree)
        for name in os.listdir(self.folder):
            os.remove(os.path.join(self.folder, name))
        os.rmdir(self.folder)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def run_group(group, inputs, *, output="Image", size=None):
    """Composite ``group`` with ``inputs`` (socket name -> array or number) and return
    its ``output`` as an ``(H, W, 4)`` array. size: ``(width, height)``; default the
    size of the first array input."""
    if size is None:
        first = next(v for v in inputs.values() if isinstance(v, np.ndarray))
        size = (first.shape[1], first.shape[0])
    with Scratch(*size) as scratch:
        node = scratch.group(group, inputs)
        scratch.tree.links.new(
            compat.find_socket(node.outputs, output), compat.output_socket(scratch.tree)
        )
        return scratch.render()[0]
