"""Water on a Blender plane: adding and removing it, the per-frame simulation
(determinism however the frame is reached), colliders, the stability limit."""

import numpy as np
import pytest

pytestmark = [pytest.mark.blender]

GRID = 64
PLANE_SIZE = 2.0
CELL = PLANE_SIZE / GRID
BALL_RADIUS = 0.2
SPEED_TOLERANCE = 0.12  # relative; the discrete scheme's waves run a little off sqrt(k)


@pytest.fixture(scope="module")
def water(bpy):
    import addon.water as package
    from addon.water import ops, sim

    package.register()
    yield ops, sim
    package.unregister()


@pytest.fixture
def plane(bpy, empty_scene, water):
    ops, sim = water
    sim.clear()
    bpy.ops.mesh.primitive_plane_add(size=PLANE_SIZE)
    obj = bpy.context.object
    obj.rtfx_water.resolution = GRID
    return obj


def falling_ball(bpy, scene, plane, keys):
    """A UV sphere in a new collider collection, keyed (frame, z) at x=y=0."""
    bpy.ops.mesh.primitive_uv_sphere_add(radius=BALL_RADIUS, segments=24, ring_count=12)
    ball = bpy.context.object
    coll = bpy.data.collections.new("Colliders")
    scene.collection.children.link(coll)
    coll.objects.link(ball)
    for frame, z in keys:
        ball.location = (0.0, 0.0, z)
        ball.keyframe_insert("location", frame=frame)
    plane.rtfx_water.collider_collection = coll
    return ball


def height_pixels(obj):
    from addon.water import image

    return image.read_pixels(obj.rtfx_water.height_image)[..., 0].copy()


def test_add_creates_settings_image_material_and_remove_removes_them(bpy, plane):
    images, materials = len(bpy.data.images), len(bpy.data.materials)
    bpy.context.view_layer.objects.active = plane
    assert bpy.ops.rtfx.water_add() == {"FINISHED"}
    s = plane.rtfx_water
    assert s.enabled and plane.is_property_set("rtfx_water")
    assert tuple(s.height_image.size) == (GRID, GRID) and tuple(s.normal_image.size) == (GRID, GRID)
    assert s.height_image.is_float and s.normal_image.colorspace_settings.name == "Non-Color"
    assert plane.data.materials[0] == s.material
    group = s.material.node_tree.nodes["RTFX Water"]
    assert group.node_tree.name == "RTFX Water"
    assert len(bpy.data.images) == images + 2 and len(bpy.data.materials) == materials + 1

    assert bpy.ops.rtfx.water_remove() == {"FINISHED"}
    assert len(bpy.data.images) == images and len(bpy.data.materials) == materials
    assert not plane.is_property_set("rtfx_water") and not plane.rtfx_water.enabled
    assert len(plane.data.materials) == 0
    assert "RTFX Water" not in bpy.data.node_groups  # no other water plane uses it


def test_adding_twice_is_refused(bpy, plane, water):
    ops, _ = water
    assert ops.add_water(plane, bpy.context.scene) == ""
    assert "already" in ops.add_water(plane, bpy.context.scene)


def test_k_above_half_is_refused_with_a_message(bpy, plane, water):
    _, sim = water
    plane.rtfx_water.wave_speed = 0.6
    bpy.context.view_layer.objects.active = plane
    images = len(bpy.data.images)
    with pytest.raises(RuntimeError, match=r"1/2"):
        bpy.ops.rtfx.water_add()
    assert len(bpy.data.images) == images and not plane.rtfx_water.enabled
    # Raised after adding: the frame change keeps the old image and says why.
    plane.rtfx_water.wave_speed = 0.25
    bpy.ops.rtfx.water_add()
    plane.rtfx_water.wave_speed = 0.5000001
    bpy.context.scene.frame_set(5)
    assert "unstable" in sim.status(plane) and "0.5" in sim.status(plane)
    assert not np.any(height_pixels(plane))


def test_frame_40_is_bitwise_the_same_however_it_is_reached(bpy, plane, water):
    ops, sim = water
    scene = bpy.context.scene
    s = plane.rtfx_water
    s.rain_rate, s.cache_interval = 3.0, 7
    falling_ball(bpy, scene, plane, [(1, 0.5), (30, -0.5)])
    ops.add_water(plane, scene)

    for frame in range(1, 41):
        scene.frame_set(frame)
    played = height_pixels(plane)
    assert np.all(np.isfinite(played)) and np.abs(played).max() > 0.01

    sim.clear()
    scene.frame_set(40)
    jumped = height_pixels(plane)

    sim.clear()
    for frame in range(60, 39, -1):
        scene.frame_set(frame)
    scrubbed = height_pixels(plane)

    assert np.array_equal(played, jumped)
    assert np.array_equal(played, scrubbed)
    # A different seed really changes the field (the comparison can fail).
    s.seed = 1
    scene.frame_set(40)
    assert not np.array_equal(played, height_pixels(plane))


