"""Render one frame with only the passes the chain needs and read them back.

The frame is rendered with the scene's own engine and camera into a multilayer
EXR in a temporary folder (compositing and the sequencer off, so the file holds
the raw passes; or, asked to keep the scene's compositor, its result as the
image), checked to be whole, then split into arrays
(:func:`addon.passes.read.split_exr`).
Everything changed on the scene (output path and format, pass switches, the
current frame) is restored afterwards.
"""

import contextlib
import os
import shutil
import time

from .. import compat
from .enable import only_passes
from .exr_check import check
from .read import split_exr

#: The layer of a multilayer render that holds the compositor's result.
COMPOSITE_LAYER = "Composite"

_IMAGE_SETTINGS = (
    "media_type",  # before file_format: it decides which formats are allowed
    "file_format",
    "color_mode",
    "color_depth",
    "exr_codec",
    "compression",
    "quality",
    "use_preview",
)


@contextlib.contextmanager
def saved_output(scene):
    """Restore the scene's output path, format and post-processing switches on exit."""
    render = scene.render
    settings = render.image_settings
    keep_render = {
        k: getattr(render, k) for k in ("filepath", "use_compositing", "use_sequencer")
    }
    keep_image = [(k, getattr(settings, k)) for k in _IMAGE_SETTINGS if hasattr(settings, k)]
    try:
        yield
    finally:
        for key, value in keep_image:
            with contextlib.suppress(TypeError, ValueError, AttributeError):
                setattr(settings, key, value)
        for key, value in keep_render.items():
            setattr(render, key, value)


def render_frame(scene, frame, names, folder, *, view_layer=None, keep_compositor=False,
                 times=None):
    """Render ``frame`` of ``scene`` with exactly the chain passes ``names`` and
    return ``(passes, exr_path, seconds)``: the arrays by pass name, the
    multilayer EXR they came from (inside ``folder``) and the render time in s.

    Only ``view_layer`` (default: the active one) is rendered. ``keep_compositor``:
    the scene's own compositor tree runs and its result is the ``image`` pass (the
    view layer's other passes the tree reads stay on); otherwise compositing is
    off and ``image`` is the raw Combined pass. The file Blender wrote is checked
    to be whole before it is read: a write that failed (a full disk) raises
    RuntimeError saying so instead of handing a partial file to the EXR reader.

    Without the compositor the render and the writing of its passes file are two
    steps (the Render Result saved with the same multilayer EXR settings writes
    the same file as ``write_still``), so each gets its figure: ``times`` (a dict),
    when given, receives ``render``, ``passes_file`` (writing the EXR; None when
    the compositor runs, which writes it within the render), ``read`` (reading
    it back with numpy) and ``frame_change`` (going to the frame: handlers such as
    the water simulation, which steps through every frame before it), in seconds."""
    import bpy

    view_layer = view_layer or bpy.context.view_layer
    path = os.path.join(folder, f"passes_{frame:06d}.exr")
    with saved_output(scene), only_passes(scene, view_layer, names, keep_user=keep_compositor):
        render = scene.render
        compat.set_exr(render.image_settings, multilayer=True, codec="NONE", depth="32")
        render.use_compositing = keep_compositor
        render.use_sequencer = False
        render.filepath = path
        started = time.perf_counter()
        scene.frame_set(frame)  # runs the frame handlers: the water simulates up to it
        frame_change = time.perf_counter() - started
        started = time.perf_counter()
        bpy.ops.render.render(write_still=keep_compositor, scene=scene.name,
                              layer=view_layer.name)
        seconds = time.perf_counter() - started
        saved = None
        if not keep_compositor:
            saved = _save_passes(bpy, scene, path, folder)
    if not os.path.isfile(path):
        raise RuntimeError(f"frame {frame}: the render wrote no file")
    try:
        exr = check(path)
    except ValueError as exc:
        raise _write_failed(exc, folder) from None
    started = time.perf_counter()
    names = list(names)
    if not keep_compositor:
        passes = split_exr(path, names, layer=view_layer.name, header=exr)
    else:
        passes = split_exr(path, ["image"], layer=COMPOSITE_LAYER, header=exr)
        rest = [n for n in names if n != "image"]
        if rest:
            passes.update(split_exr(path, rest, layer=view_layer.name, header=exr))
    if times is not None:
        times.update(render=seconds, passes_file=saved, read=time.perf_counter() - started,
                     frame_change=frame_change)
    return passes, path, seconds


def _write_failed(exc, folder):
    free = shutil.disk_usage(folder).free
    return RuntimeError(f"writing the passes file failed ({exc}; {free} bytes free in {folder})")


def _save_passes(bpy, scene, path, folder):
    """Save the Render Result as the passes file ``path``; returns the seconds."""
    result = bpy.data.images.get("Render Result")
    if result is None:
        raise RuntimeError("the render left no Render Result")
    started = time.perf_counter()
    try:
        result.save_render(path, scene=scene)
    except RuntimeError as exc:
        raise _write_failed(exc, folder) from None
    saved = time.perf_counter() - started
    # The line Blender's write_still logs, which farm logs and tools look for.
    print(f"Saved: '{path}' ({saved:.3f} s)", flush=True)
    return saved
