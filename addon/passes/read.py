"""Read render passes from files into numpy: OpenEXR files of every kind other
tools write (root RGBA plus layers, Blender multilayer, single-layer RGBA + Z,
multi-part, multi-view; see :mod:`.exr_layers` for which channels are which
pass) and plain images.

Every OpenEXR file is checked first (:mod:`.exr_check`: headers, windows and the
chunk table against the file's size), so no decoder ever reads past its end.
Pixels are decoded with numpy where the codec allows (:mod:`.exr_read`: NONE,
RLE, ZIPS, ZIP, PXR24) and through Blender otherwise (:mod:`.exr_blender`: PIZ,
B44, DWA).

The display window is the frame: passes come back at the display window's size
with the data window's pixels in place (outside it: colour and alpha 0, depth
:data:`FAR`, Blender's value where nothing was hit).

Arrays come back in Blender's pixel order (row 0 is the bottom row, as the numpy
core expects), float32, linear scene-referred: float files are linear already;
8-bit files tagged sRGB are decoded with the sRGB curve.
"""

import os

import numpy as np

from . import exr_blender, exr_layers, exr_read
from .blender_log import decode_errors
from .exr_check import ExrError, check, is_exr

#: Depth where a file has no pixels (outside its data window): Blender's Z where
#: nothing was hit.
FAR = 1e10

__all__ = ["FAR", "DamagedImage", "ExrError", "check", "is_exr", "load_pixels", "read_exr", "read_inputs",
           "read_picture", "split_exr"]


def _srgb_to_linear(x):
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).astype(np.float32)


class DamagedImage(ValueError):
    """Blender read the file but reported its data as damaged (see
    :mod:`.blender_log`): the pixels it handed back are not the picture."""


def load_pixels(path, *, premultiply=False):
    """An image file as ``(H, W, C)`` float32, row 0 at the bottom, linear.

    premultiply: colour times alpha for files Blender reads as straight alpha
    (PNG), so that every image reaches the effects premultiplied, as EXRs are.
    Raises ValueError when Blender cannot read it as an image, and
    :class:`DamagedImage` when it reads it but reports damaged data (a truncated
    JPEG comes back partly grey otherwise)."""
    import bpy

    with decode_errors() as errors:
        try:
            image = bpy.data.images.load(os.path.abspath(path), check_existing=False)
        except RuntimeError as exc:
            raise ValueError(f"{path}: not an image Blender can read ({exc})") from None
        try:
            width, height = image.size
            channels = image.channels
            empty = width == 0 or height == 0 or channels == 0
            if not empty:
                flat = np.empty(width * height * channels, np.float32)
                image.pixels.foreach_get(flat)
            is_float, alpha_mode = image.is_float, image.alpha_mode
            srgb = image.colorspace_settings.name == "sRGB"
        finally:
            bpy.data.images.remove(image)
    if errors:  # readable as an image, but its data is damaged
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise DamagedImage(f"{path}: damaged image data: {errors[0]}{more}")
    if empty:
        raise ValueError(f"{path}: not an image Blender can read (no pixels)")
    pixels = flat.reshape(height, width, channels)
    if not is_float and srgb:
        pixels = np.concatenate(
            [_srgb_to_linear(pixels[..., :3]), pixels[..., 3:]], axis=-1
        ) if channels >= 3 else _srgb_to_linear(pixels)
    if premultiply and channels == 4 and alpha_mode == "STRAIGHT":
        pixels = np.concatenate([pixels[..., :3] * pixels[..., 3:], pixels[..., 3:]], axis=-1)
    return np.ascontiguousarray(pixels, dtype=np.float32)


def _decode(exr, part, names):
    if exr_read.can_decode(part):
        return exr_read.read_channels(exr, part, names)
    return exr_blender.read_channels(exr, part, names)


def _place(exr, part, frame, arrays, fill):
    """``arrays`` (data window of ``part``, row 0 at the top) placed into the display
    window ``frame`` of the file, flipped to Blender's row order."""
    fx0, fy0, fx1, fy1 = frame
    x0, y0, x1, y1 = part.data_window
    out = []
    for arr in arrays:
        full = np.full((fy1 - fy0 + 1, fx1 - fx0 + 1), fill, np.float32)
        ax0, ay0 = max(x0, fx0), max(y0, fy0)
        ax1, ay1 = min(x1, fx1), min(y1, fy1)
        if ax0 <= ax1 and ay0 <= ay1:
            full[ay0 - fy0:ay1 - fy0 + 1, ax0 - fx0:ax1 - fx0 + 1] = \
                arr[ay0 - y0:ay1 - y0 + 1, ax0 - x0:ax1 - x0 + 1]
        out.append(full[::-1])
    return out


