"""The pure-Python multilayer EXR writer (decoded here by an independent reader of
the OpenEXR layout), the whole-file check of rendered EXRs against truncation,
and the stale-leftover rule of temporary files. No Blender."""

import glob
import os
import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest

from addon import atomic
from addon.passes.exr_whole import check_whole
from addon.passes.multilayer import HALF_MAX, codec_for, write_multilayer

REAL = sorted(glob.glob("/work/shared/realfiles/exr/*.exr"))


def _decode(path):
    """``{channel: (H, W) float32}`` of a single-part scanline EXR with NONE, ZIPS or
    ZIP compression, top row first, written from the OpenEXR file layout."""
    data = open(path, "rb").read()
    assert data[:4] == b"\x76\x2f\x31\x01" and struct.unpack_from("<i", data, 4)[0] == 2
    pos, attrs = 8, {}
    while data[pos] != 0:
        name_end = data.index(b"\0", pos)
        type_end = data.index(b"\0", name_end + 1)
        (size,) = struct.unpack_from("<i", data, type_end + 1)
        attrs[data[pos:name_end].decode()] = data[type_end + 5 : type_end + 5 + size]
        pos = type_end + 5 + size
    pos += 1
    channels, c = [], 0
    raw = attrs["channels"]
    while raw[c] != 0:
        end = raw.index(b"\0", c)
        channels.append((raw[c:end].decode(), struct.unpack_from("<i", raw, end + 1)[0]))
        c = end + 17
    x0, y0, x1, y1 = struct.unpack("<4i", attrs["dataWindow"])
    width, height = x1 - x0 + 1, y1 - y0 + 1
    compression = attrs["compression"][0]
    lines = {0: 1, 2: 1, 3: 16}[compression]
    chunks = (height + lines - 1) // lines
    offsets = struct.unpack_from(f"<{chunks}Q", data, pos)
    sizes = {1: 2, 2: 4}
    out = {name: np.zeros((height, width), np.float32) for name, _ in channels}
    for offset in offsets:
        y, length = struct.unpack_from("<ii", data, offset)
        block = data[offset + 8 : offset + 8 + length]
        rows = min(lines, height - y)
        expected = rows * width * sum(sizes[k] for _, k in channels)
        if compression and length < expected:
            delta = np.frombuffer(zlib.decompress(block), np.uint8).astype(np.int64)
            flat = (np.cumsum(delta - 128) + 128) & 0xFF  # undo the byte delta
            half = (len(flat) + 1) // 2
            block = np.empty(len(flat), np.uint8)
            block[0::2], block[1::2] = flat[:half], flat[half:]
            block = block.tobytes()
        assert len(block) == expected
        at = 0
        for row in range(y, y + rows):
            for name, kind in channels:
                n = width * sizes[kind]
                dtype = "<f2" if kind == 1 else "<f4"
                out[name][row] = np.frombuffer(block[at : at + n], dtype)
                at += n
    return out


@pytest.fixture
def image():
    rng = np.random.default_rng(7)
    rgba = (rng.random((37, 21, 4)) * 10).astype(np.float32)
    rgba[0, 0, 0] = 1e5  # above the half range
    rgba[1, 1, 1] = 0.0
    depth = (rng.random((37, 21)) * 100).astype(np.float32)
    depth[2, 2] = 1e10  # Blender's background depth
    return rgba, depth


@pytest.mark.parametrize("codec", ["NONE", "ZIPS", "ZIP"])
@pytest.mark.parametrize("half", [False, True])
def test_written_channels_come_back_exactly(tmp_path, image, codec, half):
    rgba, depth = image
    path = tmp_path / "f.exr"
    write_multilayer(path, "Layer B", {"Combined": ("RGBA", rgba), "Depth": ("Z", depth)},
                     codec=codec, half=half)
    check_whole(str(path))
    got = _decode(path)
    assert sorted(got) == ["Layer B.Combined.A", "Layer B.Combined.B", "Layer B.Combined.G",
                           "Layer B.Combined.R", "Layer B.Depth.Z"]
    want = np.clip(rgba, -HALF_MAX, HALF_MAX).astype(np.float16).astype(np.float32) if half else rgba
    for i, comp in enumerate("RGBA"):
        # Blender's rows go up from the bottom, the file's down from the top.
        assert np.array_equal(got[f"Layer B.Combined.{comp}"][::-1], want[..., i])
    assert np.array_equal(got["Layer B.Depth.Z"][::-1], depth)  # full float, 1e10 kept
    if half:
        assert got["Layer B.Combined.R"][-1, 0] == HALF_MAX  # clamped, not infinite


def test_zip_really_compresses_smooth_images(tmp_path):
    ramp = np.tile(np.linspace(0, 1, 256, dtype=np.float32), (64, 1))
    rgba = np.stack([ramp, ramp, ramp, np.ones_like(ramp)], axis=2)
    sizes = {}
    for codec in ("NONE", "ZIP"):
        write_multilayer(tmp_path / f"{codec}.exr", "L", {"Combined": ("RGBA", rgba)}, codec=codec)
        sizes[codec] = os.path.getsize(tmp_path / f"{codec}.exr")
    assert sizes["ZIP"] < sizes["NONE"] / 4


