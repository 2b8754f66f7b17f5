"""RTFX Water Reflection: the compositor group computes what the numpy core does,
stays finite on hard inputs and looks the same at two resolutions; the camera's
view is read once for both."""

import numpy as np
import pytest

from addon.core import reflection

pytestmark = [pytest.mark.blender, pytest.mark.compat]

#: 5.x Map UV filters bilinearly, as the core: float rounding only.
EXACT_5X = 1e-5
#: 4.5's Map UV filters anisotropically (EWA), a little wider than bilinear.
EWA_45 = 0.03
CAMERA = dict(right=(0.9939, 0.1104, 0.0), up=(0.0, 0.3, 0.954), back=(0.1, -0.954, 0.3),
              tan_x=0.5, tan_y=0.28)
KW = dict(strength=0.05, fresnel_strength=0.98, fresnel_bias=0.02, horizon=0.55)


def _inputs(h, w):
    v, u = np.meshgrid((np.arange(h) + .5) / h, (np.arange(w) + .5) / w, indexing="ij")
    img = np.ones((h, w, 4), np.float32)
    img[..., :3] = np.stack([0.3 + 0.2 * np.sin(13 * u), 0.4 + 0.3 * v, 0.5 + 0.1 * np.cos(11 * v)],
                            -1)
    refl = np.ones((h, w, 4), np.float32)
    refl[..., :3] = np.stack([np.sin(6 * u), np.cos(5 * v), u * v], -1) * 0.5 + 0.5
    nrm = np.stack([0.2 * np.sin(9 * u), 0.2 * np.cos(7 * v), np.ones_like(u)], -1)
    mask = (v < 0.6).astype(np.float32)
    return img, refl, nrm.astype(np.float32), mask


def _sockets(img, refl, nrm, mask, kw=KW):
    return {"Image": img, "Reflection": refl, "Normal": nrm, "Mask": mask,
            "Strength": kw["strength"], "Fresnel Strength": kw["fresnel_strength"],
            "Fresnel Bias": kw["fresnel_bias"], "Horizon": kw["horizon"],
            "Camera Right": CAMERA["right"], "Camera Up": CAMERA["up"],
            "Camera Back": CAMERA["back"], "Tan Half Width": CAMERA["tan_x"],
            "Tan Half Height": CAMERA["tan_y"]}


@pytest.fixture
def group(bpy):
    from addon import api

    return api.ensure_node_group("RTFX Water Reflection")


def test_group_matches_the_core(bpy, group):
    from addon import compat
    from addon.nodes import run

    img, refl, nrm, mask = _inputs(36, 64)
    nrm[3:5, 10:20] = 0.0  # no normal: flat water in both
    want = reflection.offset_reflection(img, refl, nrm, mask, **KW, **CAMERA)
    got = run.run_group(group, _sockets(img, refl, nrm, mask))
    err = float(np.abs(got[..., :3] - want[..., :3]).max())
    assert err < (EXACT_5X if compat.IS_5X else EWA_45)
    np.testing.assert_allclose(got[..., 3], img[..., 3])


def test_group_hard_inputs_stay_finite(bpy, group):
    from addon.nodes import run

    img, refl, nrm, mask = _inputs(8, 8)
    img[1, 1, :3] = np.inf
    img[2, 2, 0] = np.nan
    refl[3, 3, :3] = 1e30
    nrm[4, 4] = (np.nan, 0, 1)
    mask[5, 5] = 7.0
    got = run.run_group(group, _sockets(img, refl, nrm, mask))
    assert np.all(np.isfinite(got)) and float(np.abs(got).max()) <= 65504
    # Blender composites at least 4x4: the core alone takes 1x1 frames.


def test_group_is_resolution_independent(bpy, group):
    from addon.nodes import run

    small = run.run_group(group, _sockets(*_inputs(36, 64)))[..., :3]
    big = run.run_group(group, _sockets(*_inputs(72, 128)))[..., :3]
    big = big.reshape(36, 2, 64, 2, 3).mean(axis=(1, 3))
    # As the core: box-averaging a non-linear lookup is not point sampling it.
    assert float(np.abs(small - big).mean()) < 2e-3


def test_view_settings_of_the_scene_camera(bpy, empty_scene):
    from addon.scene.camera import view_settings

    sc = empty_scene
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    sc.collection.objects.link(cam)
    sc.camera = cam
    cam.rotation_euler = (1.4, 0.0, 0.3)
    sc.render.resolution_x, sc.render.resolution_y = 1600, 900
    cam.data.lens, cam.data.sensor_width = 50.0, 36.0
    bpy.context.view_layer.update()
    v = view_settings(sc)
    assert v["tan_x"] == pytest.approx(0.36)
    assert v["tan_y"] == pytest.approx(0.36 * 900 / 1600)
    m = np.array(cam.matrix_world.to_3x3())
    np.testing.assert_allclose(v["back"], m[:, 2], atol=1e-6)
    cam.data.type = "ORTHO"
    assert view_settings(sc) == {}


def test_operator_wires_the_group_for_the_water(bpy, empty_scene):
    """Add RTFX Water Reflection: the frame into Image and Reflection, the Normal pass,
    a cryptomatte matte of the water, the camera and its horizon filled in."""
    from addon import compat
    from addon.scene.camera import view_settings
    from addon.util import session

    sc = empty_scene
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    sc.collection.objects.link(cam)
    sc.camera = cam
    cam.location, cam.rotation_euler = (0, -8, 2), (1.45, 0, 0)
    bpy.ops.mesh.primitive_plane_add(size=20)
    water = bpy.context.active_object
    bpy.context.view_layer.update()
    with session.registered():
        assert bpy.ops.rtfx.water_reflection(water=water.name) == {"FINISHED"}
        tree = compat.compositor_tree(sc)
        node = next(n for n in tree.nodes if getattr(n, "node_tree", None) is not None
                    and n.node_tree.name == "RTFX Water Reflection")
        frame = node.inputs["Image"].links[0].from_socket
        assert node.inputs["Reflection"].links[0].from_socket == frame
        assert node.inputs["Normal"].links[0].from_socket.name == "Normal"
        mask = node.inputs["Mask"].links[0].from_node
        assert mask.bl_idname == "CompositorNodeCryptomatteV2"
        assert mask.matte_id == water.name
        assert mask.inputs["Image"].links[0].from_socket == frame
        assert bpy.context.view_layer.use_pass_normal
        assert bpy.context.view_layer.use_pass_cryptomatte_object
        view = view_settings(sc)
        assert tuple(node.inputs["Camera Back"].default_value) == pytest.approx(view["back"])
        want = reflection.horizon_row(up=view["up"], back=view["back"], tan_y=view["tan_y"])
        assert node.inputs["Horizon"].default_value == pytest.approx(want, abs=1e-6)
        assert 0.5 < want < 1.0  # the camera looks down: the horizon is above the centre
        with pytest.raises(RuntimeError, match="no water mesh 'Nope'"):
            bpy.ops.rtfx.water_reflection(water="Nope")
