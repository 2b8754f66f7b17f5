"""Raw 8-bit PNG files for the luminance-in-alpha encoding: every byte survives a
write and a read (straight alpha, no colour conversion), files from other writers
read the same (all five row filters, grey and RGB), and bad files are refused."""

import struct
import zlib

import numpy as np
import pytest

from addon.core import hdr_alpha, png

#: The pixel Blender's PNG writer un-premultiplies to [255, 255, 255, 29].
BLENDER_LOSES = (253, 197, 114, 29)


def _pixels(h=7, w=9, seed=0):
    px = np.random.default_rng(seed).integers(0, 256, (h, w, 4), dtype=np.uint8)
    px[0, 0] = BLENDER_LOSES
    px[1, 1] = (200, 100, 50, 0)  # full colour, no extra luminance: the usual pixel
    return px


def test_every_byte_survives_a_file(tmp_path):
    px = _pixels()
    path = png.write_rgba8(tmp_path / "enc.png", px)
    back = png.read_rgba8(str(path))
    assert back.dtype == np.uint8 and np.array_equal(back, px)
    assert tuple(back[0, 0]) == BLENDER_LOSES
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".rtfx-tmp-")]


def test_rows_are_stored_top_first(tmp_path):
    """Row 0 of the array is the bottom row, as in Blender; the file starts at the top."""
    px = np.zeros((2, 1, 4), np.uint8)
    px[0] = (1, 2, 3, 4)  # bottom
    px[1] = (9, 8, 7, 6)  # top
    data = png.encode_rgba8(px)
    idat = data.index(b"IDAT")
    (length,) = struct.unpack(">I", data[idat - 4:idat])
    raw = zlib.decompress(data[idat + 4:idat + 4 + length])
    assert raw == bytes([0, 9, 8, 7, 6, 0, 1, 2, 3, 4])


def _file(rows, w, colour, channels):
    """A PNG written the way another encoder might: given filter bytes per row."""
    def chunk(kind, body):
        return (struct.pack(">I", len(body)) + kind + body
                + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF))

    header = struct.pack(">IIBBBBB", w, len(rows), 8, colour, 0, 0, 0)
    return (png.SIGNATURE + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"".join(rows)))
            + chunk(b"IEND", b""))


def _filter(kind, line, prior, bpp):
    out = bytearray()
    for i, x in enumerate(line):
        a = line[i - bpp] if i >= bpp else 0
        b = prior[i]
        c = prior[i - bpp] if i >= bpp else 0
        pred = {0: 0, 1: a, 2: b, 3: (a + b) // 2, 4: png._paeth(a, b, c)}[kind]
        out.append((x - pred) & 0xFF)
    return bytes([kind]) + bytes(out)


@pytest.mark.parametrize("colour, channels", [(6, 4), (2, 3), (0, 1), (4, 2)])
def test_all_five_row_filters_and_colour_types_read(colour, channels):
    h, w = 10, 6
    top_first = np.random.default_rng(3).integers(0, 256, (h, w * channels), dtype=np.uint8)
    rows, prior = [], bytes(w * channels)
    for y in range(h):
        line = top_first[y].tobytes()
        rows.append(_filter(y % 5, line, prior, channels))
        prior = line
    got = png.decode_rgba8(_file(rows, w, colour, channels))[::-1]
    px = top_first.reshape(h, w, channels)
    if channels >= 3:
        assert np.array_equal(got[..., :3], px[..., :3])
    else:
        assert np.array_equal(got[..., :3], np.repeat(px[..., :1], 3, axis=2))
    assert np.array_equal(got[..., 3], px[..., -1] if channels in (2, 4) else np.full((h, w), 255))


def test_the_encoding_round_trips_through_a_png(tmp_path):
    img = np.ones((5, 6, 4), np.float32)
    img[..., :3] = np.linspace(0.0, 9.0, 5 * 6 * 3, dtype=np.float32).reshape(5, 6, 3)
    enc = hdr_alpha.encode(img)
    back = hdr_alpha.load_png(hdr_alpha.save_png(tmp_path / "e.png", enc))
    assert np.array_equal(back, enc)
    assert np.array_equal(hdr_alpha.decode(back), hdr_alpha.decode(enc))


def test_one_pixel_and_bad_files(tmp_path):
    one = np.array([[[1, 2, 3, 4]]], np.uint8)
    assert np.array_equal(png.decode_rgba8(png.encode_rgba8(one)), one)
    with pytest.raises(ValueError, match="at least 1x1"):
        png.encode_rgba8(np.zeros((0, 3, 4), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        png.encode_rgba8(np.zeros((2, 2, 4), np.float32))
    with pytest.raises(ValueError, match="not a PNG"):
        png.decode_rgba8(b"GIF89a")
    data = bytearray(png.encode_rgba8(_pixels()))
    data[-20] ^= 0xFF  # inside the image data
    with pytest.raises(ValueError, match="CRC|corrupt"):
        png.decode_rgba8(bytes(data), where="x.png")
    with pytest.raises(ValueError, match="truncated"):
        png.decode_rgba8(png.encode_rgba8(_pixels())[:-30])
    sixteen = _file([b"\x00" + bytes(8)], 1, 6, 4).replace(
        struct.pack(">IIBBBBB", 1, 1, 8, 6, 0, 0, 0), struct.pack(">IIBBBBB", 1, 1, 16, 6, 0, 0, 0))
    with pytest.raises(ValueError, match="CRC|8-bit"):
        png.decode_rgba8(sixteen)
    with pytest.raises(ValueError, match="no such file"):
        png.read_rgba8(str(tmp_path / "missing.png"))
