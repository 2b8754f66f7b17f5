"""``render`` on scenes as studios have them: several view layers, a multilayer EXR
output, the scene's own compositor tree, output folders that cannot be written, a
disk that fills during the passes render, and what killed runs leave behind."""

import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tests import realfiles
from tests.blender._cli_scene import ROOT, frame_lines, make_scene

pytestmark = pytest.mark.blender

#: Emission of the lamp is 200, of everything else at most 4: a frame with the lamp
#: has a pixel brighter than this, one without it has none.
LAMP_LUM = 10.0
#: Half floats keep 11 significant bits.
HALF_REL = 2.0**-10
LAYERS = ("Alpha", "Beta", "Gamma")

LAYERED = r"""
import bpy, sys
sys.path.insert(0, sys.argv[-3])
from addon import compat
bpy.ops.wm.open_mainfile(filepath=sys.argv[-2])
sc = bpy.context.scene
lamps = bpy.data.collections.new("LampSet")
sc.collection.children.link(lamps)
lamp = bpy.data.objects["Lamp"]
for c in list(lamp.users_collection):
    c.objects.unlink(lamp)
lamps.objects.link(lamp)
sc.view_layers[0].name = "Alpha"
for name in ("Beta", "Gamma"):
    sc.view_layers.new(name)
# Beta and Gamma do not see the lamp; Beta is the active layer, not the first.
for name in ("Beta", "Gamma"):
    sc.view_layers[name].layer_collection.children["LampSet"].exclude = True
bpy.context.window.view_layer = sc.view_layers["Beta"]
compat.set_exr(sc.render.image_settings, multilayer=True, codec="ZIP", depth="16")
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[-1])
"""

COMPOSITED = r"""
import bpy, sys
sys.path.insert(0, sys.argv[-3])
from addon import compat
bpy.ops.wm.open_mainfile(filepath=sys.argv[-2])
sc = bpy.context.scene
tree = compat.compositor_tree(sc)
layers = tree.nodes.new("CompositorNodeRLayers")
exposure = tree.nodes.new("CompositorNodeExposure")
exposure.inputs["Exposure"].default_value = -1.0  # the scene's tree halves the image
tree.links.new(layers.outputs["Image"], exposure.inputs["Image"])
tree.links.new(exposure.outputs["Image"], compat.output_socket(tree))
strips = sc.sequence_editor_create().strips
try:  # 5.x: length; 4.5: frame_end
    strips.new_effect(name="Title", type="COLOR", channel=1, frame_start=1, length=10)
except TypeError:
    strips.new_effect(name="Title", type="COLOR", channel=1, frame_start=1, frame_end=11)
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[-1])
"""


