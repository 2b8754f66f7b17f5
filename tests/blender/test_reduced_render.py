"""The reduced-resolution translucent buffer on a real Cycles render: at full size the
main render plus the holdout layer is the one-pass render; smaller, the error stays
near the occluder's silhouette and the depth-aware upsample lowers it; the scene is
left as it was; ``--reduced`` arguments are checked before anything renders."""

import numpy as np
import pytest

from tests.blender._cli_scene import rtfx

pytestmark = pytest.mark.blender

SIZE = (96, 64)
#: Emission-only shaders at one sample: renders of the same scene differ only by
#: float rounding in the layer split and the blend.
SPLIT_TOL = 1e-5


def _emitter(bpy, name, color, strength, alpha=None):
    m = bpy.data.materials.new(name)
    if m.node_tree is None:
        m.use_nodes = True
    tree = m.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    em = tree.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (*color, 1)
    em.inputs["Strength"].default_value = strength
    shader = em
    if alpha is not None:
        mix = tree.nodes.new("ShaderNodeMixShader")
        mix.inputs["Fac"].default_value = alpha
        tree.links.new(tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0], mix.inputs[1])
        tree.links.new(em.outputs[0], mix.inputs[2])
        shader = mix
    tree.links.new(shader.outputs[0], out.inputs["Surface"])
    return m


def _plane(bpy, col, name, size, location, material):
    mesh = bpy.data.meshes.new(name)
    s = size / 2
    mesh.from_pydata([(-s, 0, -s), (s, 0, -s), (s, 0, s), (-s, 0, s)], [], [(0, 1, 2, 3)])
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    col.objects.link(obj)
    return obj


@pytest.fixture
def smoke_scene(empty_scene, bpy):
    sc = empty_scene
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = 1
    sc.cycles.use_denoising = False
    sc.render.resolution_x, sc.render.resolution_y = SIZE
    sc.render.resolution_percentage = 100
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.location, cam.rotation_euler = (0, -6, 0), (1.5708, 0, 0)
    sc.collection.objects.link(cam)
    sc.camera = cam
    stage = bpy.data.collections.new("Stage")
    smoke = bpy.data.collections.new("Smoke")
    sc.collection.children.link(stage)
    sc.collection.children.link(smoke)
    _plane(bpy, stage, "Wall", 20, (0, 6, 0), _emitter(bpy, "wall", (0.2, 0.3, 0.5), 1.0))
    _plane(bpy, stage, "Post", 0.8, (-0.6, -2, 0), _emitter(bpy, "post", (0.8, 0.3, 0.1), 1.0))
    for i, (x, z) in enumerate(((-0.3, 0.2), (0.4, -0.1), (0.1, 0.4))):
        _plane(bpy, smoke, f"Puff{i}", 2.0, (x, 1 + i * 0.3, z),
               _emitter(bpy, f"puff{i}", (0.9, 0.9, 0.9), 1.0, alpha=0.35))
    return sc


def _render(bpy, scene, tmp_path, spec):
    from addon.passes.reduced import render_frame_reduced
    from addon.passes.render import render_frame

    folder = tmp_path / ("small" if spec else "full")
    folder.mkdir()
    if spec is None:
        return render_frame(scene, 1, ["image"], str(folder))[0]["image"]
    return render_frame_reduced(scene, 1, ["image"], str(folder), spec=spec)[0]["image"]


def test_full_size_layer_adds_up_to_the_one_pass_render(bpy, smoke_scene, tmp_path):
    from addon.passes.reduced import Spec

    full = _render(bpy, smoke_scene, tmp_path, None)
    split = _render(bpy, smoke_scene, tmp_path, Spec("Smoke", {"scale": 1.0}))
    assert split.shape == full.shape == (SIZE[1], SIZE[0], 4)
    assert float(np.abs(split - full).max()) < SPLIT_TOL
    # and the smoke is really there: it brightens the wall by its alpha
    assert float(np.abs(full - _plain(bpy, smoke_scene, tmp_path)).max()) > 0.2


def _plain(bpy, scene, tmp_path):
    from addon.passes.render import render_frame

    folder = tmp_path / "plain"
    folder.mkdir()
    for o in bpy.data.collections["Smoke"].objects:
        o.hide_render = True
    try:
        return render_frame(scene, 1, ["image"], str(folder))[0]["image"]
    finally:
        for o in bpy.data.collections["Smoke"].objects:
            o.hide_render = False


