"""Check an OpenEXR file's structure before anything else reads it (pure Python,
no bpy, no numpy).

Blender's OpenEXR reader trusts the file: a truncated file or a chunk offset past
its end can crash the whole process. :func:`check` parses every header of a file
(single-part, multi-part, tiled, multi-view), validates the attributes RTFX
relies on (windows, channels, compression, tiles) and then the chunk offset table
against the file's size: every chunk's header and data must lie inside the file.
A file that passes can be handed to a decoder; a file that does not raises
:class:`ExrError` (a ValueError) whose message names the file and what is wrong.

Decoding the pixels is not done here (``exr_read`` does it for the codecs it
knows, Blender for the others): data that is damaged inside a sound structure
(a flipped byte in compressed data) shows up only when it is decoded.

:func:`header_attributes` gives a part's header attributes as Python values
(camera metadata, render settings) for anything else that wants them.
"""

import os
import struct

MAGIC = b"\x76\x2f\x31\x01"

#: compression code -> (name, scan lines per chunk)
COMPRESSIONS = {
    0: ("NONE", 1),
    1: ("RLE", 1),
    2: ("ZIPS", 1),
    3: ("ZIP", 16),
    4: ("PIZ", 32),
    5: ("PXR24", 16),
    6: ("B44", 32),
    7: ("B44A", 32),
    8: ("DWAA", 32),
    9: ("DWAB", 256),
}
#: Newer codes some writers use, named so the message can say what the file holds.
_LATER_COMPRESSIONS = {10: "HTJ2K256", 11: "HTJ2K32"}

#: channel pixel type code -> (name, bytes per sample)
PIXEL_TYPES = {0: ("UINT", 4), 1: ("HALF", 2), 2: ("FLOAT", 4)}

#: Largest side and pixel count accepted: Blender's own image size limit is 65536,
#: and a float RGBA frame of 2^28 pixels already takes 4 GiB.
MAX_SIDE = 65536
MAX_PIXELS = 1 << 28
_HEADER_LIMIT = 16 << 20  # more header than this is not a header
_MAX_PARTS = 4096

_TILED, _LONG_NAMES, _DEEP, _MULTIPART = 0x200, 0x400, 0x800, 0x1000


class ExrError(ValueError):
    """The file is not an OpenEXR file RTFX can read; the message names the file."""


class Channel:
    __slots__ = ("name", "pixel_type", "x_sampling", "y_sampling")

    def __init__(self, name, pixel_type, x_sampling, y_sampling):
        self.name, self.pixel_type = name, pixel_type
        self.x_sampling, self.y_sampling = x_sampling, y_sampling

    @property
    def size(self):
        return PIXEL_TYPES[self.pixel_type][1]

    def __repr__(self):
        return f"Channel({self.name!r}, {PIXEL_TYPES[self.pixel_type][0]})"


