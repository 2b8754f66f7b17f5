"""``apply`` on OpenEXR files other tools made (the shared set of real files) and
on files built here to hold each case: display windows, tiny sizes, additive
light, lone channels, and damage of every kind. Exit status 2 for a file refused
before anything is written, 1 for a file whose data fails, never a crash."""

import json
import os
import struct
import subprocess
import sys

import numpy as np
import pytest

from addon import cli
from tests import realfiles
from tests.exr_files import Part, exr_bytes, rgba, write_exr

pytestmark = pytest.mark.blender

REAL = realfiles.EXR
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REFUSED = {  # real files refused up front, and what the message says
    "oex_comp_early_eof_piz.exr": "truncated OpenEXR header",
    "oei_LuminanceChroma_Flowers.exr": "luminance/chroma",
}
#: display window size of each real file the batch writes
DISPLAY = {
    "oei_Beachball_multipart.0001.exr": (2048, 1556),
    "exrs_crowskull_crow_dwa.exr": (1920, 1080),
    "cmapi_karma_cpu_solaris_one_crypto.exr": (140, 79),
    "oei_TestImages_WideFloatRange.exr": (500, 500),
}


def _real():
    if not os.path.isdir(REAL):
        pytest.skip(f"{REAL} is not here")
    return sorted(os.path.join(REAL, n) for n in os.listdir(REAL))


def _load(path):
    from addon.passes.read import load_pixels

    return load_pixels(str(path))


def test_every_real_file_is_read_or_refused_by_name(bpy, tmp_path, capsys):
    files = _real()
    out = tmp_path / "out"
    out.mkdir()
    assert cli.main(["apply", *files, "-o", str(out), "--format", "exr",
                     "--effects", "glare"]) == 2
    err = capsys.readouterr().err
    for name, says in REFUSED.items():
        assert f"{name}: {says}" in err, err
    assert f"{len(REFUSED)} of {len(files)} inputs refused; nothing written" in err
    assert os.listdir(out) == []
    good = [f for f in files if os.path.basename(f) not in REFUSED]
    assert cli.main(["apply", *good, "-o", str(out), "--format", "exr",
                     "--effects", "glare"]) == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "single channel 'G' read as grey (R = G = B = G), as Blender shows it" in text
    assert "view 'left' of right, left" in text
    written = sorted(os.listdir(out))
    assert len(written) == len(good)
    for name, (w, h) in DISPLAY.items():
        assert _load(out / name).shape[:2] == (h, w), name


def _blender_single_layer(path):
    """Blender's own reading of a single-layer file (RGBA only), top row first."""
    pixels = _load(path)
    return pixels[::-1]


@pytest.mark.parametrize("name", [
    "oei_ScanLines_Desk.exr",  # PIZ: through Blender
    "exrs_crowskull_crow_dwa.exr",  # DWAA: through Blender, R, G, B kept together
    "oei_TestImages_BrightRingsNanInf.exr",  # ZIP: numpy, NaN and Inf kept
    "oei_Tiles_GoldenGate.exr",  # PIZ tiles
    "oei_MultiResolution_Bonita.exr",  # ZIP mip-mapped tiles: numpy
    "oei_TestImages_WideFloatRange.exr",  # PXR24, lone G: numpy
])
def test_reading_matches_blenders_own_reader_exactly(bpy, name):
    from addon.passes.read import read_exr

    path = os.path.join(_real()[0].rsplit("/", 1)[0], name)
    ours = read_exr(path, ["image"])[0]["image"][::-1]
    theirs = _blender_single_layer(path)
    channels = 4 if name in ("oei_ScanLines_Desk.exr", "exrs_crowskull_crow_dwa.exr") else 3
    np.testing.assert_array_equal(ours[..., :channels], theirs[..., :channels])


