"""Water fields to Blender images and files.

The live images are float images rewritten with ``pixels.foreach_set`` on every
frame change: ``<plane> Height`` (height in texel units in R, G and B) and
``<plane> Normal`` (normals encoded as ``0.5 + 0.5 n``, tangent/object space of
the plane, +y up). Both are non-colour data. Files are written atomically: a
temporary name beside the target, renamed over it once complete.
"""

import os
import struct
import zlib

import bpy
import numpy as np

from ..core import water as core
from ..util.atomic import atomic_path

SCRATCH = "RTFX Water scratch"


#: (rows, cols) -> reusable RGBA buffer (alpha 1) for the per-frame image writes
_BUFFERS = {}


def _rgba(arr):
    """(H, W) or (H, W, 3) float -> flat RGBA float32 for ``pixels.foreach_set``
    (a buffer reused between calls of the same size; foreach_set copies it)."""
    arr = np.asarray(arr, np.float32)
    shape = arr.shape[:2]
    out = _BUFFERS.get(shape)
    if out is None:
        _BUFFERS.clear()  # one size at a time is the common case; do not hoard memory
        out = _BUFFERS[shape] = np.ones(shape + (4,), np.float32)
    out[..., :3] = arr[..., None] if arr.ndim == 2 else arr
    return out.reshape(-1)


#: What a live image shows before its first frame change (a file opened without
#: RTFX regenerates its images blank): still water.
FLAT = {"height_image": (0.0, 0.0, 0.0, 1.0), "normal_image": (0.5, 0.5, 1.0, 1.0)}


def new_image(name, rows, cols, color=(0.0, 0.0, 0.0, 1.0)):
    img = bpy.data.images.new(name, cols, rows, float_buffer=True, alpha=False)
    img.colorspace_settings.name = "Non-Color"
    img.generated_color = color
    return img


def ensure_images(obj, rows, cols):
    """The plane's height and normal images, created or resized to the grid."""
    s = obj.rtfx_water
    for attr, label in (("height_image", "Height"), ("normal_image", "Normal")):
        img = getattr(s, attr)
        if img is None:
            setattr(s, attr, new_image(f"{obj.name} {label}", rows, cols, FLAT[attr]))
        elif tuple(img.size) != (cols, rows):
            img.scale(cols, rows)
    return s.height_image, s.normal_image


def set_pixels(img, arr):
    img.pixels.foreach_set(_rgba(arr))
    img.update()


def write_field(s, h, n):
    """Write height ``h`` (H, W) and unit normals ``n`` (H, W, 3) into the images
    of settings ``s`` (created when missing)."""
    height, normal = ensure_images(s.id_data, *h.shape)
    set_pixels(height, h)
    set_pixels(normal, core.encode_normals(n))


def read_pixels(img):
    """An image's pixels as (H, W, channels) float32."""
    w, h = img.size
    buf = np.empty(w * h * img.channels, np.float32)
    img.pixels.foreach_get(buf)
    return buf.reshape(h, w, img.channels)


def remove_image(img):
    if img is not None and img.name in bpy.data.images:
        bpy.data.images.remove(img)


# -- files ------------------------------------------------------------------------


def save_exr(path, arr):
    """Write (H, W) or (H, W, 3) float data to a 32-bit float OpenEXR, atomically."""
    arr = np.asarray(arr, np.float32)
    with atomic_path(path) as tmp:
        img = new_image(SCRATCH, arr.shape[0], arr.shape[1])
        try:
            img.pixels.foreach_set(_rgba(arr))
            img.filepath_raw = tmp
            img.file_format = "OPEN_EXR"
            img.use_half_precision = False
            img.save()
        finally:
            bpy.data.images.remove(img)


def _png_chunk(kind, data):
    body = kind + data
    return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)


def save_png16(path, rgb):
    """Write (H, W, 3) values in [0, 1] as a 16-bit RGB PNG (row 0 of the array
    is the bottom of the picture, as in Blender images), atomically.

    Written directly rather than through Blender's image saver so that no view
    transform or dithering touches the data."""
    rgb = np.asarray(rgb, np.float32)
    q = np.round(np.clip(rgb, 0.0, 1.0) * 65535.0).astype(">u2")[::-1]
    rows = q.reshape(q.shape[0], -1).view(np.uint8)
    raw = np.concatenate([np.zeros((rows.shape[0], 1), np.uint8), rows], axis=1).tobytes()
    header = struct.pack(">IIBBBBB", rgb.shape[1], rgb.shape[0], 16, 2, 0, 0, 0)
    data = b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", header)
    data += _png_chunk(b"IDAT", zlib.compress(raw, 6)) + _png_chunk(b"IEND", b"")
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)


def frame_path(directory, stem, frame, ext):
    return os.path.join(directory, f"{stem}_{frame:04d}.{ext}")


def load_sequence(path, name):
    """A Blender image sequence starting at file ``path`` (files are named by scene
    frame). The path is stored relative to the saved .blend where possible, so a
    farm that mirrors the project folder finds the files."""
    img = bpy.data.images.load(path, check_existing=False)
    img.name = name
    img.source = "SEQUENCE"
    img.colorspace_settings.name = "Non-Color"
    if bpy.data.filepath:
        try:
            img.filepath = bpy.path.relpath(path)
        except ValueError:  # another drive: keep the absolute path
            pass
    return img
