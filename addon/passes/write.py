"""Write finished frames: a temporary Blender image saved with a scene's output
settings (format, colour depth, colour management), under a temporary name in the
target folder and then renamed, so a failed or interrupted write never leaves a
partial file under the final name. A scene whose output is a multilayer EXR gets
one (:mod:`addon.passes.multilayer`): the finished image as the view layer's
Combined pass, with the passes the frame was rendered with beside it."""

import os

import numpy as np

from .. import compat
from ..util.atomic import atomic_path
from .enable import PASSES
from .multilayer import codec_for, write_multilayer

#: Output file extension -> (file format, colour depth, colour mode) for ``apply``.
FORMATS = {
    ".exr": ("OPEN_EXR", "32", "RGBA"),
    ".png": ("PNG", "8", "RGBA"),
    ".tif": ("TIFF", "16", "RGBA"),
    ".tiff": ("TIFF", "16", "RGBA"),
    ".jpg": ("JPEG", "8", "RGB"),
    ".jpeg": ("JPEG", "8", "RGB"),
}
#: Format names (``render --format``) -> extension; a multilayer EXR is named apart
#: because it shares its extension with the single-layer one.
FORMAT_NAMES = {"png": ".png", "exr": ".exr", "exr-multilayer": ".exr", "tiff": ".tif",
                "jpeg": ".jpg"}
MULTILAYER = "exr-multilayer"


#: ``--alpha``: what a finished frame's alpha becomes. Colour is premultiplied
#: throughout (OpenEXR's and Blender's convention), so light with alpha 0 (flames,
#: glows, emission over transparency, glare spread over the background) adds to
#: whatever the frame is composited over.
ALPHA_MODES = {
    "premultiplied": "alpha raised to cover the light: max(A, min(1, max(R, G, B))), so "
                     "what the effects added over transparent pixels stays visible in "
                     "straight-alpha files (PNG) and over any background (the default)",
    "keep": "alpha as read; light over alpha 0 stays additive in premultiplied files "
            "(EXR) but is hidden in straight-alpha files (PNG)",
    "opaque": "alpha 1: the frame as it looks over black",
}
DEFAULT_ALPHA = "premultiplied"


def finish_alpha(image, mode=DEFAULT_ALPHA):
    """``image`` (``(H, W, 4)`` premultiplied, float32) with its alpha set by
    ``mode`` (see :data:`ALPHA_MODES`); a new array. RGB is never changed."""
    if mode not in ALPHA_MODES:
        raise ValueError(f"alpha: {mode!r} is not one of {', '.join(ALPHA_MODES)}")
    out = np.array(image, dtype=np.float32, copy=True)
    if out.ndim != 3 or out.shape[2] != 4 or mode == "keep":
        return out
    if mode == "opaque":
        out[..., 3] = 1.0
    else:
        light = np.clip(np.max(out[..., :3], axis=-1), 0.0, 1.0)
        out[..., 3] = np.maximum(np.nan_to_num(out[..., 3]), light)
    return out


def write_image(pixels, path, scene):
    """Save ``pixels`` (``(H, W, 3|4)`` linear float, row 0 at the bottom) to ``path``
    with ``scene``'s output settings. Non-float formats get the scene's view
    transform, as a render would. Returns ``path``."""
    import bpy

    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim != 3 or pixels.shape[2] not in (3, 4) or pixels.size == 0:
        raise ValueError(f"write: expected (H, W, 3|4) pixels, got shape {pixels.shape}")
    height, width = pixels.shape[:2]
    if pixels.shape[2] == 3:
        pixels = np.concatenate([pixels, np.ones((height, width, 1), np.float32)], axis=2)
    image = bpy.data.images.new(".rtfx-write", width, height, alpha=True, float_buffer=True)
    try:
        image.pixels.foreach_set(np.ascontiguousarray(pixels).ravel())
        with atomic_path(path) as tmp:
            image.save_render(tmp, scene=scene)
            check_complete(tmp, scene.render.image_settings.file_format, name=path)
    finally:
        bpy.data.images.remove(image)
    return path