def test_blender_multilayer_dwaa_matches_the_compositor_split(bpy, tmp_path):
    """The renamed single-part copy decodes DWAA exactly as Blender's Image node
    does on the original file."""
    from addon.passes import exr_blender
    from addon.passes.read import read_exr

    path = os.path.join(REAL, "bl_lenna_eevee_dwaa.exr")
    _real()
    ours = read_exr(path, ["image", "depth"])[0]
    image = bpy.data.images.load(path, check_existing=False)
    try:
        theirs = exr_blender.composite_sockets(image, ["Combined", "Depth"], 160, 90,
                                               str(tmp_path), layer="RenderLayer")
    finally:
        bpy.data.images.remove(image)
    np.testing.assert_array_equal(ours["image"][::-1], theirs["Combined"])
    np.testing.assert_array_equal(ours["depth"][::-1], theirs["Depth"][..., 0])
    assert ours["image"][..., :3].max() > 0.1  # not a black frame


def test_depth_names_of_real_files(bpy):
    from addon.passes.read import read_exr

    _real()
    crow = read_exr(os.path.join(REAL, "exrs_crowskull_crow_dwa.exr"), ["image", "depth"])
    assert crow[1].sources["depth"].channels == ["Z"]
    z = crow[0]["depth"]
    assert z.shape == (1080, 1920) and np.isfinite(z).all() and z.min() > 0
    beach, sel = read_exr(os.path.join(REAL, "oei_Beachball_multipart.0001.exr"),
                          ["image", "depth"])
    assert (sel.sources["image"].part, sel.sources["depth"].part) == (4, 1)  # rgba_left, depth_left
    # depth_left's data window is 877x876 at (688, 245) in a 2048x1556 frame: outside it
    # there is nothing, which reads as Blender's far depth.
    d = beach["depth"][::-1]
    assert d.shape == (1556, 2048) and d[0, 0] == 1e10 and d[245, 688] < 1e10
    callab = read_exr(os.path.join(REAL, "bl_callab_normal_zip32.exr"), ["depth", "normal"])
    assert callab[1].sources["depth"].channels == ["View Layer.Depth.Z"]
    assert callab[0]["normal"].shape == (90, 160, 3)


def test_karma_depth_missing_lists_what_is_there(bpy, tmp_path, capsys):
    _real()
    path = os.path.join(REAL, "cmapi_karma_cpu_solaris_one_crypto.exr")
    assert cli.main(["apply", path, "-o", str(tmp_path / "o.exr"), "--effects", "dof"]) == 2
    err = capsys.readouterr().err
    assert "no depth pass found" in err and "CryptoObject00 (A,B,G,R; part 0)" in err
    assert not (tmp_path / "o.exr").exists()


def test_a_file_without_a_camera_record_says_whose_lens_is_used(bpy, tmp_path, capsys):
    # Another renderer's file carries no RTFX camera record: with Use Scene Camera on,
    # the settings' own lens is used, and the user is told so, with the values.
    _real()
    path = os.path.join(REAL, "bl_callab_normal_zip32.exr")
    chain = ["--effects", "dof", "--set", "dof.f_stop=2.8"]
    assert cli.main(["apply", path, "-o", str(tmp_path / "o.exr"), *chain]) == 0
    err = capsys.readouterr().err
    assert "Use Scene Camera is on but there is no camera" in err and "f_stop=2.8" in err
    assert (tmp_path / "o.exr").exists()
    assert cli.main(["apply", path, "-o", str(tmp_path / "p.exr"), *chain,
                     "--set", "dof.use_camera=false"]) == 0
    assert "no camera" not in capsys.readouterr().err


def test_view_and_part_choices(bpy, tmp_path, capsys):
    _real()
    beach = os.path.join(REAL, "oei_Beachball_multipart.0001.exr")
    from addon.passes.read import read_exr

    left = read_exr(beach, ["image"])[0]["image"]
    right, sel = read_exr(beach, ["image"], view="right")
    assert sel.sources["image"].part == 0  # rgba_right
    # the two eyes differ (the ball sits 34 px apart in their data windows)
    assert np.abs(left - right["image"]).max() > 0.1
    part = read_exr(beach, ["image"], part="rgba_right")[0]["image"]
    np.testing.assert_array_equal(part, right["image"])
    for args, says in ((["--view", "centre"], "views right, left"),
                       (["--part", "7x"], "parts 0 'rgba_right'"),
                       (["--layer", "nope"], "--layer 'nope': not in the file")):
        assert cli.main(["apply", beach, "-o", str(tmp_path / "o.exr"), "--effects", "glare",
                         *args]) == 2
        assert says in capsys.readouterr().err


