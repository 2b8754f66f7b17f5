"""8-bit PNG files as raw bytes: what the RGBA8 luminance-in-alpha encoding
(:mod:`addon.core.hdr_alpha`) needs from a file.

The encoding's bytes are data, not colour: RGB is the linear colour divided by the
brightness factor, alpha the extra luminance, and alpha 0 with full RGB is the most
common pixel. An image library that treats the file as a picture changes them: it
decodes sRGB, multiplies RGB by alpha (premultiplied alpha), or divides it again
when saving (Blender saves [253, 197, 114, 29] as [255, 255, 255, 29]). These
helpers write and read the bytes exactly as they are, with straight alpha and no
colour chunk: ``write_rgba8`` then ``read_rgba8`` gives back every byte.

Arrays are ``(H, W, 4)`` uint8 with row 0 the bottom row (Blender's pixel order, as
everywhere in the core); the file stores the top row first. Reading takes 8-bit
greyscale, grey + alpha, RGB and RGBA, non-interlaced, with any of the five PNG row
filters (rows filtered with Average or Paeth are unfiltered byte by byte: correct,
and slower for large files than the None/Sub/Up rows this writer uses).
"""

import os
import struct
import zlib

import numpy as np

from ..util.atomic import atomic_path

SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: PNG colour type -> channels (8-bit samples).
_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}


def _chunk(kind, data):
    body = kind + data
    return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)


def encode_rgba8(pixels):
    """The PNG file (bytes) holding ``pixels``, ``(H, W, 4)`` uint8, row 0 at the bottom."""
    arr = np.asarray(pixels)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] != 4:
        raise ValueError(f"pixels: expected (H, W, 4) uint8, got {arr.dtype} {arr.shape}")
    h, w = arr.shape[:2]
    if h == 0 or w == 0:
        raise ValueError(f"pixels: a PNG needs at least 1x1 pixels, got {w}x{h}")
    rows = np.ascontiguousarray(arr[::-1]).reshape(h, w * 4)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rows], axis=1)  # filter 0 per row
    header = struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)
    return (SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(raw.tobytes(), 6))
            + _chunk(b"IEND", b""))


def write_rgba8(path, pixels):
    """Write ``pixels`` (``(H, W, 4)`` uint8, row 0 at the bottom) to ``path`` as an
    RGBA PNG, bytes unchanged, whole or not at all (temporary name, then rename)."""
    data = encode_rgba8(pixels)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
    return path


def _chunks(data, where):
    if not data.startswith(SIGNATURE):
        raise ValueError(f"{where}: not a PNG file")
    pos = len(SIGNATURE)
    while pos + 12 <= len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        if len(body) != length or pos + 12 + length > len(data):
            raise ValueError(f"{where}: truncated {kind.decode('latin-1')} chunk")
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        if zlib.crc32(kind + body) & 0xFFFFFFFF != crc:
            raise ValueError(f"{where}: {kind.decode('latin-1')} chunk fails its CRC")
        yield kind, body
        if kind == b"IEND":
            return
        pos += 12 + length
    raise ValueError(f"{where}: truncated (no IEND chunk)")


def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    return b if pb <= pc else c


def _unfilter(raw, h, stride, bpp, where):
    rows = np.frombuffer(raw, np.uint8)
    if rows.size != h * (stride + 1):
        raise ValueError(f"{where}: image data holds {rows.size} bytes, expected {h * (stride + 1)}")
    rows = rows.reshape(h, stride + 1)
    out = np.zeros((h, stride), np.uint8)
    prior = np.zeros(stride, np.uint8)
    for y in range(h):
        kind, line = rows[y, 0], rows[y, 1:]
        if kind == 0:
            cur = line.copy()
        elif kind == 1:  # Sub: a running sum per channel, modulo 256
            cur = np.cumsum(line.reshape(-1, bpp), axis=0, dtype=np.uint8).reshape(-1)
        elif kind == 2:  # Up
            cur = line + prior
        elif kind in (3, 4):  # Average, Paeth: each byte needs the one before it
            cur = bytearray(stride)
            up = prior.tolist()
            for i, v in enumerate(line.tolist()):
                left = cur[i - bpp] if i >= bpp else 0
                if kind == 3:
                    pred = (left + up[i]) >> 1
                else:
                    pred = _paeth(left, up[i], up[i - bpp] if i >= bpp else 0)
                cur[i] = (v + pred) & 0xFF
            cur = np.frombuffer(bytes(cur), np.uint8)
        else:
            raise ValueError(f"{where}: row {y} has unknown filter type {kind}")
        out[y] = cur
        prior = out[y]
    return out


def decode_rgba8(data, where="PNG"):
    """The pixels of a PNG file's bytes: ``(H, W, 4)`` uint8, row 0 at the bottom,
    exactly as stored (no colour conversion, alpha straight; 255 without alpha).
    ValueError naming ``where`` for what it cannot read."""
    header, idat = None, []
    for kind, body in _chunks(data, where):
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
    if header is None or not idat:
        raise ValueError(f"{where}: no IHDR or no image data")
    w, h, depth, colour, _, _, interlace = header
    if depth != 8 or colour not in _CHANNELS:
        raise ValueError(f"{where}: only 8-bit grey, grey+alpha, RGB and RGBA PNGs are read "
                         f"(bit depth {depth}, colour type {colour})")
    if interlace:
        raise ValueError(f"{where}: interlaced PNGs are not read")
    if w == 0 or h == 0:
        raise ValueError(f"{where}: empty image {w}x{h}")
    channels = _CHANNELS[colour]
    try:
        raw = zlib.decompress(b"".join(idat))
    except zlib.error as exc:
        raise ValueError(f"{where}: corrupt image data ({exc})") from None
    px = _unfilter(raw, h, w * channels, channels, where).reshape(h, w, channels)
    out = np.full((h, w, 4), 255, np.uint8)
    if channels in (1, 2):
        out[..., :3] = px[..., :1]
    else:
        out[..., :3] = px[..., :3]
    if channels in (2, 4):
        out[..., 3] = px[..., -1]
    return np.ascontiguousarray(out[::-1])


def read_rgba8(path):
    """The pixels of the PNG file ``path`` (see :func:`decode_rgba8`)."""
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file")
    with open(path, "rb") as f:
        return decode_rgba8(f.read(), where=path)
