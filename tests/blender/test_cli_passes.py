"""``passes``: which render passes a chain needs, and why."""

import pytest

from addon import cli

pytestmark = pytest.mark.blender


def _passes(capsys, *args):
    status = cli.main(["passes", *args])
    out = capsys.readouterr()
    lines = [ln for ln in out.out.splitlines() if ":" in ln and not ln[:2].isdigit()]
    return status, {ln.split(" ")[0]: ln for ln in lines}, out.err


@pytest.mark.parametrize(
    "args, wanted",
    [
        (["--effects", "glare"], {"image"}),
        (["--effects", "dof"], {"image", "depth"}),
        (["--effects", "glare", "--set", "glare.weight_source=aov"], {"image", "glare_weight"}),
        (["--effects", "glare,dof", "--set", "glare.weight_source=aov"],
         {"image", "depth", "glare_weight"}),
        (["--effects", "dof", "--set", "dof.max_blur=0"], {"image"}),  # zero strength: a no-op
        (["--effects", ""], {"image"}),
    ],
)
def test_passes_for_chains(bpy, capsys, args, wanted):
    status, lines, err = _passes(capsys, "-", *args)
    assert status == 0, err
    assert set(lines) == wanted
    if "depth" in wanted:
        assert "(Depth)" in lines["depth"] and "dof" in lines["depth"]
    if "glare_weight" in wanted:
        assert "(rtfx_luminance)" in lines["glare_weight"]
        assert "weight_source" in lines["glare_weight"]


def test_passes_of_a_scene_file(bpy, capsys, tmp_path):
    from tests.blender._cli_scene import make_scene

    scene = make_scene(tmp_path / "s.blend")
    status, lines, err = _passes(capsys, scene, "--effects", "dof")
    assert status == 0, err
    assert set(lines) == {"image", "depth"}


@pytest.mark.parametrize(
    "args, named",
    [
        (["--effects", "bloom"], "--effects"),
        (["--effects", "glare", "--set", "glare.size=2"], "size"),
        (["--effects", "glare", "--set", "glare.strength=-1"], "glare.strength"),
        (["--effects", "glare", "--set", "dof.f_stop=2"], "dof"),
        (["--preset", "/nonexistent/look.json"], "--preset"),
    ],
)
def test_passes_bad_arguments(bpy, capsys, args, named):
    status, _, err = _passes(capsys, "-", *args)
    assert status == 2
    assert named in err


def test_passes_enable_exactly_the_needed_passes_and_restore(empty_scene):
    import bpy

    from addon.passes.enable import enabled_passes, only_passes

    layer = bpy.context.view_layer
    layer.use_pass_normal = True
    layer.use_pass_mist = True
    aov = layer.aovs.add()
    aov.name, aov.type = "mine", "COLOR"
    with only_passes(empty_scene, layer, ["image", "depth", "glare_weight"]):
        assert enabled_passes(layer) == ["image", "depth", "glare_weight"]
        assert not layer.use_pass_mist
        assert [a.name for a in layer.aovs] == ["rtfx_luminance"]
        assert empty_scene.render.use_single_layer
    assert layer.use_pass_normal and layer.use_pass_mist and not layer.use_pass_z
    assert [(a.name, a.type) for a in layer.aovs] == [("mine", "COLOR")]
    assert not empty_scene.render.use_single_layer
    with pytest.raises(RuntimeError), only_passes(empty_scene, layer, ["image"]):
        raise RuntimeError("a failed render")
    assert layer.use_pass_normal and [a.name for a in layer.aovs] == ["mine"]
    with pytest.raises(ValueError, match="vector"):
        with only_passes(empty_scene, layer, ["vector"]):
            pass
