"""``render`` picks a scene of a file with several (``--scene NAME``), and names
frames after the original .blend, not the ``NAME.flamenco.blend`` copy the
Flamenco add-on submits."""

import shutil
import subprocess
import sys

import pytest

from tests.blender._cli_scene import SIZE, frame_lines, make_scene, rtfx

pytestmark = pytest.mark.blender

#: A second scene, "Close-up", linked to the same objects and camera at another size.
SECOND = r"""
import bpy, sys
bpy.ops.wm.open_mainfile(filepath=sys.argv[-1])
first = bpy.context.scene
other = bpy.data.scenes.new("Close-up")
for obj in first.collection.objects:
    other.collection.objects.link(obj)
other.camera = first.camera
other.world = first.world
other.render.engine = first.render.engine
other.cycles.samples, other.cycles.use_denoising = 2, False
other.render.resolution_x, other.render.resolution_y = 40, 24
other.render.resolution_percentage = 100
other.render.image_settings.file_format = 'OPEN_EXR'
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[-1])
"""


@pytest.fixture(scope="module")
def two_scenes(tmp_path_factory):
    path = make_scene(tmp_path_factory.mktemp("scenes") / "shot010.blend")
    proc = subprocess.run([sys.executable, "-c", SECOND, "--", path], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return path


def _size(bpy, path):
    from addon.passes.read import load_pixels

    return load_pixels(str(path)).shape[:2]


def test_scene_option_renders_that_scene(bpy, two_scenes, tmp_path):
    out = tmp_path / "close"
    proc = rtfx("render", two_scenes, "--scene", "Close-up", "--frame", 1, "--effects", "glare",
                "-o", out)
    assert proc.returncode == 0, proc.stderr[-1500:]
    assert len(frame_lines(proc.stdout)) == 1
    assert _size(bpy, out / "shot010_0001.exr") == (24, 40)
    proc = rtfx("render", two_scenes, "--frame", 1, "--effects", "", "-o", tmp_path / "main")
    assert proc.returncode == 0, proc.stderr[-1500:]
    assert _size(bpy, tmp_path / "main" / "shot010_0001.exr") == (SIZE[1], SIZE[0])


def test_an_unknown_scene_exits_2_naming_the_scenes(bpy, two_scenes, tmp_path):
    proc = rtfx("render", two_scenes, "--scene", "Wide", "--frame", 1, "-o", tmp_path)
    assert proc.returncode == 2
    assert "no scene 'Wide'" in proc.stderr and "'Close-up'" in proc.stderr
    assert not list(tmp_path.iterdir())


def test_frames_are_named_after_the_blend_the_farm_copy_was_made_from(bpy, two_scenes,
                                                                      tmp_path):
    from addon.passes import job

    copy = tmp_path / "shot010.flamenco.blend"
    shutil.copy(two_scenes, copy)
    proc = rtfx("render", copy, "--frame", 1, "--effects", "", "-o", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr[-1500:]
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["shot010_0001.exr"]
    assert job.blend_stem("/p/a.flamenco.blend") == "a"
    assert job.blend_stem("/p/a.blend") == "a"
    assert job.blend_stem("/p/.flamenco.blend") == ".flamenco"
    assert job.blend_stem("") == ""
