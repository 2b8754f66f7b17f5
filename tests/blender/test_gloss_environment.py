"""Gloss mips in Blender: ``gloss-mips`` writes the core's levels as EXRs and refuses
bad arguments; the ``RTFX Gloss Environment`` group renders in Cycles as a World and
in a material, picking the level of its Roughness and clamping at Max Level."""

import math
import os

import numpy as np
import pytest

from addon import cli
from addon.core import gloss
from tests import realfiles
from tests.blender import _images

pytestmark = [pytest.mark.blender, pytest.mark.compat]

#: Level files hold the core's float32 levels in 32-bit EXRs.
FILE_TOL = 1e-6
#: Two Cycles renders with the same seed, sample positions and texture lookups: what
#: differs is the group's float maths (weights of exactly 0 and 1, or 1 - 1e-7).
RENDER_TOL = 1e-4

SIZE = (16, 32)


def _env():
    from addon.dev.bench.gloss import environment

    return environment(*SIZE)


_write, _read = _images.write, _images.read


def test_cli_writes_every_level_of_the_core(bpy, tmp_path, capsys):
    env = _env()
    src = _write(tmp_path / "sky.exr", env)
    assert cli.main(["gloss-mips", src, "-o", str(tmp_path / "mips")]) == 0
    want = gloss.gloss_mips(_read(src)[..., :3], environment=True)
    files = sorted(os.listdir(tmp_path / "mips"))
    assert files == [f"sky_gloss_{n:02d}.exr" for n in range(len(want))]
    for n, level in enumerate(want):
        got = _read(tmp_path / "mips" / files[n])
        assert got.shape[:2] == level.shape[:2]
        np.testing.assert_allclose(got[..., :3], level, rtol=FILE_TOL, atol=FILE_TOL)
    assert "environment, 6 levels" in capsys.readouterr().out


def test_cli_refuses_bad_arguments_and_keeps_existing_levels(bpy, tmp_path, capsys):
    src = _write(tmp_path / "sky.exr", _env())
    out = str(tmp_path / "mips")
    assert cli.main(["gloss-mips", str(tmp_path / "nope.exr"), "-o", out]) == 2
    assert cli.main(["gloss-mips", src, "-o", out, "--spread", "9"]) == 2
    assert cli.main(["gloss-mips", src, "-o", out, "--levels", "0"]) == 2
    assert not os.path.exists(out)
    assert cli.main(["gloss-mips", src, "-o", out, "--levels", "2", "--flat"]) == 0
    first = (tmp_path / "mips" / "sky_gloss_01.exr").stat().st_mtime_ns
    assert cli.main(["gloss-mips", src, "-o", out, "--levels", "2"]) == 2
    assert "exists" in capsys.readouterr().err
    assert (tmp_path / "mips" / "sky_gloss_01.exr").stat().st_mtime_ns == first
    assert cli.main(["gloss-mips", src, "-o", out, "--levels", "2", "--overwrite"]) == 0
    assert sorted(os.listdir(out)) == ["sky_gloss_00.exr", "sky_gloss_01.exr"]
    not_image = tmp_path / "text.exr"
    not_image.write_text("no image")
    assert cli.main(["gloss-mips", str(not_image), "-o", out]) == 2


def test_the_group_builds_empty_as_an_asset(bpy, empty_scene):
    from addon import api

    group = api.ensure_node_group("RTFX Gloss Environment")
    textures = [n for n in group.nodes if n.bl_idname == "ShaderNodeTexEnvironment"]
    assert len(textures) == 8 and all(t.image is None for t in textures)


