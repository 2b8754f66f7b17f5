"""The in-process render path (``render --path nodes``): the chain as node groups in
a temporary compositor tree gives the numpy path's frame within each group's
stated tolerance, says in the log which path runs and why, falls back to numpy
with a reason where it cannot, and leaves nothing in the scene or the output
folder (a failed frame included)."""

import os

import numpy as np
import pytest

from tests.blender._cli_scene import frame_lines, make_scene, rtfx

pytestmark = pytest.mark.blender

#: Even at every DOF octave (see test_nodes_groups; the glare matches at any size).
SIZE = "128x64"
#: Each group's tolerance against the core on 5.x (test_nodes_groups,
#: test_haze_group), relative to the frame's peak: glare and heat haze 1e-4,
#: the filters 1e-3, depth of field 1e-5; a chain is held to its loosest item's.
PEAK_REL = {"glare": 1e-4, "heat_haze": 1e-4, "edges": 1e-3, "illustration": 1e-3,
            "camera": 1e-3, "projector": 1e-3, "dof": 1e-5}
#: 4.5 reads zero outside the frame where the core repeats the border texel: the
#: mean difference is held to a tenth of what the chain changes (the glare's stated
#: 4.5 tolerance, the loosest), and the filters' to their interior.
MEAN_REL_45 = 0.1
EDGE_MARGIN = 4

CHAINS = {
    "glare": ["--effects", "glare", "--set", "glare.threshold=5"],
    "dof+glare": ["--effects", "dof,glare", "--set", "glare.threshold=5",
                  "--set", "dof.use_camera=false", "--set", "dof.f_stop=0.3",
                  "--set", "dof.focus_distance=6", "--set", "dof.max_blur=0.04"],
    "edges": ["--effects", "edges"],
    "heat_haze": ["--effects", "heat_haze"],
    "illustration+camera+projector": ["--effects", "illustration,camera,projector"],
}


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return make_scene(tmp_path_factory.mktemp("scene") / "tiny.blend")


def _read(path):
    from addon.passes.read import load_pixels

    return load_pixels(str(path))


def _render(scene, out, *args):
    proc = rtfx("render", scene, "--frame", 2, "--resolution", SIZE, "-o", out, *args)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc


def _path_line(proc):
    return next(ln for ln in proc.stdout.splitlines() if ln.startswith("rtfx: render path "))