class Part:
    """One part (one image) of an OpenEXR file.

    data_window, display_window: ``(x0, y0, x1, y1)`` inclusive, y down as in the file.
    tiles: None for scan lines, else ``(tile_w, tile_h, level_mode, rounding_mode)``.
    offsets: file positions of its chunks, in the order the table lists them.
    """

    def __init__(self, index, attrs, raw=()):
        self.index, self.attrs = index, attrs
        self.raw = list(raw)  # [(name, type name, bytes)] as in the file
        self.channels = attrs["channels"]
        self.data_window = attrs["dataWindow"]
        self.display_window = attrs["displayWindow"]
        self.compression = attrs["compression"]
        self.line_order = attrs.get("lineOrder", 0)
        self.tiles = attrs.get("tiles")
        self.name = attrs.get("name", "")
        self.view = attrs.get("view", "")
        self.kind = attrs.get("type", "tiledimage" if self.tiles else "scanlineimage")
        self.offsets = []

    @property
    def width(self):
        return self.data_window[2] - self.data_window[0] + 1

    @property
    def height(self):
        return self.data_window[3] - self.data_window[1] + 1

    @property
    def display_size(self):
        x0, y0, x1, y1 = self.display_window
        return x1 - x0 + 1, y1 - y0 + 1

    @property
    def compression_name(self):
        return COMPRESSIONS[self.compression][0]

    @property
    def lines_per_chunk(self):
        return COMPRESSIONS[self.compression][1]

    def channel_names(self):
        return [c.name for c in self.channels]

    def chunk_count(self):
        """How many chunks the data window needs (scan-line blocks, or tiles of
        every level)."""
        if self.tiles is None:
            n = self.lines_per_chunk
            return (self.height + n - 1) // n
        return sum(tx * ty for _, _, tx, ty in self.tile_levels())

    def tile_levels(self):
        """``[(level_x, level_y, tiles_x, tiles_y), ...]`` of a tiled part."""
        tw, th, mode, rounding = self.tiles
        xs = _level_sizes(self.width, mode, rounding)
        ys = _level_sizes(self.height, mode, rounding)
        if mode != 2:  # one level, or mip levels: both sides shrink together
            count = max(len(xs), len(ys))
            xs, ys = xs + [1] * (count - len(xs)), ys + [1] * (count - len(ys))
            return [(i, i, -(-xs[i] // tw), -(-ys[i] // th)) for i in range(count)]
        return [(lx, ly, -(-xs[lx] // tw), -(-ys[ly] // th))
                for ly in range(len(ys)) for lx in range(len(xs))]


def _level_sizes(size, mode, rounding):
    if mode == 0:
        return [size]
    sizes, s = [size], size
    while s > 1:
        s = (s + 1) // 2 if rounding == 1 else s // 2
        sizes.append(max(s, 1))
    return sizes


class ExrFile:
    """The checked structure of an OpenEXR file: its parts, and for single-part
    multi-view files the view names (``multiView``; the first is the default)."""

    def __init__(self, path, size, version, flags, parts):
        self.path, self.size, self.version, self.flags = path, size, version, flags
        self.parts = parts
        self.multipart = bool(flags & _MULTIPART)
        self.tiled = bool(flags & _TILED)
        self.views = list(parts[0].attrs.get("multiView", [])) if parts else []

    def __repr__(self):
        return f"ExrFile({self.path!r}, {len(self.parts)} part(s))"


def is_exr(path):
    """Whether ``path`` starts with the OpenEXR magic number (False if unreadable)."""
    try:
        with open(path, "rb") as f:
            return f.read(4) == MAGIC
    except OSError:
        return False


def check(path):
    """The structure of the OpenEXR file ``path``, checked; :class:`ExrError` names
    the file and the first thing wrong with it."""
    try:
        if not os.path.isfile(path):
            raise ExrError(f"{path}: no such file" if not os.path.exists(path)
                           else f"{path}: not a regular file")
        size = os.path.getsize(path)
        with open(path, "rb") as f:
            head = f.read(min(size, _HEADER_LIMIT))
            parts, pos = _parse_headers(head, size)
            table = sum(p.chunk_count() for p in parts) * 8
            if pos + table > size:
                raise ExrError(f"{path}: truncated OpenEXR file: its chunk table needs "
                               f"{pos + table} bytes, the file has {size}")
            f.seek(pos)
            offsets = f.read(table)
            for part in parts:
                n = part.chunk_count()
                part.offsets = list(struct.unpack_from(f"<{n}Q", offsets))
                offsets = offsets[8 * n:]
            _check_chunks(f, parts, pos + table, size, bool(_flags(head) & _MULTIPART))
    except ExrError as exc:
        message = str(exc)
        if not message.startswith(f"{path}:"):
            message = f"{path}: {message}"
        raise ExrError(message) from None
    except OSError as exc:
        raise ExrError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return ExrFile(path, size, head[4], _flags(head), parts)


def header_attributes(path, part=0):
    """The header attributes of part ``part`` (an index or a part name) of the
    OpenEXR file ``path`` as ``{name: value}``: numbers, strings, tuples for
    vectors, boxes and matrices (row-major), lists for channel lists and string
    vectors, ``bytes`` for types not decoded here. Checks the file first."""
    parts = check(path).parts
    if isinstance(part, str):
        named = [p for p in parts if p.name == part]
        if not named:
            raise ExrError(f"{path}: no part named {part!r} "
                           f"(parts: {', '.join(p.name or str(p.index) for p in parts)})")
        return dict(named[0].attrs)
    if not 0 <= part < len(parts):
        raise ExrError(f"{path}: no part {part} (the file has {len(parts)})")
    return dict(parts[part].attrs)


def _flags(head):
    return struct.unpack_from("<I", head, 4)[0] & ~0xFF


def _parse_headers(head, size):
    if size == 0:
        raise ExrError("empty file, not an OpenEXR file")
    if size < 8:
        raise ExrError(f"truncated OpenEXR file ({size} bytes)" if head == MAGIC[:len(head)]
                       else "not an OpenEXR file")
    if head[:4] != MAGIC:
        raise ExrError("not an OpenEXR file (no OpenEXR magic number)")
    version, flags = head[4], _flags(head)
    if version != 2:
        raise ExrError(f"OpenEXR version {version}, expected 2")
    if flags & ~(_TILED | _LONG_NAMES | _DEEP | _MULTIPART):
        raise ExrError(f"unknown OpenEXR flags {flags:#x}")
    if flags & _DEEP and not flags & _MULTIPART:
        raise ExrError("deep OpenEXR data (samples per pixel), not an image")
    multipart = bool(flags & _MULTIPART)
    pos, parts = 8, []
    try:
        while True:
            attrs, raw, pos = _read_attributes(head, pos)
            parts.append(_make_part(len(parts), attrs, flags, raw))
            if not multipart:
                break
            if pos >= len(head):
                raise ExrError("truncated OpenEXR header")
            if head[pos] == 0:
                pos += 1
                break
            if len(parts) >= _MAX_PARTS:
                raise ExrError(f"more than {_MAX_PARTS} parts")
    except ExrError:
        raise
    except (IndexError, struct.error, ValueError):  # bytes.index finds no terminator
        raise ExrError("truncated or damaged OpenEXR header") from None
    names = [p.name for p in parts]
    if multipart and len(set(names)) != len(names):
        raise ExrError("two parts share a name")
    return parts, pos


def _is(kind, value):
    if kind == "chlist":
        return isinstance(value, list) and all(isinstance(c, Channel) for c in value)
    if kind == "box2i":
        return isinstance(value, tuple) and len(value) == 4 and all(isinstance(v, int) for v in value)
    if kind == "tiledesc":
        return isinstance(value, tuple) and len(value) == 4
    return isinstance(value, kind)


#: attribute -> what its value must be (a decoded type, or a kind checked by _is)
_TYPES = {
    "channels": "chlist", "compression": int, "dataWindow": "box2i",
    "displayWindow": "box2i", "lineOrder": int, "tiles": "tiledesc", "name": str,
    "view": str, "type": str, "chunkCount": int, "multiView": list,
}


def _make_part(index, attrs, flags, raw):
    for required in ("channels", "compression", "dataWindow", "displayWindow"):
        if required not in attrs:
            raise ExrError(f"header of part {index} has no {required!r} attribute")
    for name, kind in _TYPES.items():
        if name in attrs and not _is(kind, attrs[name]):
            raise ExrError(f"header of part {index}: attribute {name!r} has the wrong type")
    kind = attrs.get("type")
    multipart = bool(flags & _MULTIPART)
    if multipart and kind is None:
        raise ExrError(f"part {index} has no 'type'")
    if kind is not None and kind not in ("scanlineimage", "tiledimage"):
        raise ExrError(f"part {index} ({attrs.get('name', '')!r}) holds {kind!r} data, "
                       "not a flat image")
    tiled = kind == "tiledimage" if kind is not None else bool(flags & _TILED)
    if tiled and "tiles" not in attrs:
        raise ExrError(f"tiled part {index} has no 'tiles' attribute")
    if not tiled:
        attrs.pop("tiles", None)
    code = attrs["compression"]
    if code not in COMPRESSIONS:
        name = _LATER_COMPRESSIONS.get(code)
        raise ExrError(f"unknown compression {code}" + (f" ({name})" if name else "")
                       + f" (known: {', '.join(n for n, _ in COMPRESSIONS.values())})")
    part = Part(index, attrs, raw)
    for label, window in (("data", part.data_window), ("display", part.display_window)):
        x0, y0, x1, y1 = window
        w, h = x1 - x0 + 1, y1 - y0 + 1
        if w < 1 or h < 1:
            raise ExrError(f"{label} window {window} is inverted or empty")
        if w > MAX_SIDE or h > MAX_SIDE or w * h > MAX_PIXELS:
            raise ExrError(f"{label} window of {w}x{h} pixels is larger than RTFX reads "
                           f"(at most {MAX_SIDE} a side and {MAX_PIXELS} pixels)")
    if not part.channels:
        raise ExrError(f"part {index} has no channels")
    for c in part.channels:
        if c.pixel_type not in PIXEL_TYPES:
            raise ExrError(f"channel {c.name!r} has unknown pixel type {c.pixel_type}")
        if c.x_sampling < 1 or c.y_sampling < 1 or c.x_sampling > part.width \
                or c.y_sampling > part.height:
            raise ExrError(f"channel {c.name!r} has sampling {c.x_sampling}x{c.y_sampling}")
    if tiled:
        tw, th, mode, rounding = part.tiles
        if tw < 1 or th < 1 or tw > MAX_SIDE or th > MAX_SIDE:
            raise ExrError(f"tile size {tw}x{th} is not valid")
        if mode not in (0, 1, 2) or rounding not in (0, 1):
            raise ExrError(f"unknown tile level mode {mode} / rounding {rounding}")
    if multipart:
        count = attrs.get("chunkCount")
        if count is None:
            raise ExrError(f"part {index} has no 'chunkCount'")
        if count != part.chunk_count():
            raise ExrError(f"part {index}: chunkCount {count} does not match its data "
                           f"window ({part.chunk_count()} chunks)")
    return part


def _check_chunks(f, parts, table_end, size, multipart):
    """Every chunk's header and data inside the file, each header consistent with
    the chunk it is listed as, no chunk larger than its pixels uncompressed."""
    prefix = 4 if multipart else 0
    for part in parts:
        label = f"part {part.index} " if len(parts) > 1 else ""
        head = (20 if part.tiles else 8) + prefix
        seen = set()
        for i, offset in enumerate(part.offsets):
            if offset < table_end or offset + head > size:
                raise ExrError(f"truncated or damaged OpenEXR file: {label}chunk {i} is at "
                               f"byte {offset}, outside the file's {size} bytes of data")
            f.seek(offset)
            raw = f.read(head)
            if multipart and struct.unpack_from("<i", raw)[0] != part.index:
                raise ExrError(f"damaged OpenEXR file: {label}chunk {i} belongs to part "
                               f"{struct.unpack_from('<i', raw)[0]}")
            if part.tiles:
                tx, ty, lx, ly, length = struct.unpack_from("<5i", raw, prefix)
                key = (tx, ty, lx, ly)
                limit = _tile_bytes(part, lx, ly)
                if limit is None or tx < 0 or ty < 0:
                    raise ExrError(f"damaged OpenEXR file: {label}chunk {i} names tile {key}")
            else:
                y, length = struct.unpack_from("<2i", raw, prefix)
                key = y
                first = part.data_window[1]
                if (y - first) % part.lines_per_chunk or not first <= y <= part.data_window[3]:
                    raise ExrError(f"damaged OpenEXR file: {label}chunk {i} starts at scan "
                                   f"line {y}, outside the data window")
                limit = _block_bytes(part, y)
            if key in seen:
                raise ExrError(f"damaged OpenEXR file: {label}chunk {key} appears twice")
            seen.add(key)
            if length < 0 or length > limit:
                raise ExrError(f"damaged OpenEXR file: {label}chunk {i} claims {length} "
                               f"bytes (its pixels take {limit})")
            if offset + head + length > size:
                raise ExrError(f"truncated OpenEXR file: {label}chunk {i} ends at byte "
                               f"{offset + head + length}, the file has {size}")


def _sampled(lo, hi, step):
    """How many of the coordinates lo..hi (inclusive) are multiples of step."""
    return hi // step - (lo - 1) // step


def _block_bytes(part, y):
    """Uncompressed bytes of the scan-line block starting at ``y``."""
    y1 = min(y + part.lines_per_chunk - 1, part.data_window[3])
    x0, _, x1, _ = part.data_window
    return sum(_sampled(x0, x1, c.x_sampling) * _sampled(y, y1, c.y_sampling) * c.size
               for c in part.channels)


def _tile_bytes(part, lx, ly):
    """Uncompressed bytes of one full tile of level (lx, ly), None if no such level."""
    levels = {(a, b) for a, b, _, _ in part.tile_levels()}
    if (lx, ly) not in levels:
        return None
    tw, th = part.tiles[:2]
    return tw * th * sum(c.size for c in part.channels)


# --- attributes -------------------------------------------------------------------

def _read_attributes(data, pos):
    attrs, raw = {}, []
    while True:
        end = data.index(b"\0", pos)
        if end == pos:
            return attrs, raw, end + 1
        name = data[pos:end].decode("utf-8", "replace")
        type_end = data.index(b"\0", end + 1)
        kind = data[end + 1:type_end].decode("utf-8", "replace")
        (size,) = struct.unpack_from("<i", data, type_end + 1)
        start = type_end + 5
        if size < 0 or start + size > len(data):
            raise ExrError(f"truncated OpenEXR header (attribute {name!r})")
        attrs[name] = _value(kind, data[start:start + size], name)
        raw.append((name, kind, bytes(data[start:start + size])))
        pos = start + size


_SIMPLE = {
    "int": "<i", "float": "<f", "double": "<d", "v2i": "<2i", "v2f": "<2f", "v2d": "<2d",
    "v3i": "<3i", "v3f": "<3f", "v3d": "<3d", "box2i": "<4i", "box2f": "<4f",
    "m33f": "<9f", "m33d": "<9d", "m44f": "<16f", "m44d": "<16d", "rational": "<iI",
    "timecode": "<II", "keycode": "<7i", "chromaticities": "<8f",
}
_BYTE = {"compression", "lineOrder", "envmap", "deepImageState"}


def _value(kind, raw, name):
    if kind == "chlist":
        return _channels(raw)
    if kind in _BYTE:
        if len(raw) != 1:
            raise ExrError(f"attribute {name!r} of type {kind} has {len(raw)} bytes")
        return raw[0]
    if kind == "string":
        return raw.decode("utf-8", "replace")
    if kind == "stringvector":
        out, pos = [], 0
        while pos + 4 <= len(raw):
            (n,) = struct.unpack_from("<i", raw, pos)
            if n < 0 or pos + 4 + n > len(raw):
                raise ExrError(f"damaged string vector {name!r}")
            out.append(raw[pos + 4:pos + 4 + n].decode("utf-8", "replace"))
            pos += 4 + n
        return out
    if kind == "tiledesc":
        if len(raw) != 9:
            raise ExrError(f"attribute {name!r} of type tiledesc has {len(raw)} bytes")
        tw, th = struct.unpack_from("<2I", raw)
        return (tw, th, raw[8] & 0x0F, raw[8] >> 4)
    fmt = _SIMPLE.get(kind)
    if fmt is None:
        return bytes(raw)
    if struct.calcsize(fmt) != len(raw):
        raise ExrError(f"attribute {name!r} of type {kind} has {len(raw)} bytes")
    value = struct.unpack(fmt, raw)
    return value[0] if len(value) == 1 else value


def _channels(raw):
    out, pos = [], 0
    while True:
        if pos >= len(raw):
            raise ExrError("channel list without its end")
        if raw[pos] == 0:
            return out
        end = raw.index(b"\0", pos)
        name = raw[pos:end].decode("utf-8", "replace")
        pixel_type, _, xs, ys = struct.unpack_from("<iiii", raw, end + 1)
        out.append(Channel(name, pixel_type, xs, ys))
        pos = end + 17