def test_a_crossing_ball_disturbs_only_its_footprint_then_rings_spread_at_sqrt_k(bpy, plane, water):
    ops, sim = water
    scene = bpy.context.scene
    s = plane.rtfx_water
    s.half_life = 1.0e6
    # Frame 1: just above the water; frame 2: its lowest 0.1 below the surface.
    falling_ball(bpy, scene, plane, [(1, BALL_RADIUS + 0.05), (2, BALL_RADIUS - 0.1), (3, BALL_RADIUS - 0.1)])
    ops.add_water(plane, scene)
    yy, xx = np.mgrid[0:GRID, 0:GRID]
    r = np.hypot(xx - (GRID - 1) / 2, yy - (GRID - 1) / 2)  # cells from the ball's axis

    scene.frame_set(1)
    assert not np.any(height_pixels(plane))
    scene.frame_set(2)
    first = height_pixels(plane)
    footprint = np.sqrt(BALL_RADIUS**2 - (BALL_RADIUS - 0.1) ** 2) / CELL  # cross-section radius
    touched = r[first != 0]
    assert touched.size > 50
    assert touched.max() <= footprint + 0.5
    assert first[r < footprint - 1].max() < 0  # pushed down under the ball

    for k in (0.1, 0.25):
        s.wave_speed = k
        fronts = []
        for frame in (11, 26):
            h = np.abs(sim.simulate(plane, frame).h)
            fronts.append(r[h > 0.05 * h.max()].max())
        speed = (fronts[1] - fronts[0]) / 15
        assert speed == pytest.approx(np.sqrt(k), rel=SPEED_TOLERANCE)


def test_thousand_frames_of_heavy_rain_stay_finite(bpy, plane, water):
    ops, sim = water
    s = plane.rtfx_water
    s.resolution, s.wave_speed, s.rain_rate, s.drop_size, s.drop_amount = 32, 0.5, 40.0, 0.05, 5.0
    s.cache_interval = 100
    ops.add_water(plane, bpy.context.scene)
    h = sim.simulate(plane, 1001).h
    assert np.all(np.isfinite(h))
    # Damped: the surface settles to a bounded chop instead of growing.
    assert 0.1 < np.abs(h).max() < 1000.0


def test_unregister_removes_the_handlers(bpy, water):
    import addon.water as package

    _, sim = water
    package.unregister()
    try:
        assert sim._on_frame_change not in bpy.app.handlers.frame_change_pre
        assert sim._on_load not in bpy.app.handlers.load_post
        assert not hasattr(bpy.types.Object, "rtfx_water")
    finally:
        package.register()
    assert sim._on_frame_change in bpy.app.handlers.frame_change_pre


def test_editing_a_collider_drops_the_cache_and_playing_keeps_it(bpy, plane, water):
    ops, sim = water
    scene = bpy.context.scene
    ball = falling_ball(bpy, scene, plane, [(1, 0.5), (20, -0.5)])
    ops.add_water(plane, scene)
    for frame in range(1, 30):
        scene.frame_set(frame)
    before = sim.simulate(plane, 29).h.copy()
    bpy.context.view_layer.update()
    assert plane.name in sim._CACHES  # frame changes and plain updates keep it
    ball.location = (0.5, 0.0, -0.5)
    ball.keyframe_insert("location", frame=20)
    bpy.context.view_layer.update()
    assert plane.name not in sim._CACHES
    assert not np.array_equal(before, sim.simulate(plane, 29).h)


class _Layout:
    """Stands in for a UILayout: records props and operators, checks the props exist."""

    def __init__(self, log):
        self.log = log

    def __getattr__(self, name):
        return lambda *a, **k: _Layout(self.log)

    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)

    def prop(self, data, name, **_):
        assert name in data.bl_rna.properties, name
        self.log.append(name)

    def operator(self, idname, **_):
        self.log.append(idname)

    def label(self, text="", **_):
        self.log.append(f"label:{text}")


def test_the_panel_draws_every_setting_and_operator(bpy, plane, water):
    from addon.water import panel, props

    ops, sim = water
    context = type("Context", (), {"object": plane})()
    log = []
    panel.RTFX_PT_water.draw(type("P", (), {"layout": _Layout(log)})(), context)
    assert log == ["rtfx.water_add"]
    ops.add_water(plane, bpy.context.scene)
    plane.rtfx_water.wave_speed = 0.7
    sim.update_object(plane, 3)
    log.clear()
    panel.RTFX_PT_water.draw(type("P", (), {"layout": _Layout(log)})(), context)
    settings = {n for n in props.RTFXWaterSettings.__annotations__}
    internal = {"enabled", "height_image", "normal_image", "material", "baked"}
    assert settings - internal <= set(log)
    for op in ("rtfx.water_bake", "rtfx.water_export", "rtfx.water_remove"):
        assert op in log
    shown = " ".join(entry for entry in log if entry.startswith("label:"))
    assert "above 1/2" in shown  # the refusal is shown where the artist looks