def _derived(script, base, path):
    proc = subprocess.run([sys.executable, "-c", script, "--", ROOT, str(base), str(path)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and os.path.isfile(path), proc.stderr[-2000:]
    return str(path)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return make_scene(tmp_path_factory.mktemp("scene") / "tiny.blend")


@pytest.fixture(scope="module")
def layered(tiny, tmp_path_factory):
    return _derived(LAYERED, tiny, tmp_path_factory.mktemp("layered") / "tiny.blend")


def run(*args, tmpdir=None, preexec=None, timeout=300):
    """``python -m addon ARGS`` with its own temporary directory when given."""
    env = dict(os.environ)
    if tmpdir is not None:
        env["TMPDIR"] = str(tmpdir)
    return subprocess.run([sys.executable, "-m", "addon", *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout, preexec_fn=preexec)


def _layers(path):
    """``{view layer: {pass, ...}}`` of a Blender multilayer EXR (channels are named
    ``Layer.Pass.C``), and its channel names in file order."""
    from addon.passes.exr_check import check

    names = [n for part in check(str(path)).parts for n in part.channel_names()]
    out = {}
    for name in names:
        layer, _, rest = name.partition(".")
        out.setdefault(layer, set()).add(rest.rpartition(".")[0])
    return out, names


def _passes(bpy, path, names, layer=""):
    from addon.passes.read import split_exr

    return _layers(path), split_exr(str(path), names, layer=layer)


def _max_lum(image):
    return float(image[..., :3].mean(axis=2).max())


def test_the_active_view_layer_alone_is_rendered_into_a_multilayer_frame(bpy, layered, tmp_path):
    out = tmp_path / "out"
    temp = tmp_path / "temp"
    temp.mkdir()
    proc = run("render", layered, "--frame", 2, "--effects", "dof", "--set",
               "dof.focus_distance=6", "--keep-passes", "-o", out, tmpdir=temp)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (layers, channels), frame = _passes(bpy, out / "tiny_0002.exr", ["image", "depth"])
    # The finished frame: the active layer's Combined (half, as the scene asks) and Depth.
    assert channels == [f"Beta.Combined.{c}" for c in "ABGR"] + ["Beta.Depth.Z"]
    assert _max_lum(frame["image"]) < LAMP_LUM  # Beta does not see the lamp
    assert np.all(np.isfinite(frame["image"])) and frame["image"][..., :3].max() > 0.01
    # The passes render held that layer only, and only what DOF needs.
    kept, _ = _layers(out / "passes" / "tiny_0002.exr")
    assert kept == {"Beta": {"Combined", "Depth"}}
    assert sorted(os.listdir(out)) == ["passes", "tiny_0002.exr"]
    assert os.listdir(temp) == []  # no frame folder left behind


def test_a_named_layer_and_the_multilayer_frame_holds_the_processed_image(bpy, layered, tmp_path):
    glare = ["--effects", "glare", "--set", "glare.threshold=5", "--set", "glare.streaks=0"]
    multi = run("render", layered, "--frame", 2, "--view-layer", "Alpha", *glare, "-o", tmp_path / "m")
    single = run("render", layered, "--frame", 2, "--view-layer", "Alpha", *glare,
                 "--format", "exr", "-o", tmp_path / "s")
    assert multi.returncode == 0 and single.returncode == 0, multi.stderr[-2000:] + single.stderr
    from addon.passes.read import load_pixels

    (layers, _), frame = _passes(bpy, tmp_path / "m" / "tiny_0002.exr", ["image"])
    assert set(layers) == {"Alpha"}
    reference = load_pixels(str(tmp_path / "s" / "tiny_0002.exr"))
    image = frame["image"]
    assert _max_lum(reference) > LAMP_LUM  # Alpha sees the lamp
    assert image.shape == reference.shape
    assert np.all(np.abs(image - reference) <= HALF_REL * np.abs(reference) + 1e-6)


@pytest.mark.parametrize("fmt, ext, magic", [
    ("png", "png", b"\x89PNG"), ("jpeg", "jpg", b"\xff\xd8\xff"), ("tiff", "tif", b"II*\x00"),
    ("exr", "exr", b"\x76\x2f\x31\x01"),
])
def test_format_replaces_the_scene_s_multilayer_output(bpy, layered, tmp_path, fmt, ext, magic):
    proc = run("render", layered, "--frame", 2, "--view-layer", "Alpha", "--effects", "",
               "--format", fmt, "-o", tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert os.listdir(tmp_path) == [f"tiny_0002.{ext}"]
    path = tmp_path / f"tiny_0002.{ext}"
    assert path.read_bytes()[: len(magic)] == magic
    if fmt == "exr":  # single-layer: root channels, no view layer
        from addon.passes.exr_check import check

        assert check(str(path)).parts[0].channel_names() == list("ABGR")
    image = bpy.data.images.load(str(path))
    try:
        assert tuple(image.size) == (96, 54)
    finally:
        bpy.data.images.remove(image)


def test_view_layer_all_writes_one_sequence_per_layer(bpy, layered, tmp_path):
    proc = run("render", layered, "--frame", 2, "--view-layer", "all", "--effects", "",
               "-o", tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert len(frame_lines(proc.stdout)) == 3
    assert sorted(os.listdir(tmp_path)) == sorted(LAYERS)
    for name in LAYERS:
        (layers, _), frame = _passes(bpy, tmp_path / name / "tiny_0002.exr", ["image"])
        assert set(layers) == {name}
        assert (_max_lum(frame["image"]) > LAMP_LUM) == (name == "Alpha")


def test_an_unknown_view_layer_exits_2_naming_the_layers(bpy, layered, tmp_path, capsys):
    from addon import cli

    status = cli.main(["render", layered, "--frame", "1", "--view-layer", "Delta",
                       "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert status == 2
    assert "'Delta'" in err and all(repr(n) in err for n in LAYERS)
    assert not (tmp_path / "o").exists()


def test_keep_compositor_runs_the_scene_tree_before_the_effects(bpy, tiny, tmp_path):
    scene = _derived(COMPOSITED, tiny, tmp_path / "comp.blend")
    passes = run("passes", scene, "--effects", "glare")
    assert passes.returncode == 0
    assert "compositor:" in passes.stdout and "--keep-compositor" in passes.stdout
    raw = run("render", scene, "--frame", 2, "--effects", "", "-o", tmp_path / "raw")
    kept = run("render", scene, "--frame", 2, "--effects", "", "--keep-compositor",
               "-o", tmp_path / "kept")
    assert raw.returncode == 0 and kept.returncode == 0, kept.stderr[-2000:]
    assert "is not run" in raw.stdout and "runs first" in kept.stdout
    assert "the scene's 1 sequencer strip is not run" in raw.stdout
    from addon.passes.read import load_pixels

    a = load_pixels(str(tmp_path / "raw" / "comp_0002.exr"))[..., :3]
    b = load_pixels(str(tmp_path / "kept" / "comp_0002.exr"))[..., :3]
    lit = a > 1e-3
    assert np.allclose(b[lit] / a[lit], 0.5, rtol=1e-3)  # exposure -1 of the scene's tree


def test_keep_compositor_without_a_tree_says_so(bpy, tiny, tmp_path):
    proc = run("render", tiny, "--frame", 1, "--effects", "", "--keep-compositor",
               "-o", tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "no compositor tree" in proc.stdout


def _read_only_folder(path):
    """A folder nobody may write: a read-only tmpfs for root (who ignores
    permissions), else mode 0555. Returns a function that undoes it."""
    path.mkdir()
    if os.geteuid() == 0:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(path)],
                              capture_output=True)
        if done.returncode != 0:
            pytest.skip("root without mount: cannot make a read-only folder")
        return lambda: subprocess.run(["umount", str(path)], check=True)
    path.chmod(0o555)
    return lambda: path.chmod(0o755)


@pytest.mark.parametrize("case", ["file in the way", "read-only", "file as folder"])
def test_an_output_folder_that_cannot_be_written_exits_2_before_rendering(bpy, tiny, tmp_path,
                                                                           capsys, case):
    from addon import cli

    undo = None
    if case == "file in the way":
        (tmp_path / "blocker").write_text("x")
        out = tmp_path / "blocker" / "frames"
    elif case == "file as folder":
        (tmp_path / "frames").mkdir()
        (tmp_path / "frames" / "sub").write_text("x")
        out = tmp_path / "frames" / "sub" / "deeper"
    else:
        out = tmp_path / "locked"
        undo = _read_only_folder(out)
    try:
        status = cli.main(["render", tiny, "--frames", "1-2", "--effects", "", "-o", str(out)])
    finally:
        if undo:
            undo()
    captured = capsys.readouterr()
    assert status == 2, captured.err
    assert "output folder" in captured.err and str(out)[:20] in captured.err
    assert not frame_lines(captured.out)  # nothing was rendered


def _full_disk(path):
    """A 64 KiB file system at ``path`` (tmpfs, as root) or None where it cannot be made."""
    path.mkdir()
    if os.geteuid() != 0:
        return None
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(path)],
                          capture_output=True)
    return path if done.returncode == 0 else None


def _file_size_limit():
    import resource

    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail with EFBIG
    resource.setrlimit(resource.RLIMIT_FSIZE, (64 << 10, 64 << 10))


def test_a_disk_that_fills_during_the_passes_render_fails_the_frame(bpy, tiny, tmp_path):
    # The passes file of the 96x54 frame is about 105 KB (four float channels), more
    # than the 64 KiB the temporary directory may hold.
    small = _full_disk(tmp_path / "small")
    try:
        if small is not None:
            proc = run("render", tiny, "--frames", "1-2", "--effects", "", "-o", tmp_path / "o",
                       tmpdir=small)
        else:  # no mount: the same failure from a file size limit on the process
            proc = run("render", tiny, "--frames", "1-2", "--effects", "", "-o", tmp_path / "o",
                       tmpdir=tmp_path / "small", preexec=_file_size_limit)
        left = os.listdir(small or tmp_path / "small")
    finally:
        if small is not None:
            subprocess.run(["umount", str(small)], check=True)
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-3000:])  # not a crash
    lines = frame_lines(proc.stdout)
    assert len(lines) == 2 and all("FAILED" in ln for ln in lines)
    assert all("writing the passes file failed" in ln for ln in lines)
    assert "2 of 2 frames failed" in proc.stderr
    assert not [n for n in left if n.startswith("rtfx-")]
    assert not os.path.exists(tmp_path / "o" / "tiny_0001.exr")


def _dead_pid():
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_leftovers_of_ended_runs_are_removed_and_those_of_live_ones_kept(bpy, tiny, tmp_path):
    from addon.util.atomic import STALE_AGE, TMP_PREFIX, owned_prefix

    out, temp = tmp_path / "out", tmp_path / "temp"
    out.mkdir()
    temp.mkdir()
    mine = owned_prefix("")  # this test process: alive
    dead = mine.replace(str(os.getpid()), str(_dead_pid()), 1)
    other_host = "4242-00000000-"
    old = time.time() - 2 * STALE_AGE
    # Folders of EXRs decoded through Blender carry no owner: judged by age alone.
    stale = [out / f"{TMP_PREFIX}{dead}a.exr", temp / f"rtfx-frame-{dead}b",
             temp / "rtfx-exr-c", out / f"{TMP_PREFIX}{other_host}old.exr"]
    live = [out / f"{TMP_PREFIX}{mine}d.exr", temp / f"rtfx-frame-{mine}e",
            out / f"{TMP_PREFIX}{other_host}new.exr", temp / f"rtfx-demo-{dead}f",
            temp / "rtfx-exr-g", out / "notes.txt"]
    for path in stale + live:
        if path.parent == temp:
            path.mkdir()
            (path / "passes_000001.exr").write_bytes(b"v/1\x01")
        else:
            path.write_bytes(b"partial")
    for path in (out / f"{TMP_PREFIX}{other_host}old.exr", temp / "rtfx-exr-c"):
        os.utime(path, (old, old))
    proc = run("render", tiny, "--frame", 1, "--effects", "", "-o", out, tmpdir=temp)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert [p for p in stale if p.exists()] == []
    assert [p for p in live if not p.exists()] == []
    assert sum("removed" in ln for ln in proc.stdout.splitlines()) == len(stale)


def test_a_killed_run_leaves_what_the_next_run_removes(bpy, tiny, tmp_path):
    out, temp = tmp_path / "out", tmp_path / "temp"
    temp.mkdir()
    args = [sys.executable, "-m", "addon", "render", tiny, "--frames", "1-3", "--samples",
            "2000", "--effects", "", "-o", out]
    proc = subprocess.Popen(list(map(str, args)), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env={**os.environ, "TMPDIR": str(temp)},
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not [n for n in os.listdir(temp) if n.startswith("rtfx-frame-")]:
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)  # during frame 1's passes render
    finally:
        proc.wait(timeout=60)
    left = [n for n in os.listdir(temp) if n.startswith("rtfx-frame-")]
    assert left  # a killed run cannot clean up after itself
    again = run("render", tiny, "--frame", 1, "--effects", "", "-o", out, tmpdir=temp)
    assert again.returncode == 0, again.stderr[-2000:]
    assert not [n for n in os.listdir(temp) if n.startswith("rtfx-")]
    assert f"removed {temp / left[0]}" in again.stdout
    assert sorted(os.listdir(out)) == ["tiny_0001.exr"]


@pytest.fixture
def operator(bpy):
    from addon.passes import operator as operators
    from addon.scene import chain

    chain.register()
    operators.register()
    yield bpy
    operators.unregister()
    chain.unregister()


def test_the_operator_renders_the_active_layer_into_the_multilayer_output(operator, layered,
                                                                          tmp_path):
    bpy = operator
    from addon.scene import chain

    bpy.ops.wm.open_mainfile(filepath=layered)
    scene = bpy.context.scene
    assert bpy.context.view_layer.name == "Beta"
    chain.chain_to_scene(scene, [("dof", {"focus_distance": 6.0, "use_camera": False})])
    scene.render.filepath = str(tmp_path / "out" / "f_####")
    scene.frame_current = 2
    assert bpy.ops.rtfx.render_passes(keep_passes=True) == {"FINISHED"}
    (layers, _), frame = _passes(bpy, tmp_path / "out" / "f_0002.exr", ["image", "depth"])
    assert layers == {"Beta": {"Combined", "Depth"}}
    assert _max_lum(frame["image"]) < LAMP_LUM
    kept, _ = _layers(tmp_path / "out" / "passes" / "f_0002.exr")
    assert set(kept) == {"Beta"}
    # The other layers are on again, as the user had them.
    assert all(layer.use for layer in scene.view_layers)
    # An output folder with a file in the way: cancelled before rendering, reported
    # (bpy.ops raises an operator's error report in the background).
    (tmp_path / "blocked").write_text("x")
    scene.render.filepath = str(tmp_path / "blocked" / "f_####")
    with pytest.raises(RuntimeError, match="a file is in the way"):
        bpy.ops.rtfx.render_passes()


REALBLEND = realfiles.BLEND


@pytest.mark.skipif(not os.path.isdir(REALBLEND), reason="third-party scenes not present")
def test_third_party_scenes_render_or_say_what_is_wrong(bpy, tmp_path):
    quick = ["--frame", 1, "--samples", 1, "--resolution", "16x16", "--effects", ""]
    # A glTF test scene linking a library and an HDR that are not shipped with it.
    linked = run("render", f"{REALBLEND}/gltf_03_animated_cube.blend", *quick, "-o", tmp_path / "a")
    assert linked.returncode == 0, linked.stderr[-2000:]
    assert "1 linked library missing: '//../pbr_node/glTF2.blend'" in linked.stderr
    assert "1 image file missing: '//../environments/field.hdr'" in linked.stderr
    # No camera: refused before anything renders.
    lens = run("render", f"{REALBLEND}/gltf_00_scene_export.blend", *quick, "-o", tmp_path / "b")
    assert lens.returncode == 2 and "has no camera" in lens.stderr
    assert not (tmp_path / "b").exists()


def test_a_disk_that_fills_while_the_frame_is_written_fails_the_frame(bpy, tiny, tmp_path):
    # Blender reports a PNG it could not finish as saved: the end of the file tells.
    small = _full_disk(tmp_path / "small")  # 64 KiB; the PNG of the frame is about 7 KB
    if small is None:
        pytest.skip("needs root to mount a small file system")
    try:
        (small / "filler").write_bytes(b"\0" * (60 << 10))
        proc = run("render", tiny, "--frame", 2, "--effects", "", "--format", "png",
                   "-o", small / "o")
        left = sorted(os.listdir(small / "o"))
    finally:
        subprocess.run(["umount", str(small)], check=True)
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "writing" in proc.stderr and "tiny_0002.png failed" in proc.stderr
    assert left == []  # neither a partial frame nor its temporary file


@pytest.mark.parametrize("ext", [".png", ".jpg", ".exr"])
def test_a_written_file_cut_short_is_found(bpy, tmp_path, ext):
    from addon.passes.write import FORMATS, check_complete, output_scene, remove_scene, write_image

    scene = output_scene(str(tmp_path / f"f{ext}"))
    try:
        rng = np.random.default_rng(3)
        write_image(rng.random((20, 30, 4), np.float32), str(tmp_path / f"f{ext}"), scene)
    finally:
        remove_scene(scene)
    data = (tmp_path / f"f{ext}").read_bytes()
    fmt = FORMATS[ext][0]
    check_complete(str(tmp_path / f"f{ext}"), fmt)
    for size in (0, 8, len(data) // 2, len(data) - 1):
        (tmp_path / "cut").write_bytes(data[:size])
        with pytest.raises(OSError, match="failed"):
            check_complete(str(tmp_path / "cut"), fmt, name="frame")


WATER = os.path.join(ROOT, "example_blends", "water_pool.blend")


@pytest.mark.skipif(not os.path.isfile(WATER), reason="example scene not generated")
def test_the_frame_line_shows_the_water_simulating_up_to_the_frame(bpy, tmp_path):
    proc = run("render", WATER, "--frame", 40, "--samples", 1, "--resolution", "16x16",
               "--effects", "", "-o", tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (line,) = frame_lines(proc.stdout)
    # 39 steps of the 256x256 pool and its colliders: well above the line's threshold.
    seconds = float(re.search(r"frame change ([\d.]+) s", line).group(1))
    assert seconds >= 0.1
