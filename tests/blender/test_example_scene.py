"""The example scene generator and the committed night street scene."""

import hashlib
import importlib.util
import math
from pathlib import Path

import pytest

pytestmark = pytest.mark.blender

REPO = Path(__file__).resolve().parents[2]
GENERATOR = REPO / "example_blends" / "make_scenes.py"
COMMITTED = REPO / "example_blends" / "night_street.blend"
LUMA = (0.2126, 0.7152, 0.0722)  # Rec.709
EQUAL_LUMINANCE_TOL = 0.01  # relative
NAMED = ("Water", "Focus", "Camera", "Car", "CarHeadlights", "EdgeGreen", "EdgeMagenta", "NearSign", "WindowsL",
         "WindowsR", "NeonPink", "NeonCyan", "StreetLamp.00", "StreetLamp.07")


@pytest.fixture(scope="module")
def make_scenes(bpy):
    spec = importlib.util.spec_from_file_location("make_scenes", GENERATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def generated(bpy, make_scenes, tmp_path_factory):
    """The generator's output in a temporary folder (the committed file is left alone)."""
    before = hashlib.sha256(COMMITTED.read_bytes()).hexdigest()
    out = tmp_path_factory.mktemp("example_blends")
    assert make_scenes.main(["--output-dir", str(out)]) == 0
    assert hashlib.sha256(COMMITTED.read_bytes()).hexdigest() == before
    return out / "night_street.blend"


def _open(bpy, path):
    bpy.ops.wm.open_mainfile(filepath=str(path))
    return bpy.context.scene


def _emission(material):
    node = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeEmission")
    return tuple(node.inputs["Color"].default_value)[:3], node.inputs["Strength"].default_value


def _distance_to_camera(scene, obj):
    cam = scene.camera.matrix_world.translation
    return min((obj.matrix_world @ _vector(c) - cam).length for c in obj.bound_box)


def _vector(values):
    from mathutils import Vector

    return Vector(values)


def _check_scene(bpy, scene):
    objects = bpy.data.objects
    missing = [n for n in NAMED if n not in objects]
    assert not missing

    # Glare sources: every lamp bulb, neon sign and window emits far above 1.0.
    for name in ("LampBulb", "NeonPink", "NeonCyan", "NeonGreen", "NeonOrange", "Window"):
        _, strength = _emission(bpy.data.materials[name])
        assert strength >= 5.0, name
    bulbs = [o for o in objects if o.name.startswith("StreetLamp.") and o.type == "MESH"]
    assert len(bulbs) >= 6
    assert all(_emission(o.active_material)[1] > 1.0 for o in bulbs)

    # Afterimages: the car's headlights move towards the camera over the frame range.
    assert (scene.frame_start, scene.frame_end, scene.frame_current) == (1, 48, 1)
    assert _emission(bpy.data.materials["Headlight"])[1] > 1.0
    distances = []
    for frame in (scene.frame_start, scene.frame_end):
        scene.frame_set(frame)
        distances.append(_distance_to_camera(scene, objects["CarHeadlights"]))
    scene.frame_set(scene.frame_start)
    assert distances[0] - distances[1] > 30.0

    # Edges: the green/magenta pair has equal luminance and very different colours.
    green, _ = _emission(bpy.data.materials["EdgeGreen"])
    magenta, _ = _emission(bpy.data.materials["EdgeMagenta"])
    lg, lm = (sum(w * c for w, c in zip(LUMA, rgb, strict=True)) for rgb in (green, magenta))
    assert abs(lg - lm) <= EQUAL_LUMINANCE_TOL * lm
    assert sum((a - b) ** 2 for a, b in zip(green, magenta, strict=True)) > 0.5

    # Depth of field: focus object set, a wide aperture, geometry well in front and behind.
    cam = scene.camera.data
    assert cam.dof.use_dof and cam.dof.focus_object == objects["Focus"]
    assert 1.39 <= cam.dof.aperture_fstop <= 2.8 and 35.0 <= cam.lens <= 50.0
    focus = _distance_to_camera(scene, objects["Focus"])
    assert _distance_to_camera(scene, objects["NearSign"]) < 0.5 * focus
    assert max(_distance_to_camera(scene, o) for o in bulbs) > 8 * focus

    # Water: the plane the water feature will drive.
    water = objects["Water"]
    assert water.type == "MESH" and len(water.data.polygons) == 1
    assert math.isclose(water.data.polygons[0].normal.z, 1.0, abs_tol=1e-6)

    r = scene.render
    assert r.engine == "CYCLES" and scene.cycles.device == "CPU"
    assert (r.resolution_x, r.resolution_y, r.resolution_percentage) == (640, 360, 100)
    assert scene.cycles.samples <= 32
    world = scene.world.node_tree.nodes["Background"]
    assert max(world.inputs["Color"].default_value[:3]) < 0.1  # a night sky
    assert world.inputs["Color"].default_value[2] > world.inputs["Color"].default_value[0]


def test_generated_scene_has_every_feature(bpy, generated):
    _check_scene(bpy, _open(bpy, generated))


@pytest.mark.compat
def test_committed_scene_opens_and_has_every_feature(bpy):
    _check_scene(bpy, _open(bpy, COMMITTED))


def test_render_writes_an_image_of_the_right_size(bpy, make_scenes, generated, tmp_path):
    scene = _open(bpy, generated)
    scene.render.image_settings.file_format = "JPEG"
    before_path, before_format = scene.render.filepath, "JPEG"
    out = make_scenes.render(scene, tmp_path / "tiny.png", resolution=(160, 90), samples=4)
    assert [p.name for p in tmp_path.iterdir()] == ["tiny.png"]  # no temporary left
    image = bpy.data.images.load(str(out))
    try:
        assert tuple(image.size) == (160, 90)
        pixels = list(image.pixels)
    finally:
        bpy.data.images.remove(image)
    rgb = [v for i, v in enumerate(pixels) if i % 4 != 3]
    assert max(rgb) == 1.0  # the bright sources clip in the plain render
    assert sum(rgb) / len(rgb) < 0.35  # and it is still night
    # The scene's own settings are restored after the override.
    assert (scene.render.resolution_x, scene.cycles.samples) == (640, 16)
    assert scene.render.filepath == before_path
    assert scene.render.image_settings.file_format == before_format


def test_render_failure_leaves_no_file(bpy, make_scenes, generated, tmp_path):
    scene = _open(bpy, generated)
    scene.camera = None  # Blender refuses to render without a camera
    with pytest.raises(RuntimeError):
        make_scenes.render(scene, tmp_path / "none.png", resolution=(16, 9), samples=1)
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("argv", [["--samples", "0"], ["--resolution", "640"],
                                  ["--resolution", "0x10"]])
def test_generator_refuses_bad_arguments(make_scenes, tmp_path, argv):
    with pytest.raises(SystemExit) as exc:
        make_scenes.main(["--output-dir", str(tmp_path), *argv])
    assert exc.value.code == 2
    assert not any(tmp_path.iterdir())
