"""The OpenEXR structure check and the numpy decoder, without Blender: every real
file in the shared set, and a few hundred damaged files generated here. Nothing
may raise anything but ExrError (check) or ExrDataError (decode), and every
damage to the structure must be caught by the check before a decoder sees it."""

import os
import struct
import zlib

import numpy as np
import pytest

from addon.passes import exr_check, exr_read
from addon.passes.exr_check import ExrError
from tests import realfiles
from tests.exr_files import Part, exr_bytes, rgba, write_exr

REAL = realfiles.EXR
REAL_FILES = sorted(os.listdir(REAL)) if os.path.isdir(REAL) else []
needs_real = pytest.mark.skipif(not REAL_FILES, reason="third-party test files not present")

#: file -> (parts, compression of part 0, data window size of part 0, tiled)
EXPECTED = {
    "bl_callab_normal_zip32.exr": (1, "ZIP", (160, 90), False),
    "bl_lenna_eevee_dwaa.exr": (1, "DWAA", (160, 90), False),
    "cmapi_karma_cpu_solaris_one_crypto.exr": (1, "ZIPS", (140, 79), False),
    "exrs_crowskull_crow_dwa.exr": (1, "DWAA", (1920, 1080), False),
    "oei_Beachball_multipart.0001.exr": (10, "ZIPS", (877, 876), False),
    "oei_DisplayWindow_t01.exr": (1, "PIZ", (400, 300), False),
    "oei_LuminanceChroma_Flowers.exr": (1, "B44", (784, 734), False),
    "oei_MultiResolution_Bonita.exr": (1, "ZIP", (550, 832), True),
    "oei_MultiView_Adjuster.exr": (1, "B44A", (775, 678), False),
    "oei_ScanLines_CandleGlass.exr": (1, "PIZ", (1000, 810), False),
    "oei_ScanLines_Desk.exr": (1, "PIZ", (644, 874), False),
    "oei_TestImages_BrightRingsNanInf.exr": (1, "ZIP", (800, 800), False),
    "oei_TestImages_WideFloatRange.exr": (1, "PXR24", (500, 500), False),
    "oei_Tiles_GoldenGate.exr": (1, "PIZ", (1262, 860), True),
    "oex_comp_dwaa_v2.exr": (1, "DWAA", (587, 675), False),
}


