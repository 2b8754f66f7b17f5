"""Write a multilayer OpenEXR file from numpy arrays, in pure Python.

Blender writes multilayer EXRs only from a render result: an image made from
pixels ("Did not write, no Multilayer Image") cannot be saved as one, and a
compositor-only render adds an unnamed ``Combined`` layer beside the composite.
A finished RTFX frame is therefore written here: one scanline part whose channels
are ``LAYER.PASS.C`` (``ViewLayer.Combined.R``, ``ViewLayer.Depth.Z``...), the
naming Blender's own multilayer files use, so Blender, Nuke and OpenEXR read it
as a view layer with its passes.

Compression: ``NONE``, ``ZIPS`` (one line per chunk) and ``ZIP`` (16 lines) are
written; :func:`codec_for` says which one a scene's codec becomes. Colour is
half or full float as asked; scalar and vector passes (depth, normals, AOVs) are
always full float, as Blender writes them (half floats overflow at 65504, and
Blender's background depth is about 1e10); half colour is clamped to +-65504.
"""

import struct
import zlib

import numpy as np

MAGIC = b"\x76\x2f\x31\x01"
#: Codecs written here -> (OpenEXR compression id, scanlines per chunk).
CODECS = {"NONE": (0, 1), "ZIPS": (2, 1), "ZIP": (3, 16)}
_HALF, _FLOAT = 1, 2
HALF_MAX = 65504.0
_DTYPES = {_HALF: np.dtype("<f2"), _FLOAT: np.dtype("<f4")}


def codec_for(codec):
    """The codec a multilayer RTFX frame is written with for a scene codec:
    ``(codec, note)``, the note empty when it is the scene's own. Codecs other than
    the zip family (PIZ, PXR24, B44, DWAA...) become ZIP, which is lossless."""
    codec = (codec or "NONE").upper()
    if codec in CODECS:
        return codec, ""
    return "ZIP", (f"the scene's EXR codec {codec} is not written into multilayer "
                   "RTFX frames; they are written with ZIP (lossless)")


def _attribute(name, kind, value):
    return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(value)) + value


def _header(width, height, channels, compression):
    chlist = b"".join(
        name.encode() + b"\0" + struct.pack("<iB3xii", kind, 0, 1, 1) for name, kind in channels
    ) + b"\0"
    box = struct.pack("<4i", 0, 0, width - 1, height - 1)
    return b"".join([
        _attribute("channels", "chlist", chlist),
        _attribute("compression", "compression", bytes([compression])),
        _attribute("dataWindow", "box2i", box),
        _attribute("displayWindow", "box2i", box),
        _attribute("lineOrder", "lineOrder", b"\0"),
        _attribute("pixelAspectRatio", "float", struct.pack("<f", 1.0)),
        _attribute("screenWindowCenter", "v2f", struct.pack("<2f", 0.0, 0.0)),
        _attribute("screenWindowWidth", "float", struct.pack("<f", 1.0)),
        # Blender recognises its multilayer files by this attribute.
        _attribute("BlenderMultiChannel", "string", b"Blender V2.55.1 and newer"),
    ]) + b"\0"


def _zip(raw):
    """OpenEXR's ZIP transform: bytes split into even/odd halves, delta-coded, zlib."""
    data = np.frombuffer(raw, np.uint8)
    data = np.concatenate([data[0::2], data[1::2]])
    delta = data.copy()
    delta[1:] = (data[1:].astype(np.int16) - data[:-1] + 128 + 256) & 0xFF
    packed = zlib.compress(delta.tobytes(), 6)
    return packed if len(packed) < len(raw) else raw  # stored raw when it does not shrink


def _planes(layer, passes, half):
    """``[(channel name, pixel type, (H, W) array top row first)]`` sorted by name
    (OpenEXR stores channels in name order)."""
    out = []
    for pass_name, (components, pixels) in passes.items():
        pixels = np.asarray(pixels, np.float32)
        if pixels.ndim == 2:
            pixels = pixels[..., None]
        if pixels.shape[2] != len(components):
            raise ValueError(f"multilayer: pass {pass_name!r} has {pixels.shape[2]} channels, "
                             f"expected {len(components)} ({components})")
        kind = _HALF if half and pass_name == "Combined" else _FLOAT
        if kind == _HALF:  # HDR highlights stay the brightest half, not infinity
            pixels = np.clip(pixels, -HALF_MAX, HALF_MAX)
        for i, comp in enumerate(components):
            out.append((f"{layer}.{pass_name}.{comp}", kind, pixels[::-1, :, i]))
    return sorted(out, key=lambda plane: plane[0])


def write_multilayer(path, layer, passes, *, codec="ZIP", half=False):
    """Write ``passes`` of view layer ``layer`` to the multilayer EXR ``path``.

    passes: ``{pass name: (components, array)}``, e.g. ``{"Combined": ("RGBA",
    (H, W, 4) array), "Depth": ("Z", (H, W) array)}``; arrays in Blender's pixel
    order (row 0 at the bottom), linear float. ``codec``: a key of
    :data:`CODECS`. ``half``: the Combined pass as 16-bit floats.
    The caller makes the write atomic (:func:`addon.util.atomic.atomic_path`)."""
    if codec not in CODECS:
        raise ValueError(f"multilayer: codec {codec!r} not written here (use {', '.join(CODECS)})")
    if not layer:
        raise ValueError("multilayer: the view layer needs a name")
    planes = _planes(layer, passes, half)
    if not planes:
        raise ValueError("multilayer: no passes to write")
    height, width = planes[0][2].shape
    if any(p[2].shape != (height, width) for p in planes) or not width or not height:
        raise ValueError("multilayer: every pass must have the same, non-empty size")
    compression, lines = CODECS[codec]
    header = MAGIC + struct.pack("<i", 2) + _header(width, height, [p[:2] for p in planes],
                                                    compression)
    typed = [plane.astype(_DTYPES[kind]) for _, kind, plane in planes]
    chunks = []
    for y in range(0, height, lines):
        # Within a chunk: line by line, and in each line every channel in turn.
        raw = b"".join(p[row].tobytes() for row in range(y, min(y + lines, height)) for p in typed)
        data = raw if compression == 0 else _zip(raw)
        chunks.append(struct.pack("<ii", y, len(data)) + data)
    offset = len(header) + 8 * len(chunks)
    table = []
    for chunk in chunks:
        table.append(struct.pack("<Q", offset))
        offset += len(chunk)
    with open(path, "wb") as f:
        f.write(header)
        f.write(b"".join(table))
        for chunk in chunks:
            f.write(chunk)
    return path
