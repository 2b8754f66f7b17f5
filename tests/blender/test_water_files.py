"""Water files: baked height/normal EXR sequences (atomic, interruptible) and
tileable normal map exports with renormalised mips."""

import os

import numpy as np
import pytest

pytestmark = [pytest.mark.blender]

GRID = 32
FRAMES = (1, 4)
UNIT_TOLERANCE = 1e-3  # |n| - 1 after 16-bit PNG quantisation and decoding
PNG_STEP = 1.0 / 65535


@pytest.fixture(scope="module")
def water(bpy):
    import addon.water as package
    from addon.water import image, ops, sim

    package.register()
    yield ops, sim, image
    package.unregister()


@pytest.fixture
def rainy_plane(bpy, empty_scene, water):
    ops, sim, _ = water
    sim.clear()
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    obj = bpy.context.object
    s = obj.rtfx_water
    s.resolution, s.rain_rate, s.drop_size, s.normal_strength = GRID, 8.0, 0.08, 2.0
    assert ops.add_water(obj, empty_scene) == ""
    empty_scene.frame_start, empty_scene.frame_end = FRAMES
    return obj


def load(bpy, path):
    from addon.water import image

    img = bpy.data.images.load(path, check_existing=False)
    img.colorspace_settings.name = "Non-Color"
    try:
        return image.read_pixels(img)[..., :3].copy()
    finally:
        bpy.data.images.remove(img)


def expected_names(stems, frames):
    return sorted(f"{stem}_{f:04d}.exr" for stem in stems for f in range(frames[0], frames[1] + 1))


def test_bake_writes_the_frames_and_switches_the_material(bpy, rainy_plane, water, tmp_path):
    ops, sim, _ = water
    s = rainy_plane.rtfx_water
    s.bake_directory = str(tmp_path)
    bpy.context.view_layer.objects.active = rainy_plane
    assert bpy.ops.rtfx.water_bake() == {"FINISHED"}
    folder = tmp_path / rainy_plane.name
    assert sorted(os.listdir(folder)) == expected_names(("height", "normal"), FRAMES)
    for frame in (1, 3):
        h = sim.simulate(rainy_plane, frame).h
        assert np.array_equal(load(bpy, str(folder / f"height_{frame:04d}.exr"))[..., 0], h)
    assert s.baked
    nodes = s.material.node_tree.nodes
    for name in ("RTFX Water Normal", "RTFX Water Height"):
        assert nodes[name].image.source == "SEQUENCE"
        assert nodes[name].image_user.frame_duration == FRAMES[1] - FRAMES[0] + 1
    # Removing the water also removes the sequence images (the files stay).
    images = len(bpy.data.images)
    ops.remove_water(rainy_plane)
    assert len(bpy.data.images) == images - 4
    assert len(os.listdir(folder)) == 8


def test_an_interrupted_bake_leaves_only_whole_frames(bpy, rainy_plane, water, tmp_path, monkeypatch):
    ops, _, image = water
    real, calls = image._rgba, []

    def dies_on_the_fifth_file(arr):
        calls.append(1)
        if len(calls) == 5:  # frame 3's height, while its temporary file exists
            raise KeyboardInterrupt
        return real(arr)

    monkeypatch.setattr(image, "_rgba", dies_on_the_fifth_file)
    images = len(bpy.data.images)
    with pytest.raises(KeyboardInterrupt):
        for _ in ops.bake_frames(bpy.context.scene, rainy_plane, str(tmp_path), *FRAMES):
            pass
    assert sorted(os.listdir(tmp_path)) == expected_names(("height", "normal"), (1, 2))
    assert len(bpy.data.images) == images  # no scratch image left behind
    monkeypatch.setattr(image, "_rgba", real)
    for name in os.listdir(tmp_path):
        assert np.all(np.isfinite(load(bpy, str(tmp_path / name))))

    # Stopping between frames (Esc) keeps what was written.
    job = ops.bake_frames(bpy.context.scene, rainy_plane, str(tmp_path / "esc"), *FRAMES)
    next(job)
    job.close()
    assert sorted(os.listdir(tmp_path / "esc")) == expected_names(("height", "normal"), (1, 1))