def test_the_plane_properties_are_the_settings_rows(bpy, plane, water):
    # Names, labels, defaults, hard ranges and slider tops come from the rows; the
    # simulation reads the checked values back; the panel draws the rows in order.
    from addon.core import water as core
    from addon.water import panel

    _, sim = water
    rna = plane.rtfx_water.bl_rna.properties
    for p in core.SETTINGS.params:
        prop = rna[p.name]
        assert prop.name == p.label and prop.description == p.describe(), p.name
        if p.kind == "enum":
            assert [i.identifier for i in prop.enum_items] == list(p.choices)
            assert prop.default == p.default
            continue
        assert prop.default == pytest.approx(p.default, rel=1e-7), p.name
        assert (prop.hard_min, prop.hard_max) == pytest.approx((p.min, p.max), rel=1e-7), p.name
        top = p.max if p.soft_max is None else p.soft_max
        assert prop.soft_max == pytest.approx(top, rel=1e-7), p.name
    assert rna["wave_speed"].soft_max == core.K_LIMIT < rna["wave_speed"].hard_max
    plane.rtfx_water.drop_size = 0.3
    assert sim.settings(plane) == core.SETTINGS.settings({"resolution": GRID, "drop_size": 0.3})
    log = []
    plane.rtfx_water.enabled = True
    context = type("Context", (), {"object": plane})()
    panel.RTFX_PT_water.draw(type("P", (), {"layout": _Layout(log)})(), context)
    rows = [name for name in log if name in rna and name != "collider_collection"]
    assert rows[: len(core.SETTINGS.params)] == [p.name for p in core.SETTINGS.params]


def test_only_simulation_settings_change_the_cache_signature(bpy, plane, water):
    # Normal Strength shapes the images only: the signature leaves it out, so an
    # animated Normal Strength does not re-simulate from the start frame every
    # frame; every other row is in it.
    from addon.core import water as core

    _, sim = water
    s = plane.rtfx_water

    def signature():
        return sim._signature(plane, s)

    before = signature()
    s.normal_strength = 4.0
    assert signature() == before
    for p in core.SETTINGS.params:
        if p.name in core.IMAGE_SETTINGS:
            continue
        old = getattr(s, p.name)
        setattr(s, p.name, p.choices[1] if p.choices else (p.max if old != p.max else p.min))
        assert signature() != before, p.name
        setattr(s, p.name, old)
    assert signature() == before


def test_cells_stay_square_on_a_stretched_plane(bpy, plane, water):
    ops, _ = water
    plane.scale = (2.0, 1.0, 1.0)
    bpy.context.view_layer.update()
    ops.add_water(plane, bpy.context.scene)
    assert tuple(plane.rtfx_water.height_image.size) == (GRID, GRID // 2)  # (width, height)


def test_the_cache_keeps_a_bounded_number_of_states_and_stays_exact(bpy, plane, water):
    ops, sim = water
    scene = bpy.context.scene
    s = plane.rtfx_water
    s.rain_rate, s.cache_interval = 3.0, 1
    ops.add_water(plane, scene)
    limit = sim.keyframe_limit(GRID, GRID)
    assert limit == sim.KEYFRAMES  # a 64x64 grid is far below the byte budget

    scene.frame_set(20 * limit)  # jump ahead: a state stored every frame on the way
    cache = sim.cache(plane)
    assert len(cache.keyframes) == limit + 1  # the flat start and the newest states
    steps = 20 * limit - s.start_frame
    assert sorted(cache.keyframes)[1:] == list(range(steps - limit + 1, steps + 1))
    late = height_pixels(plane)
    # Back before every kept state: replayed from the flat start, bitwise the same.
    scene.frame_set(limit)
    early = height_pixels(plane)
    assert len(cache.keyframes) == limit + 1
    scene.frame_set(20 * limit)
    assert np.array_equal(late, height_pixels(plane))

    sim.clear()
    scene.frame_set(limit)
    assert np.array_equal(early, height_pixels(plane))
    assert not np.array_equal(early, late)


def test_large_grids_keep_fewer_states_within_the_byte_budget(water):
    _, sim = water
    for rows, cols in ((64, 64), (2048, 2048), (8192, 8192), (1, 1)):
        limit = sim.keyframe_limit(rows, cols)
        assert 2 <= limit <= sim.KEYFRAMES
        assert limit == 2 or limit * rows * cols * 8 <= sim.KEYFRAME_BYTES
    assert sim.keyframe_limit(2048, 2048) == 8  # 32 MiB a state, 256 MiB in all