#: How a whole file of a format ends. Blender reports a PNG or JPEG it could not
#: finish (a full disk) as saved, so the end is looked at before the rename.
_ENDINGS = {"PNG": b"IEND\xaeB`\x82", "JPEG": b"\xff\xd9"}


def check_complete(path, file_format, *, name=None):
    """Raise OSError naming ``name`` (default ``path``) when the file Blender just
    wrote at ``path`` in ``file_format`` is empty or cut short."""
    from .exr_check import check

    name = name or path
    size = os.path.getsize(path)
    problem = "" if size else "the file is empty"
    end = _ENDINGS.get(file_format)
    if end and size:
        with open(path, "rb") as f:
            f.seek(max(0, size - len(end)))
            if f.read() != end:
                problem = f"the file stops at {size} bytes, before its end"
    elif file_format == "OPEN_EXR" and size:
        try:
            check(path)
        except ValueError as exc:
            problem = str(exc).replace(path, "the file")
    if problem:
        raise OSError(f"writing {name} failed: {problem} (is the disk full?)")


def write_frame(pixels, path, scene, *, layer="ViewLayer", passes=None):
    """Write a finished frame to ``path`` in ``scene``'s output format: as
    :func:`write_image` does, or for a multilayer EXR output, ``pixels`` as view
    layer ``layer``'s Combined pass with the chain ``passes`` (``{name: array}`` as
    rendered; ``image`` is left out, the finished frame replaces it), in the
    scene's colour depth and codec (see :func:`multilayer.codec_for`)."""
    settings = scene.render.image_settings
    if not compat.is_multilayer(settings):
        return write_image(pixels, path, scene)
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim != 3 or pixels.shape[2] not in (3, 4) or pixels.size == 0:
        raise ValueError(f"write: expected (H, W, 3|4) pixels, got shape {pixels.shape}")
    if pixels.shape[2] == 3:
        pixels = np.concatenate([pixels, np.ones(pixels.shape[:2] + (1,), np.float32)], axis=2)
    combined = ("RGB", pixels[..., :3]) if settings.color_mode == "RGB" else ("RGBA", pixels)
    data = {"Combined": combined}
    for name, array in (passes or {}).items():
        if name != "image":
            data[PASSES[name].socket] = (PASSES[name].components, array)
    codec, _ = codec_for(settings.exr_codec)
    with atomic_path(path) as tmp:
        write_multilayer(tmp, layer, data, codec=codec, half=settings.color_depth == "16")
    return path


def set_format(settings, path):
    """Set image ``settings`` (a scene's ``render.image_settings``) to the format of
    ``path``'s extension (:data:`FORMATS`) or to a format name
    (:data:`FORMAT_NAMES`, e.g. ``exr-multilayer``); ValueError for an unknown one."""
    if path == MULTILAYER:
        compat.set_exr(settings, multilayer=True, codec="ZIP", depth="32")
        return
    ext = FORMAT_NAMES.get(path) or os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise ValueError(f"{path}: unknown output type {ext!r} (use {', '.join(FORMATS)})")
    file_format, depth, mode = FORMATS[ext]
    if file_format == "OPEN_EXR":
        compat.set_exr(settings, multilayer=False, codec="ZIP", depth=depth)
        return
    if compat.is_multilayer(settings):
        compat.set_exr(settings, multilayer=False)
    settings.file_format = file_format
    settings.color_mode = mode
    settings.color_depth = depth


def output_scene(path):
    """A temporary scene whose output settings fit ``path``'s extension, with the
    Standard view transform (a plain sRGB encode, so an sRGB image read and written
    again comes back unchanged). Remove it with :func:`remove_scene`."""
    import bpy

    scene = bpy.data.scenes.new(".rtfx-output")
    try:
        set_format(scene.render.image_settings, path)
    except ValueError:
        bpy.data.scenes.remove(scene)
        raise
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.display_settings.display_device = "sRGB"
    return scene


def remove_scene(scene):
    import bpy

    bpy.data.scenes.remove(scene)
