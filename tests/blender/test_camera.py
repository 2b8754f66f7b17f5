"""The scene camera as DOF settings: lens, sensor fit, focus object, clamping, and
the Use Scene Camera switch."""

import json
import math

import pytest

from addon.scene import camera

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
    cam.data.dof.aperture_blades, cam.data.dof.aperture_ratio = 6, 2.0
    cam.data.dof.aperture_rotation = math.radians(15.0)
    assert camera.lens_settings(scene) == pytest.approx(
        {"focal_length": 85.0, "sensor_width": 36.0, "f_stop": 1.4, "focus_distance": 3.0,
         "aperture_blades": 6, "aperture_rotation": 15.0, "aperture_ratio": 2.0})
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


def test_ignored_lens_names_what_the_camera_replaces(shot):
    scene, _ = shot
    lens = camera.lens_settings(scene)
    chain = [("dof", {"f_stop": 2.0, "focal_length": 85.0}),  # 85 is the camera's own
             ("dof", {"use_camera": False, "f_stop": 8.0}), ("dof", {"max_blur": 0.02})]
    lines = camera.ignored_lens(chain, lens)
    assert len(lines) == 1 and "effect 1" in lines[0]
    assert "f_stop=2 (camera 1.4)" in lines[0] and "focal_length" not in lines[0]
    assert camera.ignored_lens(chain, {}) == []  # no camera: the values are used


def test_own_dof_off_only_while_rtfx_blurs(shot):
    scene, cam = shot
    cam.data.dof.use_dof = True
    with camera.own_dof_off(scene, [("dof", {"max_blur": 0.01})]):
        assert cam.data.dof.use_dof is False
    assert cam.data.dof.use_dof is True
    with camera.own_dof_off(scene, [("dof", {"max_blur": 0.0}), ("glare", {})]):
        assert cam.data.dof.use_dof is True  # no RTFX blur: the lens stays


def test_kept_passes_carry_the_camera_in_their_header(shot, bpy, tmp_path):
    from addon import compat

    scene, cam = shot
    cam.data.dof.aperture_blades, cam.data.sensor_fit = 5, "VERTICAL"
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 1
    scene.render.resolution_x = scene.render.resolution_y = 8
    scene.render.stamp_note_text, scene.render.use_stamp = "the artist's note", True
    compat.set_exr(scene.render.image_settings, multilayer=True)
    scene.render.filepath = str(tmp_path / "passes.exr")
    with camera.stamped_camera(scene):
        bpy.ops.render.render(write_still=True, scene=scene.name)
    assert scene.render.stamp_note_text == "the artist's note" and scene.render.use_stamp
    record = camera.record_from_exr(str(tmp_path / "passes.exr"))
    assert record == pytest.approx({**camera.lens_settings(scene), "sensor_fit": "VERTICAL",
                                    "ortho": False})
    assert record["sensor_width"] == pytest.approx(24.0) and record["aperture_blades"] == 5


def test_camera_record_from_a_blend(shot, bpy, tmp_path):
    scene, cam = shot
    path = str(tmp_path / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    record = camera.record_from_blend(path + ":cam")
    assert record["focal_length"] == pytest.approx(85.0) and record["f_stop"] == pytest.approx(1.4)
    assert camera.record_from_blend(path)["focus_distance"] == pytest.approx(3.0)
    for bad, why in ((path + ":nothing", "no object"), (str(tmp_path / "x.blend"), "no such")):
        with pytest.raises(ValueError, match=why):
            camera.record_from_blend(bad)
    with pytest.raises(ValueError, match="camera record"):
        camera.check_record({"f_stop": -1}, "camera record")
    json.dumps(record)  # the header's form