# --- files built here ---------------------------------------------------------------

def _apply(paths, out, *args):
    return cli.main(["apply", *map(str, paths), "-o", str(out), *args])


def test_display_window_is_the_frame(bpy, tmp_path, capsys):
    """A crop (data window inside the display window) and the full frame it was cut
    from give the same result where the crop has pixels: sizes follow the display
    window, not the data window."""
    rng = np.random.default_rng(5)
    full = {c: (rng.random((60, 80)) * 0.2).astype(np.float32) for c in "RGB"}
    full["A"] = np.ones((60, 80), np.float32)
    for c in "RGB":
        full[c][30, 40] = 500.0  # a bright point for the glare to spread
    crop = {c: v[20:45, 25:70] for c, v in full.items()}
    a = write_exr(tmp_path / "full.exr", Part(full))
    b = write_exr(tmp_path / "crop.exr", Part(crop, data_origin=(25, 20), display=(0, 0, 79, 59)))
    over = {c: np.pad(v, 5, mode="edge") for c, v in full.items()}  # overscan: 5 px beyond
    o = write_exr(tmp_path / "over.exr", Part(over, data_origin=(-5, -5), display=(0, 0, 79, 59)))
    glare = ["--effects", "glare", "--set", "glare.streaks=0"]
    for src in (a, b, o):
        assert _apply([src], tmp_path / ("out_" + os.path.basename(src)), *glare,
                      "--alpha", "keep") == 0, capsys.readouterr().err
    ra, rb, ro = (_load(tmp_path / f"out_{n}.exr")[::-1] for n in ("full", "crop", "over"))
    assert ra.shape == rb.shape == ro.shape == (60, 80, 4)
    np.testing.assert_allclose(ro, ra, atol=1e-6)  # overscan pixels are cropped away
    # outside the crop: nothing (alpha 0); inside, the glare of the same point
    assert rb[:20, :, 3].max() == 0 and rb[25, 30, 3] == 1
    inside = rb[20:45, 25:70, :3] - crop_glare_free(crop)
    expect = ra[20:45, 25:70, :3] - crop_glare_free(crop)
    assert np.abs(inside - expect).max() < 0.05 * np.abs(expect).max()


def crop_glare_free(channels):
    return np.stack([channels[c] for c in "RGB"], axis=-1)


@pytest.mark.parametrize("size", [(1, 1), (2, 2), (1, 4000), (4000, 1)])
def test_tiny_and_thin_images_keep_their_size(bpy, tmp_path, capsys, size):
    h, w = size
    channels = {**rgba(h, w, seed=1), "Z": np.linspace(1, 50, h * w, dtype=np.float32).reshape(h, w)}
    path = write_exr(tmp_path / "in.exr", Part(channels))
    out = tmp_path / "out.exr"
    assert _apply([path], out, "--effects", "glare,dof,edges", "--set", "dof.use_camera=false",
                  "--set", "dof.focus_distance=5") == 0, capsys.readouterr().err
    got = _load(out)
    assert got.shape == (h, w, 4) and np.isfinite(got).all()


def _candle(tmp_path):
    """Additive light: colour with alpha 0 in a transparent frame, as flames are stored."""
    c = {ch: np.zeros((30, 40), np.float32) for ch in "RGBA"}
    c["R"][15, 20], c["G"][15, 20], c["B"][15, 20] = 300.0, 120.0, 30.0
    c["R"][20:25, 5:10] = 0.5  # a dim opaque patch
    c["A"][20:25, 5:10] = 1.0
    return write_exr(tmp_path / "candle.exr", Part(c))


