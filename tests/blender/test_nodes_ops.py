"""Operators of the RTFX node groups: add effects, sync and drive the camera."""

import pytest

pytestmark = [pytest.mark.blender, pytest.mark.compat]


@pytest.fixture
def registered(bpy, empty_scene):
    from addon.nodes import ops, panel

    ops.register()
    panel.register()
    yield ops
    panel.unregister()
    ops.unregister()


def _camera(bpy, scene):
    data = bpy.data.cameras.new("cam")
    obj = bpy.data.objects.new("cam", data)
    scene.collection.objects.link(obj)
    scene.camera = obj
    data.lens, data.dof.aperture_fstop, data.dof.focus_distance = 85.0, 1.8, 3.0
    return obj


def test_sync_camera_fills_and_drives_inputs(bpy, registered):
    from addon import compat

    scene = bpy.context.scene
    cam = _camera(bpy, scene)
    assert bpy.ops.rtfx.add_effect(effect="RTFX Z Defocus") == {"FINISHED"}
    node = registered.defocus_nodes(compat.compositor_tree(scene))[0]
    assert node.inputs["Focal Length"].default_value == pytest.approx(85.0)
    assert node.inputs["F-Stop"].default_value == pytest.approx(1.8)
    assert scene.view_layers[0].use_pass_z
    assert bpy.ops.rtfx.sync_camera(use_drivers=True) == {"FINISHED"}
    cam.data.lens = 35.0
    scene.frame_set(1)
    assert node.inputs["Focal Length"].default_value == pytest.approx(35.0)


def test_sync_camera_follows_sensor_fit_and_off_axis_focus_object(bpy, registered):
    from addon import camera, compat

    scene = bpy.context.scene
    cam = _camera(bpy, scene)
    cam.data.sensor_width, cam.data.sensor_height = 36.0, 20.0
    cam.location, cam.rotation_euler = (1.0, -2.0, 0.5), (1.2, 0.1, 0.4)
    target = bpy.data.objects.new("focus", None)
    scene.collection.objects.link(target)
    target.location = (3.0, 4.0, 1.0)
    cam.data.dof.focus_object = target
    assert bpy.ops.rtfx.add_effect(effect="RTFX Z Defocus") == {"FINISHED"}
    node = registered.defocus_nodes(compat.compositor_tree(scene))[0]
    assert bpy.ops.rtfx.sync_camera(use_drivers=True) == {"FINISHED"}
    drivers = {fc.data_path: fc.driver for fc in node.id_data.animation_data.drivers}
    for socket in registered.CAMERA_DRIVERS:
        driver = drivers[node.inputs[socket].path_from_id("default_value")]
        # Simple expressions: evaluated without running Python scripts.
        assert driver.is_valid and driver.is_simple_expression
    for fit, code, sensor in (("VERTICAL", 2, 20.0), ("HORIZONTAL", 1, 36.0), ("AUTO", 0, 36.0)):
        cam.data.sensor_fit = fit
        target.location.x += 0.5
        scene.frame_set(1)
        assert node.inputs["Sensor Fit"].default_value == code
        assert node.inputs["Sensor Width"].default_value == pytest.approx(sensor)
        depth = camera.focus_distance(cam)
        assert depth < (target.location - cam.location).length - 0.1  # off the view axis
        assert node.inputs["Focus Distance"].default_value == pytest.approx(depth, rel=1e-5)
    assert not node.inputs["Orthographic"].default_value
    cam.data.type = "ORTHO"
    scene.frame_set(1)
    assert node.inputs["Orthographic"].default_value


def test_sync_camera_without_camera_cancels(bpy, registered):
    with pytest.raises(RuntimeError, match="no camera"):
        bpy.ops.rtfx.sync_camera()


def test_add_glare_with_weight_enables_only_the_aov(bpy, registered):
    scene = bpy.context.scene
    assert bpy.ops.rtfx.add_effect(effect="RTFX Glare", use_glare_weight=True) == {"FINISHED"}
    assert [a.name for a in scene.view_layers[0].aovs] == ["rtfx_luminance"]
    assert not scene.view_layers[0].use_pass_z
