"""The ``RTFX Water`` shader group rendered by Cycles: its Fresnel output is the
talk's r = clamp((1 - N.E)^4 s + b, 0, 1) taken with the rippled normal that the
normal image encodes, the same reflectance the ``RTFX Fresnel`` group computes."""

import math

import numpy as np
import pytest

pytestmark = [pytest.mark.blender]

#: Cycles' float shading and a 32-bit EXR round trip of a constant emission.
RENDER_TOL = 1e-4
VIEW = math.radians(60.0)  # camera tilt from straight down: N.E = cos 60 = 1/2 for flat water
S, B = 0.8, 0.05


def _expected(cos_ne):
    return min(1.0, max(0.0, (1.0 - max(0.0, cos_ne)) ** 4 * S + B))


@pytest.fixture
def fresnel_render(bpy, empty_scene, tmp_path):
    from addon import api, compat
    from addon.nodes.specs import water as water_spec

    scene = empty_scene
    bpy.ops.mesh.primitive_plane_add(size=4.0)
    plane = bpy.context.object
    mat = bpy.data.materials.new("probe")
    tree = compat.shader_tree(mat)
    tree.nodes.clear()
    group = tree.nodes.new("ShaderNodeGroup")
    group.node_tree = api.ensure_node_group(water_spec.NAME)
    group.inputs["Fresnel Strength"].default_value = S
    group.inputs["Fresnel Bias"].default_value = B
    emit = tree.nodes.new("ShaderNodeEmission")
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(group.outputs["Fresnel"], emit.inputs["Color"])
    tree.links.new(emit.outputs["Emission"], out.inputs["Surface"])
    plane.data.materials.append(mat)

    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    cam.data.type, cam.data.ortho_scale = "ORTHO", 0.5
    # Rotated about x by VIEW: the camera looks along (0, sin, -cos), so the
    # direction to the eye is E = (0, -sin VIEW, cos VIEW).
    cam.rotation_euler = (VIEW, 0.0, 0.0)
    cam.location = (0.0, -5.0 * math.sin(VIEW), 5.0 * math.cos(VIEW))
    scene.camera = cam
    r = scene.render
    r.engine = "CYCLES"
    scene.cycles.samples, scene.cycles.device = 1, "CPU"
    scene.cycles.use_denoising = False
    scene.world = None  # the emission alone reaches the camera
    r.resolution_x = r.resolution_y = 4
    r.resolution_percentage = 100
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_depth = "32"

    def render(tilt):
        """The Fresnel output where the normal image holds the object-space normal
        (0, -sin tilt, cos tilt): tilted towards the eye by ``tilt``."""
        n = (0.0, -math.sin(tilt), math.cos(tilt))
        group.inputs["Normal Color"].default_value = (*(0.5 + 0.5 * c for c in n), 1.0)
        r.filepath = str(tmp_path / f"tilt{tilt:.3f}.exr")
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(r.filepath)
        try:
            px = np.empty(len(img.pixels), np.float32)
            img.pixels.foreach_get(px)
        finally:
            bpy.data.images.remove(img)
        return px.reshape(-1, 4)[:, :3]

    return render


@pytest.mark.parametrize("tilt_degrees", [0.0, 30.0, -20.0])
def test_the_fresnel_output_is_the_talks_reflectance_with_the_rippled_normal(
        fresnel_render, tilt_degrees):
    tilt = math.radians(tilt_degrees)
    got = fresnel_render(tilt)
    want = _expected(math.cos(VIEW - tilt))  # N.E of the tilted normal
    assert np.all(np.abs(got - want) < RENDER_TOL), (got.min(), got.max(), want)
