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


def test_sync_camera_without_camera_cancels(bpy, registered):
    with pytest.raises(RuntimeError, match="no camera"):
        bpy.ops.rtfx.sync_camera()


def test_add_glare_with_weight_enables_only_the_aov(bpy, registered):
    scene = bpy.context.scene
    assert bpy.ops.rtfx.add_effect(effect="RTFX Glare", use_glare_weight=True) == {"FINISHED"}
    assert [a.name for a in scene.view_layers[0].aovs] == ["rtfx_luminance"]
    assert not scene.view_layers[0].use_pass_z
