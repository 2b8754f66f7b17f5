"""The pure-Python multilayer EXR writer (read back by the structure check and the
numpy decoder ``apply`` uses), every truncation of what it writes refused by that
check, and the stale-leftover rule of temporary files. No Blender."""

import os
import struct
import subprocess
import sys

import numpy as np
import pytest

from addon.passes.exr_check import check
from addon.passes.exr_read import read_channels
from addon.passes.multilayer import HALF_MAX, codec_for, write_multilayer
from addon.util import atomic


def _decode(path):
    """``{channel: (H, W) float32}``, top row first, by the OpenEXR reader ``apply``
    uses (written apart from the writer)."""
    exr = check(str(path))
    assert len(exr.parts) == 1
    part = exr.parts[0]
    return read_channels(exr, part, part.channel_names())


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
    check(str(path))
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
            check(str(cut))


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
    with pytest.raises(ValueError):
        check(str(path))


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