@pytest.fixture
def gloss_scene(bpy, empty_scene, tmp_path):
    """A Cycles scene (1 sample, fixed seed) with a camera, the levels of a small
    environment loaded and the group built for them."""
    from addon import compat
    from addon.gloss import files

    scene = empty_scene
    image = bpy.data.images.new("sky", SIZE[1], SIZE[0], alpha=True, float_buffer=True)
    rgba = np.ones(SIZE + (4,), np.float32)
    rgba[..., :3] = _env()
    image.pixels.foreach_set(rgba.ravel())
    group, paths = files.gloss_environment(image, str(tmp_path / "mips"),
                                           world=bpy.data.worlds.new("w"))
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 1
    scene.cycles.seed = 3
    scene.cycles.device = "CPU"
    scene.render.resolution_x, scene.render.resolution_y = 24, 16
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    compat.set_exr(scene.render.image_settings, codec="NONE", depth="32")
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.data.lens = 12.0
    cam.rotation_euler = (math.radians(80), 0.0, math.radians(30))
    scene.collection.objects.link(cam)
    scene.camera = cam
    return scene, group, files.load(paths), tmp_path


def _render(bpy, scene, path):
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True, scene=scene.name)
    return _read(path)[..., :3]


def _world(bpy, scene, group=None, image=None, roughness=0.0, max_level=None):
    from addon import compat

    world = bpy.data.worlds.new("probe")
    tree = compat.shader_tree(world)
    for node in list(tree.nodes):
        tree.nodes.remove(node)
    out = tree.nodes.new("ShaderNodeOutputWorld")
    bg = tree.nodes.new("ShaderNodeBackground")
    if group is not None:
        node = tree.nodes.new("ShaderNodeGroup")
        node.node_tree = group
        node.inputs["Roughness"].default_value = roughness
        node.inputs["World"].default_value = 1.0
        if max_level is not None:
            node.inputs["Max Level"].default_value = max_level
    else:
        node = tree.nodes.new("ShaderNodeTexEnvironment")
        node.image = image
        node.interpolation = "Linear"
    tree.links.new(node.outputs["Color"], bg.inputs["Color"])
    tree.links.new(bg.outputs["Background"], out.inputs["Surface"])
    scene.world = world


def _roughness_for(level, height):
    # roughness_level inverted: r^2 H / (pi c) = 2^level, c = 0.5 at spread 1.
    return math.sqrt(2.0**level * math.pi * 0.5 / height)


def test_world_renders_the_level_of_its_roughness_in_cycles(bpy, gloss_scene):
    scene, group, images, tmp = gloss_scene
    assert [n.image.name for n in group.nodes if n.bl_idname == "ShaderNodeTexEnvironment"] \
        == [i.name for i in images]
    renders = {}
    for n in (0, 2):
        _world(bpy, scene, image=images[n])
        renders[n] = _render(bpy, scene, tmp / f"plain{n}.exr")
    assert np.abs(renders[0] - renders[2]).mean() > 0.01  # the levels differ visibly
    _world(bpy, scene, group, roughness=0.0)
    np.testing.assert_allclose(_render(bpy, scene, tmp / "g0.exr"), renders[0],
                               rtol=RENDER_TOL, atol=RENDER_TOL)
    _world(bpy, scene, group, roughness=_roughness_for(2, SIZE[0]), max_level=5)
    np.testing.assert_allclose(_render(bpy, scene, tmp / "g2.exr"), renders[2],
                               rtol=RENDER_TOL, atol=RENDER_TOL)
    # Roughness 1 asks for a far lower level; Max Level 2 clamps it there.
    _world(bpy, scene, group, roughness=1.0, max_level=2)
    np.testing.assert_allclose(_render(bpy, scene, tmp / "g1.exr"), renders[2],
                               rtol=RENDER_TOL, atol=RENDER_TOL)


@pytest.mark.slow
def test_world_renders_the_level_of_its_roughness_in_eevee(bpy, gloss_scene):
    # EEVEE compiles shaders on the CPU here: about a minute for the two renders.
    scene, group, images, tmp = gloss_scene
    engines = [e.identifier for e in
               bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items]
    scene.render.engine = "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in engines \
        else "BLENDER_EEVEE"
    _world(bpy, scene, image=images[2])
    want = _render(bpy, scene, tmp / "eevee_plain.exr")
    _world(bpy, scene, group, roughness=_roughness_for(2, SIZE[0]), max_level=5)
    np.testing.assert_allclose(_render(bpy, scene, tmp / "eevee_group.exr"), want,
                               rtol=RENDER_TOL, atol=RENDER_TOL)


