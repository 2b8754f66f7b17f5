"""The ``rtfx.render_passes`` operator: renders the scene's chain in frame order,
matches ``apply`` on the passes it kept, restores the scene, and reports errors
instead of raising them into Blender."""

import os

import numpy as np
import pytest

from tests.blender._cli_scene import make_scene

pytestmark = pytest.mark.blender

SAME_TOL = 1e-5


@pytest.fixture
def registered(bpy):
    from addon.passes import operator as operators
    from addon.scene import chain

    chain.register()
    operators.register()
    yield bpy
    operators.unregister()
    chain.unregister()


def test_operator_renders_the_range_and_matches_apply(registered, tmp_path, capsys):
    bpy = registered
    from addon import cli
    from addon.scene import chain

    blend = make_scene(tmp_path / "op.blend")
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    chain.chain_to_scene(scene, [("glare", {"streaks": 2, "afterimage": 0.5}),
                                 ("dof", {"focus_distance": 6.0, "use_camera": False})])
    scene.render.filepath = str(tmp_path / "out" / "f_####")
    scene.frame_current = 2
    layer = bpy.context.view_layer
    layer.use_pass_mist = True
    assert bpy.ops.rtfx.render_passes(animation=True, keep_passes=True) == {"FINISHED"}
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("RTFX frame")]
    assert [ln.split(":")[0] for ln in lines] == ["RTFX frame 1", "RTFX frame 2", "RTFX frame 3"]
    assert all("render" in ln and "post" in ln for ln in lines)
    out = tmp_path / "out"
    assert sorted(os.listdir(out)) == ["f_0001.exr", "f_0002.exr", "f_0003.exr", "passes"]
    # The scene is as it was: frame, output path, passes.
    assert scene.frame_current == 2 and scene.render.filepath.endswith("f_####")
    assert layer.use_pass_mist and not layer.use_pass_z
    # Frame 1 has no afterimage history, so apply on its passes gives the same image.
    target = tmp_path / "applied.exr"
    args = ["apply", str(out / "passes" / "f_0001.exr"), "-o", str(target), "--effects",
            "glare,dof", "--set", "glare.streaks=2", "--set", "glare.afterimage=0.5",
            "--set", "dof.focus_distance=6", "--set", "dof.use_camera=false"]
    assert cli.main(args) == 0
    from addon.passes.read import load_pixels

    a, b = load_pixels(str(out / "f_0001.exr")), load_pixels(str(target))
    assert np.abs(a - b).max() <= SAME_TOL


def test_operator_reports_a_bad_scene_and_writes_nothing(registered, tmp_path):
    bpy = registered
    blend = make_scene(tmp_path / "nocam.blend")
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    scene.camera = None
    scene.render.filepath = str(tmp_path / "out" / "f_####")
    with pytest.raises(RuntimeError, match="no camera"):  # how bpy.ops surfaces an ERROR report
        bpy.ops.rtfx.render_passes()
    assert not (tmp_path / "out").exists()


#: The render path and the RTFX Glare group on the same frame. They differ only where
#: the frame's glare buffer has an odd size: Blender realises odd-sized buffers half a
#: texel off centre (the groups round buffers to even sizes, the core does not).
#: Measured on this 96x54 frame: energy 0.55%, mean 4% of the glare's mean (5.0).
GLARE_ENERGY_REL = 0.02
POINT_LAMP_MEAN_REL = 0.1


def test_operator_matches_the_compositor_node_group(registered, tmp_path):
    bpy = registered
    from addon import api
    from addon.nodes import run
    from addon.passes.read import load_pixels, read_inputs
    from addon.scene import chain

    blend = make_scene(tmp_path / "nodes.blend")
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    chain.chain_to_scene(scene, [("glare", {"streaks": 0, "strength": 0.7})])
    scene.render.filepath = str(tmp_path / "out" / "f_####")
    scene.frame_current = 2
    assert bpy.ops.rtfx.render_passes(keep_passes=True) == {"FINISHED"}
    ours = load_pixels(str(tmp_path / "out" / "f_0002.exr"))
    image = read_inputs(str(tmp_path / "out" / "passes" / "f_0002.exr"), ["image"])["image"]
    group = api.ensure_node_group("RTFX Glare", streaks=0)
    theirs = run.run_group(group, {"Image": image, "Streaks": 0, "Strength": 0.7})
    glare = ours[..., :3] - image[..., :3]
    assert glare.mean() > 0.01  # the glare is there to compare
    assert abs((theirs[..., :3] - image[..., :3]).sum() - glare.sum()) <= GLARE_ENERGY_REL * glare.sum()
    err = np.abs(ours[..., :3] - theirs[..., :3])
    assert err.mean() <= POINT_LAMP_MEAN_REL * glare.mean()
