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
    from addon import chain, operators

    chain.register()
    operators.register()
    yield bpy
    operators.unregister()
    chain.unregister()


def test_operator_renders_the_range_and_matches_apply(registered, tmp_path, capsys):
    bpy = registered
    from addon import chain, cli

    blend = make_scene(tmp_path / "op.blend")
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    chain.chain_to_scene(scene, [("glare", {"streaks": 2, "afterimage": 0.5}),
                                 ("dof", {"focus_distance": 6.0})])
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
            "--set", "dof.focus_distance=6"]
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
