"""The scene camera as DOF settings: lens, sensor fit, focus object, clamping, and
the Use Scene Camera switch."""

import pytest

from addon import camera

pytestmark = [pytest.mark.blender, pytest.mark.compat]

FOCUS_TOL = 1e-5  # metres


@pytest.fixture
def shot(empty_scene, bpy):
    data = bpy.data.cameras.new("cam")
    cam = bpy.data.objects.new("cam", data)
    empty_scene.collection.objects.link(cam)
    empty_scene.camera = cam
    cam.location = (0.0, 0.0, 0.0)
    cam.rotation_euler = (0.0, 0.0, 0.0)  # looks down -Z
    data.lens, data.sensor_width, data.sensor_height = 85.0, 36.0, 24.0
    data.dof.aperture_fstop = 1.4
    data.dof.focus_distance = 3.0
    return empty_scene, cam


def test_lens_settings_read_the_camera(shot):
    scene, cam = shot
    assert camera.lens_settings(scene) == pytest.approx(
        {"focal_length": 85.0, "sensor_width": 36.0, "f_stop": 1.4, "focus_distance": 3.0})
    cam.data.sensor_fit = "VERTICAL"
    assert camera.lens_settings(scene)["sensor_width"] == pytest.approx(24.0)
    assert camera.lens_extra(scene) == {"sensor_fit": "VERTICAL", "ortho": False}
    cam.data.type = "ORTHO"
    assert camera.lens_extra(scene)["ortho"] is True


def test_focus_object_depth_is_measured_along_the_view_axis(shot, bpy):
    scene, cam = shot
    target = bpy.data.objects.new("target", None)
    scene.collection.objects.link(target)
    target.location = (2.0, 1.0, -7.0)  # 7 m in front, off axis
    cam.data.dof.focus_object = target
    bpy.context.view_layer.update()
    assert camera.focus_distance(cam) == pytest.approx(7.0, abs=FOCUS_TOL)
    target.location = (0.0, 0.0, 4.0)  # behind the camera: clamps to 0
    bpy.context.view_layer.update()
    assert camera.focus_distance(cam) == 0.0


def test_chain_takes_the_camera_only_where_use_camera_is_on(shot):
    scene, cam = shot
    cam.data.dof.aperture_fstop = 0.01  # Blender allows it; the thin-lens range starts at 0.1
    chain = [("dof", {"focal_length": 20.0}), ("dof", {"use_camera": False, "f_stop": 8.0}),
             ("glare", {"strength": 0.5}, False)]
    got = camera.chain_with_camera(chain, scene)
    assert got[0][1]["focal_length"] == 85.0 and got[0][1]["f_stop"] == 0.1
    assert got[1][1] == {"use_camera": False, "f_stop": 8.0}
    assert got[2] == ("glare", {"strength": 0.5}, False)


def test_no_camera_leaves_the_chain_alone(empty_scene):
    chain = [("dof", {"f_stop": 4.0})]
    assert camera.lens_settings(empty_scene) == {}
    assert camera.chain_with_camera(chain, empty_scene) == [("dof", {"f_stop": 4.0}, True)]
