"""The water pool example: falling balls make rings where they enter the water and
nowhere else; a saved file re-simulates the same field when reopened; Cycles
renders the simulated normals."""

import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.blender]

EXAMPLES = Path(__file__).resolve().parents[2] / "example_blends"
FIRST_SPLASH = 16  # ball 0 (released on frame 4) reaches the water on frame ~17.7
SPREAD_CELLS = 4  # rings grow by sqrt(k) = 0.5 cell per frame, for a few frames


@pytest.fixture(scope="module")
def pool_module(bpy):
    sys.path.insert(0, str(EXAMPLES))
    import make_water_pool

    yield make_water_pool
    from addon import water

    if hasattr(bpy.types.Object, "rtfx_water"):
        water.unregister()


@pytest.fixture
def pool(bpy, pool_module):
    from addon.water import sim

    sim.clear()
    scene = pool_module.build_water_pool()
    return scene, bpy.data.objects["Water"]


def test_rings_start_where_the_first_ball_enters(bpy, pool, pool_module):
    from addon.water import sim

    scene, water = pool
    m = pool_module
    grid = m.GRID
    assert not np.any(sim.simulate(water, FIRST_SPLASH).h)
    h = sim.simulate(water, FIRST_SPLASH + 4).h
    _, x, y, radius, _ = m.BALLS[0]
    cell = m.POOL / grid
    cols = (x + m.POOL / 2) / cell - 0.5
    rows = (y + m.POOL / 2) / cell - 0.5
    yy, xx = np.mgrid[0:grid, 0:grid]
    distance = np.hypot(xx - cols, yy - rows)
    touched = distance[h != 0]
    assert touched.size > 100
    assert touched.max() <= radius / cell + SPREAD_CELLS + 1
    assert np.all(np.isfinite(sim.simulate(water, m.FRAMES[1]).h))


def test_reopened_file_resimulates_the_same_field(bpy, pool, tmp_path):
    from addon.water import image

    scene, water = pool
    frame = 52
    scene.frame_set(frame)
    before = image.read_pixels(water.rtfx_water.height_image).copy()
    assert np.abs(before).max() > 0.01
    path = tmp_path / "pool.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    water = bpy.data.objects["Water"]
    assert bpy.context.scene.frame_current == frame
    after = image.read_pixels(water.rtfx_water.height_image)
    assert np.array_equal(before, after)


@pytest.mark.slow
def test_cycles_renders_the_simulated_normals(bpy, pool, tmp_path):
    from addon.water import image

    scene, water = pool
    r = scene.render
    r.resolution_x, r.resolution_y, scene.cycles.samples = 32, 18, 1

    def render(name):
        r.filepath = str(tmp_path / f"{name}.exr")
        r.image_settings.file_format = "OPEN_EXR"
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(r.filepath)
        try:
            return image.read_pixels(img).copy()
        finally:
            bpy.data.images.remove(img)

    scene.frame_set(52)
    rippled = render("rippled")
    water.rtfx_water.normal_strength = 0.0  # same frame, flat normals
    scene.frame_set(52)
    flat = render("flat")
    water.rtfx_water.normal_strength = 3.0
    scene.frame_set(52)
    again = render("again")
    changed = np.abs(rippled - flat).max(axis=-1) > 0.02
    assert changed.sum() >= 5  # the rings' pixels, out of 576
    assert np.array_equal(rippled, again)  # Cycles' seed is fixed: same frame, same image


def test_the_shipped_pool_keeps_the_settings_it_was_saved_with(bpy, pool_module):
    # The .blend was saved by Blender 4.5 before the water properties were generated
    # from the settings rows: same names, so every value reads back as the
    # generator set it, and the rest are the rows' defaults.
    from addon.core import water as core
    from addon.water import sim

    m = pool_module
    bpy.ops.wm.open_mainfile(filepath=str(EXAMPLES / "water_pool.blend"), load_ui=False)
    water = bpy.data.objects["Water"]
    assert water.rtfx_water.enabled and water.rtfx_water.collider_collection is not None
    assert sim.settings(water) == core.SETTINGS.settings(
        {"resolution": m.GRID, "edge": "CLOSED", "half_life": 60.0, "collider_strength": 1.0,
         "normal_strength": 3.0})