def test_exported_normal_maps_tile_and_stay_unit_length_at_every_mip(bpy, rainy_plane, water, tmp_path):
    from addon.core import water as core

    ops, sim, _ = water
    for _ in ops.export_frames(bpy.context.scene, rainy_plane, str(tmp_path), *FRAMES):
        pass
    levels = int(np.log2(GRID)) + 1
    seams = []
    names = sorted(os.listdir(tmp_path))
    assert names == sorted(f"normal_mip{lv}_{f:04d}.png" for lv in range(levels)
                           for f in range(FRAMES[0], FRAMES[1] + 1))
    for frame in range(FRAMES[0], FRAMES[1] + 1):
        for level in range(levels):
            n = load(bpy, str(tmp_path / f"normal_mip{level}_{frame:04d}.png")) * 2 - 1
            assert n.shape == (GRID >> level, GRID >> level, 3)
            assert np.abs(np.linalg.norm(n, axis=-1) - 1).max() < UNIT_TOLERANCE
        n0 = load(bpy, str(tmp_path / f"normal_mip0_{frame:04d}.png")) * 2 - 1
        h = sim.simulate(rainy_plane, frame).h
        exact = core.normals(h, strength=2.0, edge="wrap")
        assert np.abs(n0 - exact).max() < 2.5 * PNG_STEP
        # The map continues across its borders: the jump from the last column (row)
        # to the first is like the jump between any two neighbouring columns (rows).
        for axis in (0, 1):
            steps = np.abs(np.diff(n0, axis=axis, append=np.take(n0, [0], axis=axis)))
            seam = np.take(steps, -1, axis=axis).mean()
            inner = np.delete(steps, -1, axis=axis).mean()
            assert seam < 2 * inner + 4 * PNG_STEP
            seams.append(seam)
    assert max(seams) > 0.01  # waves did cross the borders


def test_export_needs_wrap_borders(bpy, rainy_plane, water, tmp_path):
    ops, _, _ = water
    rainy_plane.rtfx_water.edge = "CLOSED"
    rainy_plane.rtfx_water.export_directory = str(tmp_path)
    bpy.context.view_layer.objects.active = rainy_plane
    with pytest.raises(RuntimeError, match="Wrap"):
        bpy.ops.rtfx.water_export()
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_the_baked_sequence_renders_like_the_live_simulation(bpy, rainy_plane, water, tmp_path):
    _, _, image = water
    scene = bpy.context.scene
    bpy.ops.object.camera_add(location=(0, -2.5, 1.5), rotation=(1.0, 0, 0))
    scene.camera = bpy.context.object
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    if world.node_tree is None:
        world.use_nodes = True
    tree = world.node_tree
    checker = tree.nodes.new("ShaderNodeTexChecker")  # something sharp to reflect
    checker.inputs["Scale"].default_value = 8.0
    tree.links.new(tree.nodes.new("ShaderNodeTexCoord").outputs["Generated"], checker.inputs["Vector"])
    tree.links.new(checker.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    r = scene.render
    r.engine, scene.cycles.samples, scene.cycles.seed = "CYCLES", 2, 0
    r.resolution_x = r.resolution_y = 24
    r.image_settings.file_format = "OPEN_EXR"

    def render(name, frame):
        scene.frame_set(frame)
        r.filepath = str(tmp_path / f"{name}.exr")
        bpy.ops.render.render(write_still=True)
        return load(bpy, r.filepath)

    live = [render(f"live{f}", f) for f in (2, 3)]
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "scene.blend"))
    rainy_plane.rtfx_water.bake_directory = "//bake/"
    bpy.context.view_layer.objects.active = rainy_plane
    assert bpy.ops.rtfx.water_bake() == {"FINISHED"}
    node = rainy_plane.rtfx_water.material.node_tree.nodes["RTFX Water Normal"]
    assert node.image.filepath.startswith("//bake/")  # relative: farms mirror the folder
    baked = [render(f"baked{f}", f) for f in (2, 3)]
    assert np.abs(live[0] - live[1]).max() > 0.05  # the frames differ...
    assert np.array_equal(live[0], baked[0]) and np.array_equal(live[1], baked[1])  # ...the bake does not