@pytest.fixture(scope="module")
def plain(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("plain")
    _render(scene, out, "--effects", "")
    return _read(out / "tiny_0002.exr")


@pytest.mark.parametrize("label", list(CHAINS))
def test_node_path_equals_the_numpy_path_within_the_groups_tolerance(bpy, scene, plain,
                                                                      tmp_path, label):
    from addon import compat

    args = CHAINS[label]
    if label == "heat_haze" and not compat.has_bilinear_map_uv():
        proc = _render(scene, tmp_path / "nodes", *args, "--path", "nodes")
        assert "the node path cannot: heat_haze: this Blender's Map UV" in _path_line(proc)
        return
    numpy_run = _render(scene, tmp_path / "numpy", *args, "--path", "numpy")
    nodes_run = _render(scene, tmp_path / "nodes", *args, "--path", "nodes")
    assert _path_line(numpy_run) == "rtfx: render path numpy: asked for"
    assert _path_line(nodes_run).startswith("rtfx: render path nodes: asked for")
    line = frame_lines(nodes_run.stdout)[0]
    assert "effects as nodes" in line and "passes file" not in line
    want = _read(tmp_path / "numpy" / "tiny_0002.exr")
    got = _read(tmp_path / "nodes" / "tiny_0002.exr")
    assert got.shape == want.shape == plain.shape
    changed = np.abs(want[..., :3] - plain[..., :3])
    assert changed.max() > 1e-3  # the chain does something the comparison can see
    effects = args[1].split(",")
    filters_only = all(PEAK_REL[e] == 1e-3 for e in effects)
    m = EDGE_MARGIN if filters_only and not compat.has_extend() else 0
    err = np.abs(got[..., :3] - want[..., :3])[m: got.shape[0] - m, m: got.shape[1] - m]
    if compat.has_extend() or filters_only:
        tol = max(PEAK_REL[e] for e in effects)
        assert err.max() <= tol * max(1.0, float(np.abs(want[..., :3]).max()))
    else:
        assert err.mean() <= MEAN_REL_45 * changed.mean()
    np.testing.assert_array_equal(got[..., 3], want[..., 3])


#: A frame whose glare buffer (25x14), glow levels (12x7, 6x4) and frame-to-buffer
#: ratio (3.96 by 4.07) are neither even nor powers of two.
ODD_SIZE = "99x57"


def test_node_path_takes_glare_at_an_odd_frame_size(bpy, scene, tmp_path):
    from addon import compat

    runs = {}
    for path in ("numpy", "nodes"):
        runs[path] = rtfx("render", scene, "--frame", 2, "--resolution", ODD_SIZE,
                          "-o", tmp_path / path, *CHAINS["glare"], "--path", path)
        assert runs[path].returncode == 0, runs[path].stderr[-2000:]
    assert _path_line(runs["nodes"]).startswith("rtfx: render path nodes: asked for")
    want = _read(tmp_path / "numpy" / "tiny_0002.exr")
    got = _read(tmp_path / "nodes" / "tiny_0002.exr")
    assert got.shape == want.shape == (57, 99, 4)
    err = np.abs(got[..., :3] - want[..., :3])
    if compat.has_extend():
        assert err.max() <= PEAK_REL["glare"] * float(np.abs(want[..., :3]).max())
    else:
        assert err.mean() <= MEAN_REL_45 * float(np.abs(want[..., :3]).mean())


def test_auto_says_which_path_and_why(bpy, scene, tmp_path):
    import re

    from addon import compat

    proc = _render(scene, tmp_path / "a", *CHAINS["glare"])
    line = _path_line(proc)
    if not compat.has_extend():
        assert line.startswith("rtfx: render path numpy: ") and "border" in line
        return
    m = re.fullmatch(r"rtfx: render path (\w+): the cheaper at 128x64 on (\d+) cores: "
                     r"estimated ([0-9.]+) s per frame after the render for numpy \(passes "
                     r"file, read, chain\), ([0-9.]+) s for the nodes in the compositor", line)
    assert m, line
    assert int(m.group(2)) == os.cpu_count()
    assert m.group(1) == ("nodes" if float(m.group(4)) < float(m.group(3)) else "numpy")
    assert ("effects as nodes" in frame_lines(proc.stdout)[0]) == (m.group(1) == "nodes")


def test_auto_takes_the_cheaper_estimate_for_the_chain_and_the_cores(bpy, empty_scene):
    from addon import compat
    from addon.passes import render_nodes

    scene = empty_scene
    scene.render.resolution_x, scene.render.resolution_y = 2048, 1024
    scene.render.resolution_percentage = 100
    scene.render.threads_mode = "FIXED"
    picks = {}
    for threads in (1, 2, 64):
        scene.render.threads = threads
        for chain in ([("glare", {})], [("heat_haze", {})]):
            path, why = render_nodes.choose("auto", chain, scene)
            numpy_s, nodes_s = render_nodes.estimate(chain, (2048, 1024), threads)
            assert f"on {threads} cores" in why or not compat.has_extend()
            picks[(threads, chain[0][0])] = path
            if compat.has_extend():
                assert path == ("nodes" if nodes_s < numpy_s else "numpy")
    if compat.has_extend():
        # On the measured 2 cores the numpy core is the cheaper for glare, the groups
        # for heat haze; with many cores the compositor's share shrinks.
        assert picks[(1, "glare")] == picks[(2, "glare")] == "numpy"
        assert picks[(2, "heat_haze")] == picks[(64, "glare")] == "nodes"
    else:
        assert set(picks.values()) == {"numpy"}
    numpy_2, nodes_2 = render_nodes.estimate([("glare", {})], (1920, 1080), 2)
    numpy_4k, nodes_4k = render_nodes.estimate([("glare", {})], (3840, 2160), 2)
    assert numpy_4k == pytest.approx(4 * numpy_2) and nodes_4k == pytest.approx(4 * nodes_2)


@pytest.mark.parametrize("args, reason", [
    (["--effects", "glare", "--set", "glare.afterimage=0.5"], "glare.afterimage = 0.5"),
    (["--effects", "dof", "--set", "dof.quality=bokeh"], "dof.quality = 'bokeh'"),
    (["--effects", "glare", "--keep-passes"], "only the numpy path writes a passes file"),
    (["--effects", "dof", "--resolution", "96x54"], "multiples of 4"),
    (["--effects", "glare", "--format", "exr-multilayer"], "multilayer EXR"),
])
def test_what_the_node_path_cannot_do_falls_back_to_numpy_saying_why(bpy, scene, tmp_path,
                                                                      args, reason):
    for asked in ("auto", "nodes"):
        proc = _render(scene, tmp_path / asked, *args, "--path", asked)
        line = _path_line(proc)
        assert line.startswith("rtfx: render path numpy: ") and reason in line, line
        assert ("the node path cannot" in line) == (asked == "nodes")
        assert "passes file" in frame_lines(proc.stdout)[0]


def test_a_bad_path_is_refused(scene):
    proc = rtfx("render", scene, "--frame", 2, "--path", "gpu")
    assert proc.returncode == 2 and "--path" in proc.stderr


# --------------------------------------------------------------------- in process


def _state(bpy, scene):
    """What the node path may touch, as plain values."""
    from addon import compat

    layer = scene.view_layers[0]
    tree = compat.scene_compositor(scene)
    return {
        "groups": sorted((g.name, len(g.nodes)) for g in bpy.data.node_groups),
        "tree": None if tree is None else (tree.name, sorted(n.name for n in tree.nodes),
                                           sorted((lk.from_node.name, lk.to_node.name)
                                                  for lk in tree.links)),
        "use_z": layer.use_pass_z, "aovs": [a.name for a in layer.aovs],
        "compositing": scene.render.use_compositing, "filepath": scene.render.filepath,
        "frame": scene.frame_current, "images": sorted(i.name for i in bpy.data.images
                                                       if i.name != "Render Result"),
        "use_dof": scene.camera.data.dof.use_dof,
    }


@pytest.fixture
def own_scene(bpy, scene):
    """The tiny scene opened here, with a compositor tree of its own (a Blur between
    the Render Layers and the output) and a stale "RTFX Glare" group of its own."""
    from addon import compat

    bpy.ops.wm.open_mainfile(filepath=scene)
    sc = bpy.context.scene
    sc.render.resolution_x, sc.render.resolution_y = 128, 64
    tree = compat.compositor_tree(sc)
    rl = tree.nodes.new("CompositorNodeRLayers")
    blur = tree.nodes.new("CompositorNodeBlur")
    tree.links.new(rl.outputs["Image"], blur.inputs["Image"])
    tree.links.new(blur.outputs["Image"], compat.output_socket(tree))
    own = compat.new_tree("RTFX Glare")
    own.nodes.new("NodeReroute")
    sc.camera.data.dof.use_dof = True
    yield sc
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)