@pytest.mark.parametrize("mode", ["premultiplied", "keep", "opaque"])
def test_alpha_modes_keep_the_effect_visible(bpy, tmp_path, capsys, mode):
    src = _candle(tmp_path)
    png = tmp_path / f"{mode}.png"
    assert _apply([src], png, "--effects", "glare", "--alpha", mode) == 0, capsys.readouterr().err
    got = _load(png)[::-1]  # straight alpha, as the PNG holds it
    a = got[..., 3]
    if mode == "keep":
        assert a[15, 20] == 0 and a[22, 7] == 1  # the flame is hidden in a PNG
    elif mode == "opaque":
        assert a.min() == 1
    else:
        assert a[15, 20] == 1 and a[22, 7] == 1 and a[0, 0] < 0.05
        halo = a[15, 28]  # the glare 8 px from the flame: partly covering, visible
        assert 0.05 < halo < 1 and got[15, 28, 0] > 0.3


def test_single_channel_files(bpy, tmp_path, capsys):
    y = (np.arange(12, dtype=np.float32).reshape(3, 4) / 10)
    grey = write_exr(tmp_path / "y.exr", Part({"Y": y}))
    green = write_exr(tmp_path / "g.exr", Part({"G": y}))
    chroma = write_exr(tmp_path / "yc.exr", Part({"Y": y, "RY": y, "BY": y}))
    assert _apply([grey, green], tmp_path / "o", "--effects", "", "--format", "exr") == 0
    text = capsys.readouterr().out
    assert "single channel 'Y' read as grey (R = G = B = Y)" in text
    assert "single channel 'G' read as grey (R = G = B = G)" in text
    for name in ("y.exr", "g.exr"):
        g = _load(tmp_path / "o" / name)[::-1]
        for c in range(3):
            np.testing.assert_array_equal(g[..., c], y)
        assert g[..., 3].min() == 1
    assert _apply([chroma], tmp_path / "c.exr", "--effects", "glare") == 2
    assert "yc.exr: luminance/chroma channels" in capsys.readouterr().err


def test_apply_without_an_effect_says_so(bpy, tmp_path, capsys):
    src = write_exr(tmp_path / "in.exr", Part(rgba(4, 4)))
    assert _apply([src], tmp_path / "o.exr") == 2
    assert "no effect to apply" in capsys.readouterr().err
    assert not (tmp_path / "o.exr").exists()


# --- damaged files, in a child process so that a crash is seen, not suffered ------------

CHILD = r"""
import json, os, sys, tempfile
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp())
sys.path.insert(0, sys.argv[1])
from addon import cli
cases = json.load(open(sys.argv[2]))
for name, paths, out in cases:
    print("start", name, flush=True)
    status = cli.main(["apply", *paths, "-o", out, "--effects", "glare", "--format", "exr"])
    print("status", name, status, flush=True)
"""