def read_exr(path, needed, *, layer="", part="", view="", exr=None):
    """The chain passes ``needed`` from the OpenEXR file ``path``.

    Returns ``(passes, selection)``: ``passes`` is ``{name: array}`` (``(H, W, 4)``
    for the image, ``(H, W)`` for scalars, ``(H, W, 3)`` for normals, at the display
    window's size); ``selection`` (:class:`.exr_layers.Selection`) says where each
    came from and which reading rules applied (``notes``).
    ExrError (a ValueError) when the file is unsound or lacks a pass (the message
    lists what it has); :class:`.exr_read.ExrDataError` when its data is damaged.
    """
    exr = exr or check(path)
    selection = exr_layers.select(exr, needed, layer=layer, part=part, view=view)
    by_part = {}
    for source in selection.sources.values():
        by_part.setdefault(source.part, set()).update(source.channels)
    decoded = {}
    for index, names in sorted(by_part.items()):
        got = _decode(exr, exr.parts[index], sorted(names))
        decoded.update({(index, n): v for n, v in got.items()})
    frame = exr.parts[selection.sources["image"].part if "image" in selection.sources
                      else 0].display_window
    passes = {}
    for name, source in selection.sources.items():
        p = exr.parts[source.part]
        arrays = [decoded[(source.part, n)] for n in source.channels]
        if name == "image":
            passes[name] = _image(exr, p, frame, source, arrays)
        elif name == "depth":
            (passes[name],) = _place(exr, p, frame, arrays, FAR)
        elif source.rule == "value":
            (passes[name],) = _place(exr, p, frame, arrays, 0.0)
        else:
            passes[name] = np.stack(_place(exr, p, frame, arrays, 0.0), axis=-1)
    return passes, selection


def _image(exr, part, frame, source, arrays):
    placed = _place(exr, part, frame, arrays, 0.0)
    # Inside the data window a file without alpha is opaque; outside it nothing is there.
    inside = _place(exr, part, frame, [np.ones((part.height, part.width), np.float32)], 0.0)[0]
    if source.rule == "rgba":
        rgb, alpha = placed[:3], placed[3]
    elif source.rule == "rgb":
        rgb, alpha = placed, inside
    else:  # grey: one channel
        alpha = placed[1] if len(placed) > 1 else inside
        rgb = [placed[0]] * 3
    return np.ascontiguousarray(np.stack([*rgb, alpha], axis=-1), dtype=np.float32)


def split_exr(path, wanted, *, header=None, layer=""):
    """The chain passes ``wanted`` from the EXR ``path`` a render wrote (Blender
    multilayer), as :func:`read_exr` reads them; ``{pass: array}``."""
    return read_exr(path, wanted, layer=layer, exr=header)[0]


def read_picture(path, *, coverage=True):
    """A plain image file (PNG, TIFF, JPEG, ...: anything but OpenEXR) as the chain's
    ``{"image": (H, W, 4)}``, via :func:`load_pixels`; grey images become RGB and
    images without alpha get alpha 1.

    coverage: alpha is coverage, so straight-alpha files are premultiplied (False
    when alpha carries something else, such as luminance-in-alpha encoding: a PNG
    then holds that encoding's bytes, and is read raw, without the sRGB decode,
    by :func:`addon.core.hdr_alpha.load_png`)."""
    if not coverage and path.lower().endswith(".png"):
        from ..core import hdr_alpha

        return {"image": hdr_alpha.load_png(path)}
    pixels = load_pixels(path, premultiply=coverage)
    if pixels.shape[2] < 3:
        grey = np.repeat(pixels[..., :1], 3, axis=2)
        alpha = pixels[..., 1:2] if pixels.shape[2] == 2 else np.ones_like(pixels[..., :1])
        pixels = np.concatenate([grey, alpha], axis=2)
    elif pixels.shape[2] == 3:
        pixels = np.concatenate([pixels, np.ones_like(pixels[..., :1])], axis=2)
    return {"image": np.ascontiguousarray(pixels[..., :4])}


def read_inputs(path, needed, *, layer="", part="", view="", coverage=True):
    """The chain passes ``needed`` (names) read from ``path``: an OpenEXR file
    (:func:`read_exr`) or any image Blender reads (colour only).

    Raises ValueError, before reading any pixels, when the file is missing, is not
    an image, or lacks a needed pass (naming the pass)."""
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file")
    needed = list(needed)
    if is_exr(path):
        return read_exr(path, needed, layer=layer, part=part, view=view)[0]
    missing = [n for n in needed if n != "image"]
    if missing:
        raise ValueError(
            f"{path}: a plain image holds colour only; the chain also needs "
            f"{', '.join(missing)} (use an OpenEXR file with those passes)"
        )
    return read_picture(path, coverage=coverage)