@pytest.mark.parametrize("bad, named", [
    (dict(layer=""), "name"),
    (dict(codec="PIZ"), "codec"),
    (dict(passes={"Combined": ("RGB", np.zeros((4, 4, 4), np.float32))}), "channels"),
    (dict(passes={"Combined": ("RGBA", np.zeros((4, 4, 4), np.float32)),
                  "Depth": ("Z", np.zeros((4, 5), np.float32))}), "same"),
    (dict(passes={}), "no passes"),
])
def test_bad_arguments_are_refused(tmp_path, bad, named):
    args = dict(layer="L", passes={"Combined": ("RGBA", np.zeros((4, 4, 4), np.float32))},
                codec="ZIP")
    args.update(bad)
    with pytest.raises(ValueError, match=named):
        write_multilayer(tmp_path / "x.exr", args["layer"], args["passes"], codec=args["codec"])
    assert not (tmp_path / "x.exr").exists()


def test_codecs_other_than_the_zip_family_are_written_as_zip_and_said_so():
    assert codec_for("ZIP") == ("ZIP", "")
    assert codec_for("NONE") == ("NONE", "")
    codec, note = codec_for("DWAA")
    assert codec == "ZIP" and "DWAA" in note and "ZIP" in note


def _truncations(data, count):
    step = max(1, len(data) // count)
    return sorted(set(range(0, len(data), step)) | {len(data) - 1, 4, 8})


@pytest.mark.parametrize("half", [False, True])
def test_every_truncation_of_a_written_file_is_refused(tmp_path, image, half):
    rgba, depth = image
    whole = tmp_path / "whole.exr"
    write_multilayer(whole, "L", {"Combined": ("RGBA", rgba), "Depth": ("Z", depth)},
                     codec="ZIP", half=half)
    data = whole.read_bytes()
    cut = tmp_path / "cut.exr"
    for size in _truncations(data, 150):
        cut.write_bytes(data[:size])
        with pytest.raises(ValueError):
            check_whole(str(cut))


def test_a_table_of_zeros_is_refused(tmp_path, image):
    # OpenEXR writes the chunk table last: a write that stopped early leaves zeros.
    rgba, _ = image
    path = tmp_path / "f.exr"
    write_multilayer(path, "L", {"Combined": ("RGBA", rgba)}, codec="NONE")
    data = bytearray(path.read_bytes())
    header_end = len(data) - 37 * (8 + 21 * 4 * 4) - 37 * 8  # 37 one-line chunks
    assert data[header_end - 1] == 0 and struct.unpack_from("<Q", data, header_end)[0] > 0
    data[header_end : header_end + 37 * 8] = bytes(37 * 8)
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="chunk 0 of 37 is missing"):
        check_whole(str(path))


@pytest.mark.skipif(not REAL, reason="third-party EXRs not present")
def test_third_party_scanline_files_are_whole_and_their_truncations_not(tmp_path):
    tried = 0
    for path in REAL:
        with open(path, "rb") as f:
            flags = struct.unpack("<i", f.read(8)[4:])[0]
        if flags & 0x200 or flags & 0x800:  # tiled or deep: not what a render writes
            continue
        if "early_eof" in path:  # OpenEXR's own test file that ends early
            with pytest.raises(ValueError, match="cut short"):
                check_whole(path)
            continue
        check_whole(path)
        data = open(path, "rb").read()
        cut = tmp_path / "cut.exr"
        for size in _truncations(data, 12):
            cut.write_bytes(data[:size])
            with pytest.raises(ValueError):
                check_whole(str(cut))
        tried += 1
    assert tried >= 5


def _dead_pid():
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_leftovers_are_stale_only_when_their_run_has_ended(tmp_path):
    kind = atomic.TMP_PREFIX
    mine = tmp_path / (atomic.owned_prefix(kind) + "a.exr")
    dead = tmp_path / (atomic.owned_prefix(kind).replace(str(os.getpid()), str(_dead_pid())) + "b")
    foreign_new = tmp_path / f"{kind}12-00000000-c.exr"
    foreign_old = tmp_path / f"{kind}12-00000000-d.exr"
    unowned_old = tmp_path / f"{kind}e.exr"  # written before names carried an owner
    other = tmp_path / "frame_0001.exr"
    for path in (mine, dead, foreign_new, foreign_old, unowned_old, other):
        path.write_bytes(b"x")
    old = os.path.getmtime(foreign_new) - atomic.STALE_AGE - 60
    for path in (foreign_old, unowned_old, other):
        os.utime(path, (old, old))
    removed = atomic.remove_stale(str(tmp_path), kind)
    assert sorted(map(os.path.basename, removed)) == sorted(
        p.name for p in (dead, foreign_old, unowned_old))
    assert mine.exists() and foreign_new.exists() and other.exists()
