"""Water in Blender: RTFX's heightfield step plus normals against Blender's own
Dynamic Paint Waves on a grid of the same resolution, in the same run.

Dynamic Paint simulates a Waves canvas on a mesh's vertices as the frame advances
(its image-sequence format only runs as a background job); the canvas here is a
grid with one vertex per RTFX cell, a brush sphere sinks through it, and the time
is the frame change including the canvas step. RTFX is timed as the numpy step and
normals alone, and as the whole frame handler on a plane (step, normals and the two
float image writes). Replaces the open file with an empty one.
"""

import statistics
import time

import bpy
import numpy as np

from ...core import water as core

SIZES = (512, 1024)
QUICK_SIZES = (64,)
RAIN = 20.0  # drops per frame, so the field has real ripples
SPEED_NOTE = "{:.0f} Mcells/s"


def _median_per_frame(fn, frames, repeats):
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        fn(frames)
        times.append((time.perf_counter() - started) / frames)
    return statistics.median(times)


def _rtfx_core(n, frames, repeats):
    w = core.Water(n, n, k=0.25, half_life=30.0, edge="wrap", seed=0)
    for _ in range(10):
        w.rain(RAIN, size=n / 100, amount=-1.0).step()

    def run(count):
        for _ in range(count):
            w.step()
            core.normals(w.h, edge="wrap")

    return _median_per_frame(run, frames, repeats)


def _fresh():
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return bpy.context.scene


def _rtfx_handler(n, frames):
    from ... import water
    from ...water import ops, sim

    registered = hasattr(bpy.types.Object, "rtfx_water")
    if not registered:
        water.register()
    try:
        return _time_handler(n, frames, ops, sim)
    finally:
        if not registered:
            water.unregister()


def _time_handler(n, frames, ops, sim):
    scene = _fresh()
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.object
    s = plane.rtfx_water
    s.resolution, s.rain_rate, s.drop_size, s.cache_interval = n, RAIN, 0.01, 1000
    sim.clear()
    message = ops.add_water(plane, scene)
    if message:
        raise RuntimeError(message)
    started = time.perf_counter()
    for f in range(2, frames + 2):
        sim.update_object(plane, f)
    seconds = (time.perf_counter() - started) / frames
    ops.remove_water(plane)
    return seconds


def _toggle(obj, kind):
    with bpy.context.temp_override(object=obj, active_object=obj):
        bpy.ops.dpaint.type_toggle(type=kind)


def _dynamic_paint(n, frames, *, canvas=True):
    scene = _fresh()
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=n - 1, y_subdivisions=n - 1, size=2.0)
    grid = bpy.context.object
    if len(grid.data.vertices) != n * n:
        raise RuntimeError(f"grid has {len(grid.data.vertices)} vertices, expected {n * n}")
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.2, location=(0.0, 0.0, 0.5))
    ball = bpy.context.object
    ball.keyframe_insert("location", frame=1)
    ball.location.z = -0.5
    ball.keyframe_insert("location", frame=frames + 1)
    if canvas:
        mod = grid.modifiers.new("Waves", "DYNAMIC_PAINT")
        mod.ui_type = "CANVAS"
        _toggle(grid, "CANVAS")
        surface = mod.canvas_settings.canvas_surfaces[0]
        surface.surface_format = "VERTEX"
        surface.surface_type = "WAVE"
        surface.frame_start, surface.frame_end = 1, frames + 1
        brush = ball.modifiers.new("Brush", "DYNAMIC_PAINT")
        brush.ui_type = "BRUSH"
        _toggle(ball, "BRUSH")
    scene.frame_set(1)
    started = time.perf_counter()
    for f in range(2, frames + 2):
        scene.frame_set(f)
        grid.evaluated_get(bpy.context.evaluated_depsgraph_get())
    seconds = (time.perf_counter() - started) / frames
    if canvas:
        mesh = grid.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
        z = np.empty(len(mesh.vertices) * 3, np.float32)
        mesh.vertices.foreach_get("co", z)
        if not np.any(z[2::3]):
            raise RuntimeError("Dynamic Paint made no waves; the timing would be meaningless")
    return seconds


def _row(path, n, seconds, note):
    return dict(effect="water", path=path, seconds=seconds, size=f"{n}x{n}", error={}, note=note)


def run(quick=False):
    sizes = QUICK_SIZES if quick else SIZES
    rows = []
    for n in sizes:
        frames = 5 if quick else (20 if n <= 512 else 10)
        fast = _rtfx_core(n, frames, 3 if quick else 5)
        rows.append(_row("fast: step + normals", n, fast,
                         SPEED_NOTE.format(n * n / fast / 1e6)))
        handler = _rtfx_handler(n, frames)
        rows.append(_row("blender: RTFX frame handler", n, handler,
                         "step, rain, normals, height and normal image writes; "
                         + SPEED_NOTE.format(n * n / handler / 1e6)))
        paint = _dynamic_paint(n, frames)
        rows.append(_row("blender: Dynamic Paint Waves", n, paint,
                         f"vertex canvas, {frames} frames; {paint / fast:.1f}x the RTFX step + "
                         f"normals, {paint / handler:.1f}x the RTFX frame handler"))
        base = _dynamic_paint(n, frames, canvas=False)
        rows.append(_row("blender: same grid, no Dynamic Paint", n, base,
                         "frame change of the grid and sphere alone (overhead in the row above)"))
    _fresh()
    return rows