def _frames(scene, chain, out, **kw):
    from addon.passes import job

    return list(job.frames(scene, chain, [2], lambda f: str(out / f"f_{f:04d}.exr"),
                           render_path="nodes", **kw))


def test_the_node_path_leaves_the_scene_and_its_groups_as_they_were(bpy, own_scene, tmp_path):
    scene = own_scene
    before = _state(bpy, scene)
    chain = [("glare", {"weight_source": "aov", "threshold": 5.0}), ("dof", {})]
    (result,) = _frames(scene, chain, tmp_path)
    assert not result.error, result.error
    assert os.listdir(tmp_path) == ["f_0002.exr"]
    assert _state(bpy, scene) == before
    assert len(bpy.data.node_groups["RTFX Glare"].nodes) == 1  # the file's own, not rebuilt


def test_a_failed_frame_leaves_no_file_and_the_scene_as_it_was(bpy, own_scene, tmp_path,
                                                               monkeypatch):
    from addon.passes import render_nodes

    def fail(path, file_format, *, name=None):
        raise OSError(f"writing {name} failed: the file stops early (is the disk full?)")

    monkeypatch.setattr(render_nodes, "check_complete", fail)
    scene = own_scene
    before = _state(bpy, scene)
    (result,) = _frames(scene, [("glare", {})], tmp_path)
    assert "is the disk full?" in result.error
    assert result.line().startswith("frame 2: FAILED: OSError")
    assert os.listdir(tmp_path) == []
    assert _state(bpy, scene) == before


