"""``render`` through the command line on a tiny scene: output size and where the
effects change the image; interrupted runs and ``--skip-existing``; the example
scene when it has been generated."""

import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from tests.blender._cli_scene import ROOT, SIZE, frame_lines, make_scene, rtfx

pytestmark = pytest.mark.blender

#: Pixels within this many of the lamp's centre count as "around the lamp".
NEAR_PX = 6
#: Mean change (linear RGB) far from the lamp that still counts as "unchanged".
FAR_TOL = 2e-3


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return make_scene(tmp_path_factory.mktemp("scene") / "tiny.blend")


def _read(bpy, path):
    from addon.passes.read import load_pixels

    return load_pixels(path)


@pytest.fixture(scope="module")
def plain_and_glare(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("render")
    plain = rtfx("render", scene, "--frame", 2, "--effects", "", "-o", out / "plain")
    # Threshold 5: only the lamp (emission 200) glows, not the green sphere (about 2.4).
    glare = rtfx("render", scene, "--frame", 2, "--effects", "glare", "--set", "glare.streaks=0",
                 "--set", "glare.threshold=5", "-o", out / "glare", "--keep-passes")
    return out, plain, glare


def test_render_writes_the_frame_at_the_scene_size(bpy, plain_and_glare):
    out, plain, glare = plain_and_glare
    for proc in (plain, glare):
        assert proc.returncode == 0, proc.stderr[-2000:]
        lines = frame_lines(proc.stdout)
        assert len(lines) == 1 and lines[0].startswith("frame 2: render ")
    for sub in ("plain", "glare"):
        image = _read(bpy, out / sub / "tiny_0002.exr")
        assert image.shape == (SIZE[1], SIZE[0], 4)
        assert not [f for f in os.listdir(out / sub) if f.startswith(".rtfx-tmp")]
    assert (out / "glare" / "passes" / "tiny_0002.exr").is_file()


def test_glare_changes_the_image_around_the_lamp_only(bpy, plain_and_glare):
    out = plain_and_glare[0]
    plain = _read(bpy, out / "plain" / "tiny_0002.exr")[..., :3]
    glare = _read(bpy, out / "glare" / "tiny_0002.exr")[..., :3]
    lum = plain.mean(axis=2)
    y, x = np.unravel_index(np.argmax(lum), lum.shape)
    assert lum[y, x] > 10  # the lamp is HDR-bright
    yy, xx = np.mgrid[: lum.shape[0], : lum.shape[1]]
    dist = np.hypot(yy - y, xx - x)
    diff = np.abs(glare - plain).mean(axis=2)
    near = diff[(dist > 2) & (dist <= NEAR_PX)].mean()
    far = diff[dist > SIZE[0] * 0.35].mean()
    assert near > 0.05
    assert far < FAR_TOL
    assert near > 50 * far
    assert np.all(glare >= plain - 1e-5)  # glare only adds light


def test_dof_blurs_away_from_the_focus_plane(bpy, scene, tmp_path):
    # The lamp is 6 m from the camera (in focus); the green sphere is 4 m nearer.
    plain = rtfx("render", scene, "--frame", 2, "--effects", "", "-o", tmp_path / "p")
    dof = rtfx("render", scene, "--frame", 2, "--effects", "dof", "--set", "dof.focus_distance=6",
               "--set", "dof.f_stop=1.0", "--set", "dof.max_blur=0.03", "-o", tmp_path / "d")
    assert plain.returncode == 0 and dof.returncode == 0, dof.stderr[-2000:]
    a = _read(bpy, tmp_path / "p" / "tiny_0002.exr")[..., :3]
    b = _read(bpy, tmp_path / "d" / "tiny_0002.exr")[..., :3]
    lum = a.mean(axis=2)
    y, x = np.unravel_index(np.argmax(lum), lum.shape)
    diff = np.abs(b - a).mean(axis=2)
    # The in-focus lamp keeps its core; the near sphere's edges are blurred.
    assert abs(b[y, x].mean() - a[y, x].mean()) < 0.05 * a[y, x].mean()
    green = (a[..., 1] > 1.5 * a[..., 0]) & (a[..., 1] > 0.05)
    assert green.sum() > 10
    edge = green ^ np.roll(green, 1, axis=1)
    corner = diff[:8, :8].mean()  # the flat wall: blur leaves it as it is
    assert diff[edge].mean() > 0.01
    assert diff[edge].mean() > 5 * corner  # the corner changes only by smoothed sampling noise


def test_interrupted_run_leaves_no_partial_file_and_resumes(bpy, scene, tmp_path):
    out = tmp_path / "frames"
    args = [sys.executable, "-m", "addon", "render", scene, "--frames", "1-3",
            "--samples", "400", "--effects", "glare", "-o", out]
    proc = subprocess.Popen(list(map(str, args)), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True, start_new_session=True)
    try:
        for line in proc.stdout:
            if line.startswith("frame 1:"):
                os.killpg(proc.pid, signal.SIGKILL)  # during frame 2
                break
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert sorted(os.listdir(out)) == ["tiny_0001.exr"]  # no partial frame 2, no temp file
    first = os.stat(out / "tiny_0001.exr").st_mtime_ns
    again = rtfx("render", scene, "--frames", "1-3", "--effects", "glare", "-o", out,
                 "--skip-existing")
    assert again.returncode == 0, again.stderr[-2000:]
    lines = frame_lines(again.stdout)
    assert lines[0].startswith("frame 1: skipped")
    assert [ln.split(":")[0] for ln in lines[1:]] == ["frame 2", "frame 3"]
    assert sorted(os.listdir(out)) == ["tiny_0001.exr", "tiny_0002.exr", "tiny_0003.exr"]
    assert os.stat(out / "tiny_0001.exr").st_mtime_ns == first


def test_chunks_split_the_range_without_overlap(scene, tmp_path):
    seen = []
    for i in (1, 2):
        proc = rtfx("render", scene, "--frames", "1-3", "--chunk", f"{i}/2", "--effects", "",
                    "-o", tmp_path)
        assert proc.returncode == 0, proc.stderr[-2000:]
        seen += [int(ln.split()[1].rstrip(":")) for ln in frame_lines(proc.stdout)]
    assert seen == [1, 2, 3]


EXAMPLE = os.path.join(ROOT, "example_blends", "night_street.blend")


def _distance_to(mask, limit):
    """City-block distance (pixels) to the nearest True pixel of ``mask``,
    capped at ``limit``."""
    dist = np.full(mask.shape, limit)
    cur = mask.copy()
    for r in range(limit):
        dist[cur & (dist == limit)] = r
        grown = cur.copy()
        grown[1:] |= cur[:-1]
        grown[:-1] |= cur[1:]
        grown[:, 1:] |= cur[:, :-1]
        grown[:, :-1] |= cur[:, 1:]
        cur = grown
    return dist


@pytest.mark.skipif(not os.path.isfile(EXAMPLE), reason="example scene not generated")
def test_example_scene_through_the_cli(bpy, tmp_path):
    common = ["--frame", 1, "--resolution", "160x90", "--samples", 2, "--engine", "CYCLES"]
    plain = rtfx("render", EXAMPLE, *common, "--effects", "", "-o", tmp_path / "p")
    fx = rtfx("render", EXAMPLE, *common, "--effects", "glare", "--set", "glare.threshold=2",
              "--set", "glare.streaks=0", "-o", tmp_path / "g")
    assert plain.returncode == 0 and fx.returncode == 0, fx.stderr[-2000:]
    (name,) = os.listdir(tmp_path / "g")
    a = _read(bpy, tmp_path / "p" / name)[..., :3]
    b = _read(bpy, tmp_path / "g" / name)[..., :3]
    assert a.shape == b.shape == (90, 160, 3)
    diff = np.abs(b - a).mean(axis=2)
    # The glare falls off with the distance to the saturated lamps and windows.
    dist = _distance_to(a.max(axis=2) >= 0.999, 40)
    bands = [diff[(dist >= lo) & (dist < hi)].mean() for lo, hi in ((1, 3), (3, 6), (6, 12))]
    far = diff[dist >= 12].mean()
    assert bands[0] > 0.05
    assert bands[0] > bands[1] > bands[2] > far
    assert bands[0] > 5 * far


@pytest.mark.parametrize(
    "args, named",
    [
        (["--effects", "bloom"], "bloom"),
        (["--effects", "glare", "--set", "glare.radius=3"], "radius"),
        (["--effects", "glare", "--set", "glare.strength=1e9"], "glare.strength"),
        (["--frames", "5-1"], "--frames"),
        (["--frames", "1-3", "--frame", "2"], "--frame"),
        (["--chunk", "3/2"], "--chunk"),
        (["--resolution", "64by36"], "--resolution"),
        (["--percent", "0"], "--percent"),
        (["--samples", "0"], "--samples"),
        (["--engine", "NOT_AN_ENGINE"], "--engine"),
        (["--preset", "/nonexistent/look.json"], "--preset"),
        (["MISSING"], "no such file"),
        (["NOTBLEND"], "not a .blend"),
    ],
)
def test_render_bad_arguments_exit_2_before_rendering(bpy, scene, tmp_path, capsys, args, named):
    from addon import cli

    (tmp_path / "notes.blend").write_text("not a blend file")
    swap = {"MISSING": str(tmp_path / "missing.blend"), "NOTBLEND": str(tmp_path / "notes.blend")}
    target = swap.get(args[0], scene)
    rest = [a for a in args if a not in swap]
    out = tmp_path / "out"
    status = cli.main(["render", target, "--frame", "1", *rest, "-o", str(out)]
                      if "--frames" not in rest else ["render", target, *rest, "-o", str(out)])
    err = capsys.readouterr().err
    assert status == 2, err
    assert named in err
    assert not out.exists()


def test_render_never_writes_over_the_scene_file(bpy, tmp_path, capsys):
    from addon import cli

    scene = make_scene(tmp_path / "shot_0001.blend")
    # An output path whose frame 1 is the .blend itself.
    script = ("import bpy; s = bpy.context.scene; s.render.filepath = '//shot_####.blend'; "
              "s.render.use_file_extension = False; bpy.ops.wm.save_mainfile()")
    subprocess.run([sys.executable, "-c", f"import bpy; bpy.ops.wm.open_mainfile(filepath={scene!r}); {script}"],
                   check=True, capture_output=True, timeout=120)
    before = os.stat(scene).st_mtime_ns
    status = cli.main(["render", scene, "--frame", "1", "--effects", ""])
    assert status == 2
    assert "overwrite" in capsys.readouterr().err
    assert os.stat(scene).st_mtime_ns == before


def test_a_failed_frame_exits_1_and_the_others_complete(bpy, scene, tmp_path, capsys):
    from addon import cli

    out = tmp_path / "out"
    (out / "tiny_0002.exr").mkdir(parents=True)  # frame 2 cannot be written
    status = cli.main(["render", scene, "--frames", "1-3", "--effects", "glare", "-o", str(out)])
    captured = capsys.readouterr()
    assert status == 1
    assert "1 of 3 frames failed" in captured.err and "frame 2:" in captured.err
    assert (out / "tiny_0001.exr").is_file() and (out / "tiny_0003.exr").is_file()
    assert sorted(os.listdir(out)) == ["tiny_0001.exr", "tiny_0002.exr", "tiny_0003.exr"]
    assert (out / "tiny_0002.exr").is_dir()  # nothing partial beside it


#: Cycles with a fixed seed renders the same frame identically; float32 EXR output.
SAME_TOL = 1e-5


def test_chunked_and_resumed_runs_keep_the_afterimage(bpy, scene, tmp_path):
    trail = ["--effects", "glare", "--set", "glare.afterimage=0.8", "--set", "glare.streaks=0"]
    full = rtfx("render", scene, "--frames", "1-3", *trail, "-o", tmp_path / "full")
    cold = rtfx("render", scene, "--frames", "1-3", "--chunk", "2/2", *trail, "-o", tmp_path / "c")
    warm = rtfx("render", scene, "--frames", "1-3", "--chunk", "2/2", "--afterimage-preroll", 5,
                *trail, "-o", tmp_path / "w")
    for proc in (full, cold, warm):
        assert proc.returncode == 0, proc.stderr[-2000:]
    assert sorted(os.listdir(tmp_path / "w")) == ["tiny_0002.exr", "tiny_0003.exr"]
    assert frame_lines(warm.stdout)[0].startswith("frame 1: afterimage history only")
    ref = _read(bpy, tmp_path / "full" / "tiny_0003.exr")
    assert np.abs(_read(bpy, tmp_path / "w" / "tiny_0003.exr") - ref).max() <= SAME_TOL
    assert np.abs(_read(bpy, tmp_path / "c" / "tiny_0003.exr") - ref).max() > 0.01
    # Resume after losing frame 2: frame 1 feeds the afterimage, frame 3 is left alone.
    os.remove(tmp_path / "full" / "tiny_0002.exr")
    again = rtfx("render", scene, "--frames", "1-3", *trail, "-o", tmp_path / "full",
                 "--skip-existing", "--keep-passes")
    lines = frame_lines(again.stdout)
    assert lines[0].startswith("frame 1: afterimage history only")
    assert lines[1].startswith("frame 2: render") and lines[2].startswith("frame 3: skipped")
    expected = _read(bpy, tmp_path / "w" / "tiny_0002.exr")
    assert np.abs(_read(bpy, tmp_path / "full" / "tiny_0002.exr") - expected).max() <= SAME_TOL
    assert os.listdir(tmp_path / "full" / "passes") == ["tiny_0002.exr"]