def test_quarter_buffer_errs_at_the_silhouette_and_depth_upsample_helps(bpy, smoke_scene,
                                                                        tmp_path):
    from addon.passes.reduced import Spec

    full = _render(bpy, smoke_scene, tmp_path, None)
    errs = {}
    for method in ("bilinear", "depth"):
        (tmp_path / method).mkdir()
        got = _render(bpy, smoke_scene, tmp_path / method,
                      Spec("Smoke", {"scale": 0.25, "upsample": method}))
        errs[method] = float(np.mean(np.abs(got - full)[..., :3]))
    assert 0 < errs["depth"] < errs["bilinear"] < 0.05


def test_the_scene_is_left_as_it_was(bpy, smoke_scene, tmp_path):
    from addon.passes.reduced import Spec

    before = [(o.name, o.is_holdout, o.visible_camera) for o in smoke_scene.objects]
    r = smoke_scene.render
    size = (r.resolution_x, r.resolution_y, r.resolution_percentage, r.film_transparent)
    _render(bpy, smoke_scene, tmp_path, Spec("Smoke", {"scale": 0.5}))
    assert [(o.name, o.is_holdout, o.visible_camera) for o in smoke_scene.objects] == before
    assert (r.resolution_x, r.resolution_y, r.resolution_percentage, r.film_transparent) == size


def test_missing_or_empty_collection_is_named(bpy, smoke_scene):
    from addon.passes.reduced import collection_objects

    with pytest.raises(ValueError, match="no collection 'Fog'"):
        collection_objects(smoke_scene, "Fog")
    bpy.data.collections.new("Elsewhere")
    with pytest.raises(ValueError, match="not in scene"):
        collection_objects(smoke_scene, "Elsewhere")
    empty = bpy.data.collections.new("Empty")
    smoke_scene.collection.children.link(empty)
    with pytest.raises(ValueError, match="no renderable objects"):
        collection_objects(smoke_scene, "Empty")


@pytest.mark.parametrize("args, named", [
    (["--reduced-scale", "0.5"], "needs --reduced COLLECTION"),
    (["--reduced", "Smoke", "--reduced-scale", "0"], "--reduced-scale: must be in"),
    (["--reduced", "Smoke", "--reduced-upsample", "nearest"], "--reduced-upsample"),
    (["--reduced", "Fog"], "--reduced: no collection 'Fog'"),
])
def test_bad_reduced_arguments_exit_2(bpy, smoke_scene, tmp_path, args, named):
    path = tmp_path / "smoke.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    proc = rtfx("render", path, *args, "-o", tmp_path / "out")
    assert proc.returncode == 2, proc.stderr[-1500:]
    assert named in proc.stderr
    assert not (tmp_path / "out").exists()


def test_scene_setting_drives_the_render_path(bpy, smoke_scene, tmp_path):
    """The panel's setting (``scene.rtfx_reduced``) reaches the operator's and the
    command line's render path as the same spec, its ranges are the table's, and
    unregistering removes it."""
    from addon.core import reduced
    from addon.passes.reduced import scene_spec
    from addon.util import session

    with session.registered():
        group = smoke_scene.rtfx_reduced
        assert scene_spec(smoke_scene) is None  # off by default
        group.enabled = True
        with pytest.raises(ValueError, match="names no collection"):
            scene_spec(smoke_scene)
        group.collection = bpy.data.collections["Smoke"]
        group.scale, group.upsample, group.alpha_correction = 0.125, "bilinear", True
        spec = scene_spec(smoke_scene)
        assert spec.collection == "Smoke"
        assert spec.settings == {**reduced.SETTINGS.defaults(), "scale": 0.125,
                                 "upsample": "bilinear", "alpha_correction": True}
        prop = type(group).bl_rna.properties["scale"]
        assert (prop.hard_min, prop.hard_max) == pytest.approx((0.01, 1.0))
        assert "RTFX_PT_reduced" in dir(bpy.types)
        path = tmp_path / "set.blend"
        bpy.ops.wm.save_as_mainfile(filepath=str(path))
    assert not hasattr(bpy.types.Scene, "rtfx_reduced")
    # the command line picks the saved setting up when no --reduced is given
    proc = rtfx("render", path, "--effects", "", "-o", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr[-1500:]
    assert "reduced/passes_" in proc.stdout + proc.stderr
