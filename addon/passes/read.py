"""Read render passes from files into numpy: multilayer EXRs (split through a
compositor Image node, because bpy reads a multilayer EXR's pixels as empty),
single-layer EXRs and plain images.

Arrays come back in Blender's pixel order (row 0 is the bottom row, as the numpy
core expects), float32, linear scene-referred: float files are
linear already; 8-bit files tagged sRGB are decoded with the sRGB curve.
"""

import os
import tempfile

import numpy as np

from .. import compat
from .enable import PASSES
from .exr_check import check, is_exr


class ExrHeader:
    """What RTFX needs from an OpenEXR header: size, and the channels by layer.

    layers: ``{"ViewLayer.Combined": ["R", "G", "B", "A"], ...}``; channels
    without a dot (single-layer files) are under ``""``.
    """

    def __init__(self, width, height, channels):
        self.width, self.height, self.channels = width, height, channels
        self.layers = {}
        for name in channels:
            prefix, _, comp = name.rpartition(".")
            self.layers.setdefault(prefix, []).append(comp)

    @property
    def multilayer(self):
        return any(self.layers) and "" not in self.layers

    def passes(self):
        """``{view_layer: {pass_name, ...}}`` of a multilayer file (Blender names
        layers ``ViewLayer.Pass``; multiview files ``ViewLayer.Pass.View``)."""
        out = {}
        for prefix in self.layers:
            if not prefix:
                continue
            layer, _, pass_name = prefix.partition(".")
            out.setdefault(layer, set()).add(pass_name.split(".")[0] if pass_name else layer)
        return out


def read_exr_header(path):
    """The structure of the OpenEXR file ``path``, checked against its size (see
    :mod:`.exr_check`), as an :class:`ExrHeader`; ValueError if it is not sound.

    Multi-part files (Blender 5 writes one part per pass) have their channels
    collected over all parts."""
    exr = check(path)
    part = exr.parts[0]
    channels = [c.name for p in exr.parts for c in p.channels]
    return ExrHeader(part.width, part.height, channels)


def _srgb_to_linear(x):
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).astype(np.float32)


def load_pixels(path):
    """An image file as ``(H, W, C)`` float32, row 0 at the bottom, linear.

    Raises ValueError when Blender cannot read it as an image."""
    import bpy

    try:
        image = bpy.data.images.load(os.path.abspath(path), check_existing=False)
    except RuntimeError as exc:
        raise ValueError(f"{path}: not an image Blender can read ({exc})") from None
    try:
        width, height = image.size
        channels = image.channels
        if width == 0 or height == 0 or channels == 0:
            raise ValueError(f"{path}: not an image Blender can read (no pixels)")
        flat = np.empty(width * height * channels, np.float32)
        image.pixels.foreach_get(flat)
        pixels = flat.reshape(height, width, channels)
        if not image.is_float and image.colorspace_settings.name == "sRGB":
            pixels = np.concatenate(
                [_srgb_to_linear(pixels[..., :3]), pixels[..., 3:]], axis=-1
            ) if channels >= 3 else _srgb_to_linear(pixels)
        return np.ascontiguousarray(pixels, dtype=np.float32)
    finally:
        bpy.data.images.remove(image)


def _pick_layer(header):
    """The view layer of a multilayer file that holds a Combined pass (the first one)."""
    layers = header.passes()
    for layer, names in layers.items():
        if "Combined" in names and layer != "Composite":
            return layer, names
    for layer, names in layers.items():
        if "Combined" in names:
            return layer, names
    raise ValueError("no view layer with a Combined pass")


def available(path):
    """The chain passes the file ``path`` holds, as a set of names (``image``,
    ``depth``, ``glare_weight``, ``normal``)."""
    if not is_exr(path):
        return {"image"}
    header = read_exr_header(path)
    if not header.multilayer:
        return {"image"}
    _, names = _pick_layer(header)
    return {chain for chain, p in PASSES.items() if p.socket in names}


def split_exr(path, wanted, *, header=None):
    """Read the chain passes ``wanted`` from the multilayer EXR ``path``.

    Blender cannot hand out a multilayer file's pixels, so each pass goes through
    a temporary scene whose compositor tree is just an Image node wired to the
    output: such a tree composites without rendering anything. Each pass is written
    as a single-layer float EXR in a temporary folder and loaded. The temporary
    scene, tree, images and files are removed afterwards.
    Returns ``{pass: array}``: ``(H, W, 4)`` for the image, ``(H, W)`` for scalars.
    """
    import bpy

    header = header or read_exr_header(path)
    layer, names = _pick_layer(header)
    for name in wanted:
        if PASSES[name].socket not in names:
            raise ValueError(f"{path}: no {PASSES[name].socket} pass in view layer {layer!r}")
    scene = bpy.data.scenes.new(".rtfx-split")
    image = bpy.data.images.load(os.path.abspath(path), check_existing=False)
    tree = None
    try:
        tree = compat.compositor_tree(scene)
        node = tree.nodes.new("CompositorNodeImage")
        node.image = image
        if len(header.passes()) > 1:
            node.layer = layer
        scene.render.resolution_x, scene.render.resolution_y = header.width, header.height
        scene.render.resolution_percentage = 100
        scene.render.use_compositing = True
        scene.render.use_sequencer = False
        compat.set_exr(scene.render.image_settings, multilayer=False, codec="NONE", depth="32")
        target = compat.output_socket(tree)
        out = {}
        with tempfile.TemporaryDirectory(prefix="rtfx-split-") as folder:
            for name in wanted:
                for link in list(tree.links):
                    tree.links.remove(link)
                tree.links.new(compat.find_socket(node.outputs, PASSES[name].socket), target)
                scene.render.filepath = os.path.join(folder, f"{name}.exr")
                bpy.ops.render.render(write_still=True, scene=scene.name)
                pixels = load_pixels(scene.render.filepath)
                out[name] = _shape_pass(name, pixels)
        return out
    finally:
        is_group = tree is not None and compat.IS_5X
        bpy.data.scenes.remove(scene)
        if is_group and tree.users == 0:
            bpy.data.node_groups.remove(tree)
        bpy.data.images.remove(image)


def _shape_pass(name, pixels):
    channels = PASSES[name].channels
    if channels == 1:
        return np.ascontiguousarray(pixels[..., 0])
    return np.ascontiguousarray(pixels[..., :channels])


def read_inputs(path, needed):
    """The chain passes ``needed`` (names) read from ``path``: a multilayer EXR
    (with Depth and the ``rtfx_luminance`` AOV as the chain needs), a single-layer
    EXR or any image Blender reads (colour only).

    Raises ValueError, before reading any pixels, when the file is missing, is not
    an image, or lacks a needed pass (naming the pass)."""
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file")
    needed = list(needed)
    if is_exr(path):
        header = read_exr_header(path)
        if header.multilayer:
            have = available(path)
            for name in needed:
                if name not in have:
                    raise ValueError(
                        f"{path}: has no {PASSES[name].socket} pass, which the chain needs "
                        f"for {name!r} (has: {', '.join(sorted(have))})"
                    )
            return split_exr(path, needed, header=header)
    missing = [n for n in needed if n != "image"]
    if missing:
        raise ValueError(
            f"{path}: a single-layer image holds colour only; the chain also needs "
            f"{', '.join(missing)} (use a multilayer EXR with those passes)"
        )
    pixels = load_pixels(path)
    if pixels.shape[2] < 3:
        pixels = np.repeat(pixels[..., :1], 3, axis=2)
    return {"image": np.ascontiguousarray(pixels[..., :4])}