def test_material_reflects_the_blurred_environment_in_cycles(bpy, gloss_scene):
    from addon import compat

    scene, group, images, tmp = gloss_scene
    _world(bpy, scene, image=images[0])
    bpy.ops.mesh.primitive_plane_add(size=40.0, location=(0.0, 0.0, -1.0))
    plane = bpy.context.active_object

    def emit(source):
        mat = bpy.data.materials.new("m")
        tree = compat.shader_tree(mat)
        for node in list(tree.nodes):
            tree.nodes.remove(node)
        out = tree.nodes.new("ShaderNodeOutputMaterial")
        em = tree.nodes.new("ShaderNodeEmission")
        tree.links.new(source(tree), em.inputs["Color"])
        tree.links.new(em.outputs["Emission"], out.inputs["Surface"])
        plane.data.materials.clear()
        plane.data.materials.append(mat)

    def plain(tree):
        coord = tree.nodes.new("ShaderNodeTexCoord")
        tex = tree.nodes.new("ShaderNodeTexEnvironment")
        tex.image, tex.interpolation = images[3], "Linear"
        tree.links.new(coord.outputs["Reflection"], tex.inputs["Vector"])
        return tex.outputs["Color"]

    def grouped(tree):
        node = tree.nodes.new("ShaderNodeGroup")
        node.node_tree = group
        node.inputs["Roughness"].default_value = _roughness_for(3, SIZE[0])
        node.inputs["Max Level"].default_value = 5
        return node.outputs["Color"]

    emit(plain)
    want = _render(bpy, scene, tmp / "plain.exr")
    emit(grouped)
    np.testing.assert_allclose(_render(bpy, scene, tmp / "grouped.exr"), want,
                               rtol=RENDER_TOL, atol=RENDER_TOL)


def test_adding_the_group_again_keeps_its_levels(bpy, gloss_scene):
    from addon import api

    scene, group, images, tmp = gloss_scene
    again = api.ensure_node_group("RTFX Gloss Environment")
    assert again == group
    textures = [n.image for n in again.nodes if n.bl_idname == "ShaderNodeTexEnvironment"]
    assert textures == images


def test_a_hand_made_world_is_not_replaced(bpy, gloss_scene):
    from addon import compat
    from addon.gloss import files

    scene, group, images, tmp = gloss_scene
    world = bpy.data.worlds.new("mine")
    tree = compat.shader_tree(world)
    tree.nodes.new("ShaderNodeTexSky")
    with pytest.raises(ValueError, match="its own nodes"):
        files.gloss_environment(images[0], str(tmp / "again"), world=world)
    assert not os.path.exists(tmp / "again")


REAL = os.path.join(realfiles.EXR, "oei_TestImages_BrightRingsNanInf.exr")


@pytest.mark.skipif(not os.path.exists(REAL), reason="third-party test files not present")
def test_a_real_exr_with_nan_and_inf_gives_finite_levels_and_a_preview(bpy, tmp_path):
    out = tmp_path / "mips"
    preview = tmp_path / "sheet.png"
    assert cli.main(["gloss-mips", REAL, "-o", str(out), "--flat", "--levels", "6",
                     "--preview", str(preview)]) == 0
    source = gloss.sanitize_input(_read(REAL)[..., :3])
    names = sorted(os.listdir(out))
    assert len(names) == 6
    for name in names:
        level = _read(out / name)[..., :3]
        assert np.isfinite(level).all()
        np.testing.assert_allclose(level.mean(axis=(0, 1)), source.mean(axis=(0, 1)),
                                   rtol=1e-4)
    sheet = _read(preview)
    assert sheet.shape[1] == 4 * 256 + 3 * 4
