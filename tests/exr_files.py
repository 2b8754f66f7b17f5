"""Write small OpenEXR files from numpy arrays for tests (no Blender): scan-line or
tiled, single- or multi-part, NONE / RLE / ZIPS / ZIP compression, any channel
names, data windows apart from display windows. Written straight from the
OpenEXR file layout so that tests can build every case an outside tool makes,
and then damage it."""

import struct
import zlib

import numpy as np

_LINES = {0: 1, 1: 1, 2: 1, 3: 16}
_TYPES = {np.dtype(np.uint32): 0, np.dtype(np.float16): 1, np.dtype(np.float32): 2}


def _attr(name, kind, payload):
    return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(payload)) + payload


def _string(text):
    return text.encode()


def _predict_and_interleave(raw):
    """OpenEXR's ZIP / RLE preprocessing: split even and odd bytes, then delta."""
    b = np.frombuffer(raw, np.uint8)
    t = np.concatenate([b[0::2], b[1::2]])
    if t.size:
        d = t.astype(np.int16)
        d[1:] = (t[1:].astype(np.int16) - t[:-1].astype(np.int16) + 128) & 0xFF
        t = d.astype(np.uint8)
    return t.tobytes()


def _rle(raw):
    out, i, n = bytearray(), 0, len(raw)
    while i < n:
        j = i
        while j + 1 < n and raw[j + 1] == raw[i] and j - i < 127:
            j += 1
        if j - i >= 2:
            out += struct.pack("b", j - i) + raw[i:i + 1]
            i = j + 1
            continue
        j = i
        while j < n and j - i < 127 and not (j + 2 < n and raw[j] == raw[j + 1] == raw[j + 2]):
            j += 1
        out += struct.pack("b", -(j - i)) + raw[i:j]
        i = j
    return bytes(out)


def compress(raw, compression):
    if compression == 0:
        return raw
    pre = _predict_and_interleave(raw)
    packed = _rle(pre) if compression == 1 else zlib.compress(pre)
    return packed if len(packed) < len(raw) else raw


class Part:
    """One image: ``channels`` is ``{name: (H, W) array}`` (row 0 at the top, as in
    the file), all the data window's size. Pixel type from each array's dtype."""

    def __init__(self, channels, *, data_origin=(0, 0), display=None, compression=3,
                 name="", view="", tiles=None, extra=None):
        self.channels = {k: np.asarray(v) for k, v in sorted(channels.items())}
        h, w = next(iter(self.channels.values())).shape
        x0, y0 = data_origin
        self.data_window = (x0, y0, x0 + w - 1, y0 + h - 1)
        self.display_window = display or (0, 0, w - 1, h - 1)
        self.compression, self.name, self.view = compression, name, view
        self.tiles = tiles  # (tw, th) one level, or None for scan lines
        self.extra = extra or []

    def header(self, multipart, chunk_count):
        ch = b""
        for name, arr in self.channels.items():
            ch += name.encode() + b"\0" + struct.pack("<iBxxxii", _TYPES[arr.dtype], 0, 1, 1)
        ch += b"\0"
        out = _attr("channels", "chlist", ch)
        out += _attr("compression", "compression", bytes([self.compression]))
        out += _attr("dataWindow", "box2i", struct.pack("<4i", *self.data_window))
        out += _attr("displayWindow", "box2i", struct.pack("<4i", *self.display_window))
        out += _attr("lineOrder", "lineOrder", b"\0")
        out += _attr("pixelAspectRatio", "float", struct.pack("<f", 1))
        out += _attr("screenWindowCenter", "v2f", struct.pack("<2f", 0, 0))
        out += _attr("screenWindowWidth", "float", struct.pack("<f", 1))
        if self.tiles:
            out += _attr("tiles", "tiledesc", struct.pack("<IIB", *self.tiles, 0))
        if multipart:
            out += _attr("name", "string", _string(self.name))
            out += _attr("type", "string", _string("tiledimage" if self.tiles else "scanlineimage"))
            out += _attr("chunkCount", "int", struct.pack("<i", chunk_count))
        if self.view:
            out += _attr("view", "string", _string(self.view))
        for item in self.extra:
            out += item
        return out + b"\0"

    def _block(self, x0, x1, y0, y1):
        raw = b""
        for y in range(y0, y1):
            for arr in self.channels.values():
                raw += np.ascontiguousarray(arr[y, x0:x1]).astype(arr.dtype.newbyteorder("<")).tobytes()
        return compress(raw, self.compression)

    def chunks(self):
        """``[(chunk header without part number, data), ...]``."""
        h, w = next(iter(self.channels.values())).shape
        out = []
        if self.tiles:
            tw, th = self.tiles
            for ty in range(-(-h // th)):
                for tx in range(-(-w // tw)):
                    data = self._block(tx * tw, min(w, tx * tw + tw), ty * th, min(h, ty * th + th))
                    out.append((struct.pack("<4ii", tx, ty, 0, 0, len(data)), data))
            return out
        n = _LINES[self.compression]
        for y in range(0, h, n):
            data = self._block(0, w, y, min(h, y + n))
            out.append((struct.pack("<ii", self.data_window[1] + y, len(data)), data))
        return out


def exr_bytes(parts, *, multiview=None):
    """An OpenEXR file holding ``parts`` (several: a multi-part file)."""
    parts = parts if isinstance(parts, list) else [parts]
    multipart = len(parts) > 1
    chunk_lists = [p.chunks() for p in parts]
    flags = 2 | (0x1000 if multipart else 0) | (0x200 if parts[0].tiles and not multipart else 0)
    head = b"\x76\x2f\x31\x01" + struct.pack("<I", flags)
    for p, chunks in zip(parts, chunk_lists, strict=True):
        h = p.header(multipart, len(chunks))
        if multiview and not multipart:
            vec = b"".join(struct.pack("<i", len(v)) + v.encode() for v in multiview)
            h = h[:-1] + _attr("multiView", "stringvector", vec) + b"\0"
        head += h
    if multipart:
        head += b"\0"
    table_size = 8 * sum(len(c) for c in chunk_lists)
    pos = len(head) + table_size
    offsets, body = [], b""
    for index, chunks in enumerate(chunk_lists):
        for chunk_head, data in chunks:
            offsets.append(pos + len(body))
            body += (struct.pack("<i", index) if multipart else b"") + chunk_head + data
    return head + struct.pack(f"<{len(offsets)}Q", *offsets) + body


def write_exr(path, parts, **kwargs):
    with open(path, "wb") as f:
        f.write(exr_bytes(parts, **kwargs))
    return str(path)


def rgba(height, width, seed=0, dtype=np.float16, alpha=True):
    """Channels R, G, B (and A) of random colour, as a Part's channel dict."""
    rng = np.random.default_rng(seed)
    out = {c: (rng.random((height, width)) * 4).astype(dtype) for c in "RGB"}
    if alpha:
        out["A"] = rng.random((height, width)).astype(dtype)
    return out