def test_a_frame_that_fails_to_build_restores_everything(bpy, own_scene, tmp_path, monkeypatch):
    from addon.nodes import chain_tree

    def broken(*args, **kwargs):
        raise RuntimeError("group build failed")

    monkeypatch.setattr(chain_tree, "_group_for", broken)
    scene = own_scene
    before = _state(bpy, scene)
    (result,) = _frames(scene, [("edges", {})], tmp_path)
    assert result.error == "RuntimeError: group build failed"
    assert os.listdir(tmp_path) == [] and _state(bpy, scene) == before


@pytest.mark.parametrize("chain, size, reason", [
    ([("glare", {})], (1920, 1080), ""),
    ([("glare", {})], (2048, 1024), ""),
    ([("glare", {})], (128, 64), ""),
    ([("glare", {})], (640, 360), ""),
    ([("glare", {})], (333, 197), ""),
    ([("glare", {})], (5, 4), ""),
    ([("glare", {})], (3840, 2160), ""),  # the glow starts from the buffer halved
    ([("glare", {"buffer_size": 0.5})], (1920, 1080), ""),
    ([("glare", {"buffer_size": 0.3, "streaks": 6})], (1001, 563), ""),
    ([("glare", {"buffer_size": 0.01})], (1920, 1080), "below 0.0625"),
    ([("glare", {"buffer_size": 0.3})], (190, 95), "single precision"),
    ([("glare", {"glow_size": 0.25})], (1920, 1080), "halved 4 times"),
    ([("glare", {"buffer_size": 1.0})], (3840, 2160), "the star's source"),
    ([("dof", {})], (3840, 2160), ""),
    ([("dof", {})], (96, 54), "multiples of 4"),
    ([("dof", {"blur_lookup": "table_w"})], (128, 64), "dof.blur_lookup = 'table_w'"),
    ([("glare", {"afterimage": 0.3})], (128, 64), "glare.afterimage = 0.3"),
    ([("glare", {"afterimage": 0.3, "strength": 0.0})], (128, 64), ""),  # inactive
])
def test_what_the_groups_cover_at_a_frame_size(bpy, chain, size, reason):
    from addon.nodes.chain_tree import not_as_nodes

    got = not_as_nodes(chain, size)
    assert (reason in got) if reason else got == "", got


def test_the_render_operator_takes_the_node_path_when_asked(bpy, own_scene, tmp_path, capsys):
    from addon import compat
    from addon.passes import operator as operators
    from addon.scene import chain

    chain.register()
    operators.register()
    try:
        scene = own_scene
        chain.chain_to_scene(scene, [("edges", {})])
        scene.render.filepath = str(tmp_path / "f_####")
        before = _state(bpy, scene)
        assert bpy.ops.rtfx.render_passes(render_path="nodes") == {"FINISHED"}
        out = capsys.readouterr().out
        lines = [ln for ln in out.splitlines() if ln.startswith("RTFX frame")]
        assert len(lines) == 1 and "effects as nodes" in lines[0]
        assert os.listdir(tmp_path) == [f"f_{scene.frame_current:04d}.exr"]
        assert _state(bpy, scene) == before
        assert bpy.ops.rtfx.render_passes(render_path="numpy") == {"FINISHED"}
        assert "passes file" in capsys.readouterr().out
        assert compat.scene_compositor(scene) is not None  # the scene's own tree is kept
    finally:
        operators.unregister()
        chain.unregister()
