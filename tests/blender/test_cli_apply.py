"""``apply``: effects on existing renders. It matches the render path for the
same frame, refuses bad arguments before writing anything, and carries
afterimages across an image sequence."""

import os

import numpy as np
import pytest

from addon import cli
from tests.blender import _images
from tests.blender._cli_scene import make_scene, rtfx

pytestmark = pytest.mark.blender

#: Both paths run the same float32 numpy core on the same pixels and write 32-bit EXRs.
SAME_TOL = 1e-5


_write, _read = _images.write, _images.read


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A frame rendered with glare (AOV weight) and DOF, with its passes kept."""
    out = tmp_path_factory.mktemp("apply")
    scene = make_scene(out / "tiny.blend")
    chain = ["--effects", "glare,dof", "--set", "glare.weight_source=aov",
             "--set", "dof.use_camera=false", "--set", "dof.focus_distance=6",
             "--set", "dof.max_blur=0.02"]
    proc = rtfx("render", scene, "--frame", 2, *chain, "-o", out / "r", "--keep-passes")
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out, chain


def test_apply_on_the_multilayer_exr_equals_the_render(bpy, rendered, capsys):
    out, chain = rendered
    exr = out / "r" / "passes" / "tiny_0002.exr"
    target = out / "applied.exr"
    assert cli.main(["apply", str(exr), "-o", str(target), *chain]) == 0, capsys.readouterr().err
    a, b = _read(out / "r" / "tiny_0002.exr"), _read(target)
    assert a.shape == b.shape == (54, 96, 4)
    assert np.abs(a - b).max() <= SAME_TOL
    plain = _read_plain(exr)
    assert np.abs(a - plain)[..., :3].max() > 0.01  # the effects did act


def _read_plain(exr):
    from addon.passes.read import read_inputs

    return read_inputs(str(exr), ["image"])["image"]


def test_apply_on_a_plain_image_round_trips_colour(bpy, tmp_path, capsys):
    rng = np.random.default_rng(3)
    pixels = rng.random((9, 13, 4), dtype=np.float32) * 0.9
    pixels[..., 3] = 1
    src = _write(tmp_path / "in.png", pixels)
    assert cli.main(["apply", src, "-o", str(tmp_path / "out.png"), "--effects", ""]) == 0
    # 8 bits per channel both ways: at most one code value apart.
    assert np.abs(_read(tmp_path / "out.png") - _read(src)).max() <= 1 / 255 + 1e-6
    assert capsys.readouterr().err == ""


def _no_depth_exr(tmp_path):
    return _write(tmp_path / "colour_only.exr", np.full((8, 8, 4), 0.5, np.float32))


@pytest.mark.parametrize(
    "case, args, named",
    [
        ("unknown effect", ["--effects", "bloom"], "bloom"),
        ("unknown setting", ["--effects", "glare", "--set", "glare.radius=3"], "radius"),
        ("out of range", ["--effects", "glare", "--set", "glare.strength=500"], "glare.strength"),
        ("bad value", ["--effects", "dof", "--set", "dof.f_stop=wide"], "dof.f_stop"),
        ("missing file", ["MISSING", "--effects", "glare"], "no such file"),
        ("not an image", ["TEXT", "--effects", "glare"], "not an image"),
        ("needs Z", ["NODEPTH", "--effects", "dof"], "Depth"),
        ("needs the AOV", ["NODEPTH", "--effects", "glare", "--set", "glare.weight_source=aov"],
         "rtfx_luminance"),
        ("bad output type", ["--effects", "glare", "-o", "OUT/x.webp"], ".webp"),
        ("overwrites input", ["--effects", "glare", "-o", "SELF"], "overwrite"),
    ],
)
def test_bad_arguments_exit_2_and_write_nothing(bpy, tmp_path, capsys, case, args, named):
    good = _write(tmp_path / "good.png", np.full((8, 8, 4), 0.5, np.float32))
    (tmp_path / "notes.png").write_text("not pixels")
    swap = {"MISSING": str(tmp_path / "missing.exr"), "TEXT": str(tmp_path / "notes.png"),
            "NODEPTH": _no_depth_exr(tmp_path), "SELF": good}
    out = tmp_path / "out"
    out.mkdir()
    args = [swap.get(a, a.replace("OUT", str(out))) for a in args]
    inputs = [a for a in args[:1] if a in swap.values()] or [good]
    rest = args[1:] if args[:1] == inputs else args
    if "-o" not in rest:
        rest += ["-o", str(out / "result.png")]
    before = sorted(os.listdir(tmp_path))
    status = cli.main(["apply", *inputs, *rest])
    err = capsys.readouterr().err
    assert status == 2, (case, err)
    assert named in err, (case, err)
    assert os.listdir(out) == []
    assert sorted(os.listdir(tmp_path)) == before


def _point_frames(tmp_path, xs, *, y=20, size=(40, 120)):
    paths = []
    for i, x in enumerate(xs):
        img = np.full((*size, 4), 0.01, np.float32)
        img[..., 3] = 1
        img[y - 1 : y + 1, x - 1 : x + 1, :3] = 200.0
        paths.append(_write(tmp_path / f"in_{i}.exr", img))
    return paths


#: Relative tolerance of the afterimage identity (float32 sums of a few frames).
TRAIL_RTOL = 1e-3


def test_afterimage_leaves_a_decaying_trail(bpy, tmp_path, capsys):
    xs = [15, 45, 75, 105]  # one bright point moving right, 30 px per frame
    decay = 0.6
    frames = _point_frames(tmp_path, xs)
    glare = ["--effects", "glare", "--set", "glare.streaks=0"]
    for sub, d in (("trail", decay), ("none", 0)):
        status = cli.main(["apply", *frames, "-o", str(tmp_path / sub), "--format", "exr",
                           *glare, "--set", f"glare.afterimage={d}"])
        assert status == 0, capsys.readouterr().err
    inputs = [_read(f)[..., :3] for f in frames]
    trail = [_read(tmp_path / "trail" / os.path.basename(f))[..., :3] for f in frames]
    none = [_read(tmp_path / "none" / os.path.basename(f))[..., :3] for f in frames]
    # The glare of a frame is linear in its bright pass, so the last frame's glare is
    # the decayed sum of every frame's own glare: sum_k decay^k * glare(t - k).
    expected = sum(decay**k * (none[3 - k] - inputs[3 - k]) for k in range(4))
    got = trail[3] - inputs[3]
    assert np.abs(got - expected).max() <= TRAIL_RTOL * np.abs(expected).max()
    # Seen in the image: the earlier places of the point still glow, less the older.
    excess = [(trail[3] - none[3]).mean(axis=2)[20, x] for x in xs[:3]]
    assert 0 < excess[0] < excess[1] < excess[2]
    # The first frame has no history: the same with or without afterimage.
    assert np.abs(trail[0] - none[0]).max() <= SAME_TOL


def test_apply_takes_the_camera_from_the_kept_passes_or_a_blend(bpy, tmp_path, capsys):
    scene = make_scene(tmp_path / "tiny.blend")
    bpy.ops.wm.open_mainfile(filepath=str(scene))
    cam = bpy.data.cameras["Cam"]  # a lens unlike the settings' defaults
    cam.lens, cam.dof.aperture_fstop, cam.dof.focus_distance = 35.0, 1.2, 6.0
    bpy.ops.wm.save_mainfile()
    bpy.ops.wm.read_homefile(use_empty=True)
    chain = ["--effects", "dof", "--set", "dof.max_blur=0.02"]  # Use Scene Camera on
    proc = rtfx("render", scene, "--frame", 2, *chain, "-o", tmp_path / "r", "--keep-passes")
    assert proc.returncode == 0, proc.stderr[-2000:]
    exr = tmp_path / "r" / "passes" / "tiny_0002.exr"
    rendered = _read(tmp_path / "r" / "tiny_0002.exr")
    for extra, name in (([], "header.exr"), (["--camera-from", str(scene)], "blend.exr")):
        target = tmp_path / name
        assert cli.main(["apply", str(exr), "-o", str(target), *chain, *extra]) == 0, \
            capsys.readouterr().err
        assert np.abs(_read(target) - rendered).max() <= SAME_TOL, name
    # The settings' own lens instead of the camera's: the result differs.
    target = tmp_path / "other.exr"
    assert cli.main(["apply", str(exr), "-o", str(target), *chain, "--set",
                     "dof.use_camera=false"]) == 0
    assert np.abs(_read(target) - rendered).max() > 0.01
    assert cli.main(["apply", str(exr), "-o", str(tmp_path / "x.exr"), *chain,
                     "--camera-from", str(tmp_path / "none.blend")]) == 2
    assert "no such .blend" in capsys.readouterr().err