def _smooth(h, w, dtype=np.float16):
    """Channels that compress (random data would be stored raw)."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    return {c: ((x * (i + 1) + y * 0.5) / (w + h)).astype(dtype) for i, c in enumerate("RGBA")}


@pytest.mark.parametrize("name", REAL_FILES)
def test_real_files_pass_or_name_what_is_wrong(name):
    path = os.path.join(REAL, name)
    if name == "oex_comp_early_eof_piz.exr":  # damaged upstream on purpose: ends early
        with pytest.raises(ExrError, match=r"oex_comp_early_eof_piz.exr: truncated"):
            exr_check.check(path)
        return
    exr = exr_check.check(path)
    parts, codec, size, tiled = EXPECTED[name]
    assert len(exr.parts) == parts
    p = exr.parts[0]
    assert (p.compression_name, (p.width, p.height), p.tiles is not None) == (codec, size, tiled)
    assert len(p.offsets) == p.chunk_count()


@needs_real
def test_real_file_details():
    beach = exr_check.check(os.path.join(REAL, "oei_Beachball_multipart.0001.exr"))
    assert [(p.name, p.view) for p in beach.parts[:2]] == [("rgba_right", "right"),
                                                           ("depth_left", "left")]
    assert beach.parts[0].display_window == (0, 0, 2047, 1555)
    assert beach.parts[0].data_window == (654, 245, 1530, 1120)
    adjuster = exr_check.check(os.path.join(REAL, "oei_MultiView_Adjuster.exr"))
    assert adjuster.views == ["center", "left", "right"]
    flowers = exr_check.check(os.path.join(REAL, "oei_LuminanceChroma_Flowers.exr"))
    assert [(c.name, c.x_sampling) for c in flowers.parts[0].channels] == [
        ("BY", 2), ("RY", 2), ("Y", 1)]
    # Bonita is mip-mapped: 128x128 tiles over 550x832 and every smaller level.
    bonita = exr_check.check(os.path.join(REAL, "oei_MultiResolution_Bonita.exr")).parts[0]
    assert bonita.tiles == (128, 128, 1, 0) and bonita.chunk_count() == 58


@needs_real
def test_header_attributes_decode_values():
    attrs = exr_check.header_attributes(os.path.join(REAL, "cmapi_karma_cpu_solaris_one_crypto.exr"))
    assert attrs["dataWindow"] == (0, 0, 139, 78)
    assert attrs["pixelAspectRatio"] == 1.0
    assert attrs["renderTime_s"] == "0.34"
    assert len(attrs["worldToCamera"]) == 16 and attrs["worldToCamera"][15] == 1.0
    assert isinstance(attrs["renderMemory"], float)
    gg = exr_check.header_attributes(os.path.join(REAL, "oei_Tiles_GoldenGate.exr"))
    assert gg["expTime"] == 8.0 and gg["focus"] == float("inf")
    assert isinstance(gg["preview"], bytes)  # a type not decoded here comes back raw


def test_header_attributes_by_part_name(tmp_path):
    path = write_exr(tmp_path / "m.exr", [Part(rgba(4, 5), name="beauty", view="left"),
                                          Part({"Z": np.ones((4, 5), np.float32)}, name="depth")])
    assert exr_check.header_attributes(str(path), "depth")["name"] == "depth"
    assert exr_check.header_attributes(str(path), 0)["view"] == "left"
    with pytest.raises(ExrError, match="no part named 'nope'.*beauty, depth"):
        exr_check.header_attributes(str(path), "nope")


@pytest.mark.parametrize("compression", [0, 1, 2, 3])
@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.uint32])
def test_decoder_round_trips_every_codec_it_reads(tmp_path, compression, dtype):
    channels = _smooth(37, 23, dtype if dtype != np.uint32 else np.float32)
    if dtype == np.uint32:
        channels = {k: (v * 1000).astype(np.uint32) for k, v in channels.items()}
    path = write_exr(tmp_path / "a.exr", Part(channels, compression=compression))
    exr = exr_check.check(path)
    got = exr_read.read_channels(exr, exr.parts[0], list("RGBA"))
    for c in "RGBA":
        np.testing.assert_array_equal(got[c], channels[c].astype(np.float32))


def test_decoder_tiles_and_multipart_windows(tmp_path):
    channels = _smooth(21, 30)
    z = np.arange(12 * 7, dtype=np.float32).reshape(12, 7)
    path = write_exr(tmp_path / "t.exr", [
        Part(channels, tiles=(8, 8), name="beauty"),
        Part({"Z": z}, name="depth", data_origin=(5, 3), display=(0, 0, 29, 20)),
    ])
    exr = exr_check.check(path)
    got = exr_read.read_channels(exr, exr.parts[0], ["G"])
    np.testing.assert_array_equal(got["G"], channels["G"].astype(np.float32))
    depth = exr.parts[1]
    assert depth.data_window == (5, 3, 11, 14)
    np.testing.assert_array_equal(exr_read.read_channels(exr, depth, ["Z"])["Z"], z)


# --- damaged files ---------------------------------------------------------------

def _good():
    return exr_bytes(Part(_smooth(40, 24), compression=3))


def _good_multipart():
    return exr_bytes([Part(_smooth(20, 10), name="a"), Part(_smooth(18, 10), name="b",
                                                            tiles=(4, 4), compression=2)])


def _check_bytes(tmp_path, data, name="x.exr"):
    path = tmp_path / name
    path.write_bytes(data)
    return exr_check.check(str(path))


@pytest.mark.parametrize("make", [_good, _good_multipart])
def test_every_truncation_is_caught_by_the_check(tmp_path, make):
    data = make()
    path = tmp_path / "cut.exr"
    cuts = sorted(set([0, 1, 3, 4, 7, 8, 9, 20, 100] + list(range(200, len(data), 97))
                      + [len(data) - 1, len(data) - 5]))
    for cut in cuts:
        path.write_bytes(data[:cut])
        with pytest.raises(ExrError) as info:
            exr_check.check(str(path))
        assert str(path) in str(info.value), cut
    assert len(cuts) > 20


def test_four_byte_magic_and_empty_file(tmp_path):
    for data, match in ((b"", "not an OpenEXR"), (exr_check.MAGIC, "truncated"),
                        (b"\x89PNG\r\n\x1a\n" + b"\0" * 40, "not an OpenEXR")):
        with pytest.raises(ExrError, match=match):
            _check_bytes(tmp_path, data)


def test_header_only_and_offsets_past_the_end(tmp_path):
    data = _good()
    exr = _check_bytes(tmp_path, data)
    table = min(exr.parts[0].offsets) - 8 * exr.parts[0].chunk_count()
    with pytest.raises(ExrError, match="truncated.*chunk table"):
        _check_bytes(tmp_path, data[:table])
    for i in range(exr.parts[0].chunk_count()):
        for bad in (len(data), len(data) + 10**6, 2**63, 0, 5):
            damaged = bytearray(data)
            struct.pack_into("<Q", damaged, table + 8 * i, bad)
            with pytest.raises(ExrError, match=r"chunk \d+ is at byte"):
                _check_bytes(tmp_path, bytes(damaged))


def _patch_attr(data, name, payload):
    key = name.encode() + b"\0"
    at = data.index(key)
    kind_end = data.index(b"\0", at + len(key))
    start = kind_end + 5
    size = struct.unpack_from("<i", data, kind_end + 1)[0]
    assert len(payload) == size
    return data[:start] + payload + data[start + size:]


@pytest.mark.parametrize("code", [10, 11, 12, 99, 255])
def test_unknown_compression(tmp_path, code):
    with pytest.raises(ExrError, match=f"x.exr: unknown compression {code}"):
        _check_bytes(tmp_path, _patch_attr(_good(), "compression", bytes([code])))


@pytest.mark.parametrize("window", [
    (0, 0, 99999, 99999), (0, 0, -1, 10), (10, 10, 0, 0), (0, 0, 70000, 0),
    (-2**31, 0, 2**31 - 1, 0), (0, 0, 20000, 20000),
])
@pytest.mark.parametrize("which", ["dataWindow", "displayWindow"])
def test_inverted_or_absurd_windows(tmp_path, window, which):
    data = _patch_attr(_good(), which, struct.pack("<4i", *window))
    with pytest.raises(ExrError, match="window"):
        _check_bytes(tmp_path, data)


def test_a_window_that_disagrees_with_the_chunks(tmp_path):
    # A sound-looking header whose data window is taller than the chunks written.
    data = _patch_attr(_good(), "dataWindow", struct.pack("<4i", 0, 0, 23, 400))
    with pytest.raises(ExrError):
        _check_bytes(tmp_path, data)


def test_deep_and_unknown_flags(tmp_path):
    data = bytearray(_good())
    data[5] |= 0x08  # deep flag
    with pytest.raises(ExrError, match="deep"):
        _check_bytes(tmp_path, bytes(data))
    data = bytearray(_good())
    data[6] |= 0x80
    with pytest.raises(ExrError, match="flags"):
        _check_bytes(tmp_path, bytes(data))
    data = bytearray(_good())
    data[4] = 1
    with pytest.raises(ExrError, match="version 1"):
        _check_bytes(tmp_path, bytes(data))


def test_byte_flips_in_the_header_never_escape_as_other_errors(tmp_path):
    data = _good()
    part = _check_bytes(tmp_path, data).parts[0]
    table = min(part.offsets) - 8 * part.chunk_count()
    rng = np.random.default_rng(7)
    caught = passed = 0
    for pos in rng.choice(np.arange(8, table), size=min(150, table - 8), replace=False):
        for value in (0x00, 0xFF, data[pos] ^ 0x10):
            damaged = bytearray(data)
            damaged[pos] = value
            try:
                exr = _check_bytes(tmp_path, bytes(damaged))
            except ExrError:
                caught += 1
                continue
            passed += 1
            # A header that still checks out decodes or fails as damaged data.
            try:
                exr_read.read_channels(exr, exr.parts[0], exr.parts[0].channel_names()[:1])
            except ExrError:
                pass
    assert caught > 100 and caught + passed == 3 * min(150, table - 8)


def test_byte_flips_in_the_data_fail_as_damaged_data(tmp_path):
    data = _good()
    exr = _check_bytes(tmp_path, data)
    part = exr.parts[0]
    rng = np.random.default_rng(11)
    damaged_data = 0
    for offset in part.offsets:
        length = struct.unpack_from("<i", data, offset + 4)[0]
        for pos in rng.integers(offset + 8, offset + 8 + length, size=8):
            damaged = bytearray(data)
            damaged[pos] ^= 0x5A
            exr = _check_bytes(tmp_path, bytes(damaged))  # the structure is intact
            try:
                exr_read.read_channels(exr, exr.parts[0], list("RGBA"))
            except exr_read.ExrDataError as exc:
                assert "x.exr: damaged data in chunk" in str(exc)
                damaged_data += 1
    # zlib's checksum catches every flip inside a compressed chunk
    assert damaged_data == 8 * len(part.offsets)


def test_chunk_headers_that_lie(tmp_path):
    data = _good()
    exr = _check_bytes(tmp_path, data)
    first = exr.parts[0].offsets[1]
    for field, value, match in ((0, 3, "scan line 3"), (0, 10**6, "scan line"),
                                (4, -1, "claims -1 bytes"), (4, 10**7, "claims"),
                                (0, 0, "appears twice")):
        damaged = bytearray(data)
        struct.pack_into("<i", damaged, first + field, value)
        with pytest.raises(ExrError, match=match):
            _check_bytes(tmp_path, bytes(damaged))


def test_a_zip_chunk_that_unpacks_to_the_wrong_size(tmp_path):
    raw = zlib.compress(b"\0" * 10)
    data = bytearray(_good())
    exr = _check_bytes(tmp_path, bytes(data))
    offset = exr.parts[0].offsets[0]
    length = struct.unpack_from("<i", data, offset + 4)[0]
    data[offset + 8:offset + 8 + len(raw)] = raw
    data[offset + 8 + len(raw):offset + 8 + length] = b"\0" * (length - len(raw))
    exr = _check_bytes(tmp_path, bytes(data))
    with pytest.raises(exr_read.ExrDataError, match="unpacked"):
        exr_read.read_channels(exr, exr.parts[0], ["R"])


def test_a_missing_file_and_a_folder(tmp_path):
    with pytest.raises(ExrError, match="no such file"):
        exr_check.check(str(tmp_path / "nope.exr"))
    with pytest.raises(ExrError, match="not a regular file"):
        exr_check.check(str(tmp_path))


def test_the_check_decoder_and_layer_rules_need_no_blender(tmp_path):
    """Farm tools and the render side import these without Blender."""
    import subprocess
    import sys

    path = write_exr(tmp_path / "a.exr", Part(_smooth(5, 7)))
    code = (
        "import sys; sys.modules['bpy'] = None; sys.path.insert(0, sys.argv[1])\n"
        "from addon.passes import exr_check, exr_layers, exr_read, read\n"
        "exr = exr_check.check(sys.argv[2])\n"
        "print(read.read_exr(sys.argv[2], ['image'], exr=exr)[0]['image'].shape)\n"
    )
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    proc = subprocess.run([sys.executable, "-c", code, root, path], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "(5, 7, 4)"