def _damaged_cases(tmp_path):
    """(name, [paths], expected statuses) for damaged copies of a ZIP file made here and
    of real PIZ and DWAA files (read through Blender)."""
    smooth = {c: np.linspace(0, i + 1, 40 * 24, dtype=np.float32).reshape(40, 24)
              for i, c in enumerate("RGBA")}
    sources = {"zip": exr_bytes(Part(smooth, compression=3))}
    for key, name in (("piz", "oei_DisplayWindow_t01.exr"), ("dwaa", "bl_lenna_eevee_dwaa.exr")):
        with open(os.path.join(REAL, name), "rb") as f:
            sources[key] = f.read()
    from addon.passes.exr_check import check

    cases, rng = [], np.random.default_rng(3)
    good = tmp_path / "good.exr"
    good.write_bytes(sources["zip"])
    for key, data in sources.items():
        probe = tmp_path / f"probe_{key}.exr"
        probe.write_bytes(data)
        part = check(str(probe)).parts[0]
        table = min(part.offsets) - 8 * len(part.offsets)

        def add(label, damaged, expect, key=key):
            path = tmp_path / f"{key}_{label}.exr"
            path.write_bytes(bytes(damaged))
            cases.append((f"{key} {label}", [str(path)], expect))

        for cut in (4, 8, 30, table // 2, table, table + 4, len(data) // 2, len(data) - 1):
            add(f"cut{cut}", data[:cut], {2})
        bad = bytearray(data)
        struct.pack_into("<Q", bad, table, len(data) + 100)
        add("offset-past-end", bad, {2})
        at = data.index(b"compression\0compression\0") + len(b"compression\0compression\0") + 4
        bad = bytearray(data)
        bad[at] = 42
        add("bogus-compression", bad, {2})
        bad = bytearray(data)
        at = data.index(b"dataWindow\0box2i\0") + len(b"dataWindow\0box2i\0") + 4
        struct.pack_into("<4i", bad, at, 0, 0, 99999, 99999)
        add("absurd-window", bad, {2})
        for i in range(6):  # header flips: refused (2) or still readable (0 or 1)
            bad = bytearray(data)
            bad[int(rng.integers(8, table))] ^= 0xFF
            add(f"header-flip{i}", bad, {0, 1, 2})
        for i in range(8):  # data flips: structure intact, data damaged
            bad = bytearray(data)
            offset = part.offsets[int(rng.integers(len(part.offsets)))]
            length = struct.unpack_from("<i", bad, offset + 4)[0]
            for _ in range(4):
                bad[offset + 8 + int(rng.integers(length))] ^= 0x5A
            # zlib checks every chunk (1); PIZ and DWA carry no checksum, so a flip
            # may decode to other pixels without any error (0)
            add(f"data-flip{i}", bad, {1} if key == "zip" else {0, 1})
    # plain images: Blender's readers log damage and hand back part of a picture
    from addon.passes.write import output_scene, remove_scene, write_image

    picture = np.random.default_rng(2).random((60, 90, 4)).astype(np.float32)
    picture[..., 3] = 1
    for ext in ("png", "jpg", "tif"):
        src = tmp_path / f"picture.{ext}"
        scene = output_scene(str(src))
        write_image(picture, str(src), scene)
        remove_scene(scene)
        data = src.read_bytes()
        for cut in (len(data) // 2, len(data) - 40):
            path = tmp_path / f"{ext}_cut{cut}.{ext}"
            path.write_bytes(data[:cut])
            cases.append((f"{ext} cut{cut}", [str(path)], {1, 2}))
        bad = bytearray(data)
        bad[len(data) // 2] ^= 0xFF
        path = tmp_path / f"{ext}_flip.{ext}"
        path.write_bytes(bytes(bad))
        # PNG checks a CRC per chunk; JPEG and this uncompressed TIFF carry no checksum,
        # so a flipped byte there may be other pixels without any error
        cases.append((f"{ext} flip", [str(path)], {1, 2} if ext == "png" else {0, 1, 2}))
    # a batch with one damaged-data file: that file fails, the good one is written
    bad = bytearray(sources["zip"])
    off = check(str(good)).parts[0].offsets[0]
    bad[off + 12] ^= 0x5A
    (tmp_path / "bad_data.exr").write_bytes(bytes(bad))
    cases.append(("batch", [str(good), str(tmp_path / "bad_data.exr")], {1}))
    return cases


def test_damaged_files_never_crash_and_exit_as_stated(bpy, tmp_path):
    _real()
    cases = _damaged_cases(tmp_path)
    plan = [(name, paths, str(tmp_path / f"out_{i}") + os.sep)
            for i, (name, paths, _) in enumerate(cases)]
    (tmp_path / "cases.json").write_text(json.dumps(plan))
    proc = subprocess.run([sys.executable, "-c", CHILD, ROOT, str(tmp_path / "cases.json")],
                          capture_output=True, text=True, timeout=300)
    started = [ln.split(" ", 1)[1] for ln in proc.stdout.splitlines() if ln.startswith("start ")]
    assert proc.returncode == 0, f"crashed ({proc.returncode}) in {started[-1:]}: {proc.stderr[-2000:]}"
    status = {}
    for line in proc.stdout.splitlines():
        if line.startswith("status "):
            name, value = line[len("status "):].rsplit(" ", 1)
            status[name] = int(value)
    assert len(status) == len(cases) > 70
    for (name, _, expect), (_, _, out) in zip(cases, plan, strict=True):
        assert status[name] in expect, (name, status[name], proc.stderr[-3000:])
        if status[name] == 2:
            assert not os.path.exists(out) or os.listdir(out) == [], name
    batch_out = plan[-1][2]
    assert os.listdir(batch_out) == ["good.exr"]  # the sound input is written
    assert f"{tmp_path / 'bad_data.exr'}: FAILED: " in proc.stderr
    assert "damaged data in chunk 0" in proc.stderr
    # every refusal names its file
    for name, paths, _ in cases:
        if status[name] == 2:
            assert paths[0] in proc.stderr, name


def test_straight_alpha_png_round_trips(bpy, tmp_path, capsys):
    """PNG holds straight alpha; Blender hands it out straight and writes a float
    buffer back as premultiplied. apply premultiplies what it reads, so a
    half-transparent pixel comes back as it was (not with its colour doubled)."""
    from addon.passes.write import output_scene, remove_scene, write_image

    pixels = np.zeros((4, 5, 4), np.float32)
    pixels[..., :3] = (0.2, 0.1, 0.05)  # premultiplied: straight (0.4, 0.2, 0.1) at A = 0.5
    pixels[..., 3] = 0.5
    src = str(tmp_path / "half.png")
    scene = output_scene(src)
    write_image(pixels, src, scene)
    remove_scene(scene)
    assert _apply([src], tmp_path / "out.png", "--effects", "") == 0, capsys.readouterr().err
    np.testing.assert_allclose(_load(tmp_path / "out.png"), _load(src), atol=1 / 255 + 1e-6)
    straight = _load(src)[0, 0]
    assert abs(straight[0] - 0.4) < 0.01 and abs(straight[3] - 0.5) < 0.01


@pytest.mark.parametrize("layout", ["multipart", "tiled", "multiview", "lines"])
def test_blender_path_reads_what_numpy_reads(bpy, tmp_path, monkeypatch, layout):
    """The renamed single-part copy Blender decodes (PIZ, DWA, B44 files) holds the
    same pixels as the numpy decoder reads: shown on ZIP files, decoded both ways,
    with data windows away from the origin, tiles, several parts and views."""
    from addon.passes import exr_blender, read
    from addon.passes.read import read_exr

    rng = np.random.default_rng(9)

    def chans(names, shape=(13, 21)):
        return {n: rng.random(shape).astype(np.float16) for n in names}

    if layout == "multipart":
        parts = [Part(chans("RGBA"), name="beauty", data_origin=(3, 2), display=(0, 0, 29, 19)),
                 Part(chans(["Z"], (9, 7)), name="depth", data_origin=(10, 5),
                      display=(0, 0, 29, 19))]
        kwargs = {}
    elif layout == "tiled":
        parts = Part({**chans("RGBA"), "depth.Z": rng.random((13, 21)).astype(np.float32)},
                     tiles=(8, 4), data_origin=(-2, 1), display=(0, 0, 15, 15))
        kwargs = {}
    elif layout == "multiview":
        parts = Part({**chans("RGB"), **chans(["left.R", "left.G", "left.B", "left.Z"])})
        kwargs = {"multiview": ["center", "left"]}
    else:
        parts = Part({**chans(["VL.Combined." + c for c in "RGBA"]), **chans(["VL.Depth.Z"])},
                     data_origin=(0, -3), display=(0, 0, 20, 9))
        kwargs = {}
    path = write_exr(tmp_path / f"{layout}.exr", parts, **kwargs)
    numpy_read = read_exr(path, ["image", "depth"])[0]
    monkeypatch.setattr(read, "_decode", exr_blender.read_channels)
    blender_read = read_exr(path, ["image", "depth"])[0]
    for name in ("image", "depth"):
        np.testing.assert_array_equal(blender_read[name], numpy_read[name])


def test_inputs_that_are_not_files(bpy, tmp_path, capsys):
    import os as _os

    good = write_exr(tmp_path / "in.exr", Part(rgba(4, 4)))
    odd = [str(tmp_path)]
    if hasattr(_os, "mkfifo"):
        _os.mkfifo(tmp_path / "pipe.exr")
        odd.append(str(tmp_path / "pipe.exr"))
    assert _apply([good, *odd, tmp_path / "gone.exr"], tmp_path / "out", "--effects", "glare",
                  "--format", "exr") == 2
    err = capsys.readouterr().err
    for path in odd:
        assert f"INPUT {path!r}: not a regular file" in err
    assert "gone.exr': no such file" in err and not (tmp_path / "out").exists()
