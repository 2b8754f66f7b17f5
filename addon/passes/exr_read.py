"""Decode OpenEXR pixels with numpy and zlib (no bpy) for the codecs that need
nothing more: NONE, RLE, ZIPS, ZIP and PXR24; scan-line or tiled (the full
resolution level). Blender reads the other codecs (PIZ, B44, DWA): see
:mod:`addon.passes.read`.

Reading goes through a file :func:`addon.passes.exr_check.check` has passed, so
every chunk lies inside the file; what can still be wrong is the data inside a
chunk (a flipped byte in compressed data), which raises :class:`ExrDataError`.
"""

import struct
import zlib

import numpy as np

from .exr_check import ExrError

#: Codecs decoded here.
CODECS = {"NONE", "RLE", "ZIPS", "ZIP", "PXR24"}
_DTYPES = {0: np.dtype("<u4"), 1: np.dtype("<f2"), 2: np.dtype("<f4")}


class ExrDataError(ExrError):
    """The file's structure is sound but the pixel data inside a chunk is damaged."""


def can_decode(part):
    return part.compression_name in CODECS and all(
        c.x_sampling == 1 and c.y_sampling == 1 for c in part.channels)


def read_channels(exr, part, names):
    """Channels ``names`` of ``part`` (a checked :class:`~.exr_check.Part` of the
    :class:`~.exr_check.ExrFile` ``exr``) as ``{name: (H, W) float32}`` over the
    part's data window, row 0 at the top as in the file."""
    if not can_decode(part):
        raise ExrError(f"{exr.path}: {part.compression_name} data is read by Blender, not here")
    index = {c.name: i for i, c in enumerate(part.channels)}
    missing = [n for n in names if n not in index]
    if missing:
        raise ExrError(f"{exr.path}: no channel {missing[0]!r}")
    out = {n: np.zeros((part.height, part.width), np.float32) for n in names}
    prefix = 4 if exr.multipart else 0
    x0, y0 = part.data_window[:2]
    with open(exr.path, "rb") as f:
        for i, offset in enumerate(part.offsets):
            f.seek(offset)
            if part.tiles:
                tx, ty, lx, ly, length = struct.unpack("<5i", f.read(prefix + 20)[prefix:])
                if lx or ly:
                    continue
                tw, th = part.tiles[:2]
                cx, cy = tx * tw, ty * th
                w, h = min(tw, part.width - cx), min(th, part.height - cy)
                if w <= 0 or h <= 0:
                    raise ExrDataError(f"{exr.path}: tile ({tx}, {ty}) lies outside the image")
            else:
                y, length = struct.unpack("<2i", f.read(prefix + 8)[prefix:])
                cx, cy = 0, y - y0
                w, h = part.width, min(part.lines_per_chunk, part.height - cy)
            data = f.read(length)
            try:
                block = _decode(part, data, w, h)
            except (zlib.error, ValueError, IndexError) as exc:
                raise ExrDataError(f"{exr.path}: damaged data in chunk {i} ({exc})") from None
            for name in names:
                out[name][cy:cy + h, cx:cx + w] = block[index[name]]
    return out


def _decode(part, data, w, h):
    """One chunk's data -> list of (h, w) float32 arrays, one per channel."""
    sizes = [c.size for c in part.channels]
    raw_size = w * h * sum(sizes)
    codec = part.compression_name
    if len(data) == raw_size:
        raw = data  # stored uncompressed because compressing did not pay
    elif codec == "NONE":
        raise ValueError(f"{len(data)} bytes for {raw_size}")
    elif codec == "PXR24":
        return _pxr24(part, data, w, h)
    else:
        packed = zlib.decompress(data) if codec in ("ZIP", "ZIPS") else _unrle(data, raw_size)
        if len(packed) != raw_size:
            raise ValueError(f"{len(packed)} bytes unpacked, expected {raw_size}")
        raw = _unpredict(packed)
    rows = np.frombuffer(raw, np.uint8).reshape(h, w * sum(sizes))
    out, col = [], 0
    for c in part.channels:
        n = w * c.size
        out.append(_to_float(rows[:, col:col + n], c.pixel_type, w))
        col += n
    return out


def _to_float(rows, pixel_type, w):
    values = np.ascontiguousarray(rows).view(_DTYPES[pixel_type]).reshape(-1, w)
    return values.astype(np.float32)


def _unpredict(packed):
    """Undo OpenEXR's delta predictor and byte split (ZIP, RLE)."""
    d = np.frombuffer(packed, np.uint8)
    e = d.copy()
    e[1:] -= np.uint8(128)  # wraps mod 256, as the predictor does
    t = np.cumsum(e, dtype=np.uint8)  # t[i] = t[i-1] + d[i] - 128 (mod 256)
    half = (d.size + 1) // 2
    out = np.empty(d.size, np.uint8)
    out[0::2], out[1::2] = t[:half], t[half:]
    return out.tobytes()


def _unrle(data, limit):
    out, i, n = bytearray(), 0, len(data)
    while i < n:
        count = struct.unpack_from("b", data, i)[0]
        i += 1
        if count < 0:
            if i - count > n:
                raise ValueError("run past the end of the chunk")
            out += data[i:i - count]
            i -= count
        else:
            if i >= n:
                raise ValueError("run past the end of the chunk")
            out += data[i:i + 1] * (count + 1)
            i += 1
        if len(out) > limit:
            raise ValueError("runs longer than the chunk's pixels")
    return bytes(out)


def _pxr24(part, data, w, h):
    """PXR24: per scan line and channel, the bytes of each sample split into planes
    (HALF: 2, FLOAT: 3 with the low byte dropped, UINT: 4), delta-coded, zlib."""
    planes = {0: 4, 1: 2, 2: 3}
    raw = np.frombuffer(zlib.decompress(data), np.uint8)
    expect = h * w * sum(planes[c.pixel_type] for c in part.channels)
    if raw.size != expect:
        raise ValueError(f"{raw.size} bytes unpacked, expected {expect}")
    out = [np.empty((h, w), np.float32) for _ in part.channels]
    pos = 0
    for y in range(h):
        for k, c in enumerate(part.channels):
            n = planes[c.pixel_type]
            bytes_ = raw[pos:pos + n * w].reshape(n, w).astype(np.uint32)
            pos += n * w
            diff = np.zeros(w, np.uint32)
            for p in range(n):
                diff |= bytes_[p] << np.uint32(8 * (n - 1 - p))
            mask = np.uint32((1 << (8 * n)) - 1) if n < 4 else np.uint32(0xFFFFFFFF)
            value = np.cumsum(diff, dtype=np.uint64).astype(np.uint64) & np.uint64(int(mask))
            value = value.astype(np.uint32)
            if c.pixel_type == 1:
                out[k][y] = value.astype(np.uint16).view(np.float16).astype(np.float32)
            elif c.pixel_type == 2:
                out[k][y] = (value << np.uint32(8)).view(np.float32)
            else:
                out[k][y] = value.astype(np.float32)
    return out
