"""Depth of field: the fast path (blend of Kawase blur levels) against the exact
disc scatter, on a synthetic scene with a depth ramp, an in-focus foreground, HDR
highlights and Blender's 1e10 background.

Error is PSNR after the ``x / (1 + x)`` tone map (HDR highlights would otherwise
dominate) and the largest absolute difference of tone-mapped values.
"""

import os
import time

import numpy as np

from ..core import dof
from .measure import max_abs, psnr, timed

#: Camera of the benchmark scene: a fast lens focused at 5 m, blur capped at 1/60 of
#: the frame width (32 px radius at 1920 wide).
SETTINGS = {
    "focal_length": 50.0,
    "sensor_width": 36.0,
    "f_stop": 1.0,
    "focus_distance": 5.0,
    "max_blur": 1.0 / 60.0,
}


def scene(height, width):
    """``(image, depth)`` of the synthetic scene, defined in frame-relative coordinates so
    that every resolution renders the same picture: a ground plane whose depth runs from
    1.5 m (bottom) to 60 m (horizon), sky at Blender's 1e10 above it, a pattern of stripes
    and dots with HDR highlights (up to 20), and an in-focus board at 5 m."""
    y = (np.arange(height, dtype=np.float32) + 0.5) / max(height, 1)
    x = (np.arange(width, dtype=np.float32) + 0.5) / max(width, 1)
    yy, xx = np.meshgrid(y, x, indexing="ij")
    horizon = 0.3
    below = np.clip((yy - horizon) / (1.0 - horizon), 1e-6, 1.0)
    depth = np.where(yy > horizon, np.minimum(1.5 / below, 60.0), 1e10).astype(np.float32)
    board = (np.abs(xx - 0.3) < 0.08) & (np.abs(yy - 0.55) < 0.2)
    depth[board] = 5.0
    stripes = 0.5 + 0.5 * np.sin(2 * np.pi * (xx * 24.0 + yy * 7.0))
    checks = ((np.floor(xx * 40.0) + np.floor(yy * 40.0 * height / max(width, 1))) % 2)
    base = np.stack([0.2 + 0.6 * stripes, 0.1 + 0.5 * checks, 0.3 + 0.3 * (1 - stripes)], -1)
    sky = np.stack([0.3 + 0.4 * yy, 0.5 + 0.3 * yy, 0.9 + 0 * yy], -1)
    image = np.where((yy > horizon)[..., None], base, sky).astype(np.float32)
    dots = (np.hypot((xx * 12.0) % 1.0 - 0.5, (yy * 12.0 * height / max(width, 1)) % 1.0 - 0.5)
            < 0.08)
    image[dots] = np.float32([20.0, 16.0, 10.0])
    image[board] = np.where(checks[board, None] > 0, 0.9, 0.05).astype(np.float32)
    return image, depth


def run(quick=False):
    h, w = (135, 240) if quick else (1080, 1920)
    image, depth = scene(h, w)
    passes = {"depth": depth}
    size = f"{w}x{h}"
    t_fast, fast = timed(lambda: dof.apply(image, passes, **SETTINGS), 3 if quick else 7)
    t_ref, ref = timed(lambda: dof.reference(image, passes, **SETTINGS), 1)
    t_near, _ = timed(lambda: dof.apply(image, passes, near_blur=1.0, **SETTINGS), 3)
    limit = SETTINGS["max_blur"] * w
    levels = dof.levels_needed(limit)
    err = {"psnr_db": psnr(fast, ref), "max_abs": max_abs(fast, ref)}
    none = {"psnr_db": psnr(image, ref), "max_abs": max_abs(image, ref)}
    camera = f"50 mm f/1 focus 5 m, max blur {limit:.0f} px radius"
    lens = dict(focal_length_mm=50.0, sensor_width_mm=36.0, image_width=w, image_height=h,
                f_stop=SETTINGS["f_stop"], focus_distance_m=SETTINGS["focus_distance"])
    tables = []
    for kind, label in (("w", "w-linear (the talk's)"), ("z", "z-linear (1/z)")):
        t0 = time.perf_counter()
        e = dof.table_error(kind, near_m=0.5, far_m=1000.0, **lens)
        tables.append({"effect": "dof", "path": f"256-entry table, {label}",
                       "seconds": time.perf_counter() - t0, "size": size,
                       "error": {"max_px": e["max_px"], "far_max_px": e["far_max_px"]},
                       "note": "CoC diameter error against the exact thin lens, 0.5-1000 m"})
    return [
        {"effect": "dof", "path": "fast", "seconds": t_fast, "size": size, "error": err,
         "note": f"{levels} levels; {camera}; {t_ref / t_fast:.0f}x faster than reference"},
        {"effect": "dof", "path": "fast + near blur", "seconds": t_near, "size": size,
         "error": {}, "note": "near-field spread on (beyond the talk)"},
        {"effect": "dof", "path": "reference", "seconds": t_ref, "size": size, "error": {},
         "note": "disc scatter-as-gather of the exact CoC"},
        {"effect": "dof", "path": "none (sharp frame)", "seconds": 0.0, "size": size,
         "error": none, "note": "doing nothing, for scale"},
        *tables,
    ]


# --- against a real thin lens (needs bpy; not part of run(): two Cycles renders) -------

#: Camera of the thin-lens comparison: 50 mm on a 36 mm sensor, f/0.5, focus 5 m.
LENS = {"focal_length": 50.0, "sensor_width": 36.0, "f_stop": 0.5, "focus_distance": 5.0}


def _lens_scene(scene, width, height):
    """Checkered ground from 1.7 m to the horizon, four checkered cubes at 2, 5, 12 and
    30 m, eight emissive spheres (strength 25, the highlights whose bokeh matters), sky."""
    import bpy

    from .. import compat

    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.use_denoising, scene.cycles.seed = "CPU", False, 0
    scene.cycles.max_bounces, scene.cycles.use_adaptive_sampling = 2, False
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.world = bpy.data.worlds.new("sky")
    compat.shader_tree(scene.world).nodes["Background"].inputs[0].default_value = (0.35, 0.5, 0.9, 1)
    cam = bpy.data.cameras.new("lens")
    cam.lens, cam.sensor_width, cam.sensor_fit = LENS["focal_length"], LENS["sensor_width"], \
        "HORIZONTAL"
    cam.dof.focus_distance, cam.dof.aperture_fstop = LENS["focus_distance"], LENS["f_stop"]
    scene.camera = bpy.data.objects.new("lens", cam)
    scene.collection.objects.link(scene.camera)
    scene.camera.location, scene.camera.rotation_euler = (0, 0, 0.6), (1.431, 0, 0)

    def material(color, scale=6.0, emit=0.0):
        m = bpy.data.materials.new("m")
        bsdf = compat.shader_tree(m).nodes["Principled BSDF"]
        if emit:
            bsdf.inputs["Emission Color"].default_value = (*color, 1)
            bsdf.inputs["Emission Strength"].default_value = emit
            bsdf.inputs["Base Color"].default_value = (0, 0, 0, 1)
            return m
        checker = m.node_tree.nodes.new("ShaderNodeTexChecker")
        checker.inputs["Scale"].default_value = scale
        checker.inputs["Color1"].default_value = (*color, 1)
        checker.inputs["Color2"].default_value = (*(0.15 * c for c in color), 1)
        m.node_tree.links.new(checker.outputs["Color"], bsdf.inputs["Base Color"])
        return m

    def add(op, location, size, mat, **kw):
        op(location=location, **kw)
        ob = bpy.context.active_object
        ob.scale = (size, size, size)
        ob.data.materials.append(mat)

    add(bpy.ops.mesh.primitive_plane_add, (0, 50, 0), 100, material((0.8, 0.7, 0.5), 400))
    for loc, size, color in (((-0.35, 2, 0.25), 0.12, (0.9, 0.2, 0.2)),
                             ((0.25, 5, 0.4), 0.3, (0.2, 0.8, 0.3)),
                             ((1.8, 12, 0.8), 0.8, (0.3, 0.4, 0.9)),
                             ((-4, 30, 2), 2.0, (0.9, 0.8, 0.2))):
        add(bpy.ops.mesh.primitive_cube_add, loc, size, material(color))
    glow = material((1.0, 0.85, 0.6), emit=25.0)
    for x, y, z in ((-0.6, 3, 0.5), (0.9, 4, 0.3), (-1.5, 8, 1), (3, 15, 2), (-6, 25, 3.5),
                    (8, 40, 5), (-0.1, 6, 0.9), (0.5, 2.5, 0.6)):
        add(bpy.ops.mesh.primitive_uv_sphere_add, (x, y, z), 0.02 * y**0.7 + 0.01, glow,
            segments=16, ring_count=8)
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy, sun.rotation_euler = 3.0, (0.7, 0.35, 0.52)
    scene.collection.objects.link(sun)
    return scene.camera


def _composite(scene, exr_path, size, folder, add_node):
    """Composite the pinhole EXR (image and Z) through the node ``add_node(tree, temp)
    -> (node, depth input name)`` makes; returns ``(pixels, seconds)``, the seconds
    including the EXR's load."""
    import bpy

    from .. import compat
    from ..passes.read import load_pixels

    temp = bpy.data.scenes.new(".rtfx-defocus")
    image = bpy.data.images.load(exr_path, check_existing=False)
    try:
        temp.camera = scene.camera
        temp.render.resolution_x, temp.render.resolution_y = size
        temp.render.resolution_percentage = 100
        compat.set_exr(temp.render.image_settings, multilayer=False)
        tree = compat.compositor_tree(temp)
        source = tree.nodes.new("CompositorNodeImage")
        source.image = image
        source.layer = bpy.context.view_layer.name
        node, depth_input = add_node(tree, temp)
        tree.links.new(compat.find_socket(source.outputs, "Combined"), node.inputs["Image"])
        tree.links.new(compat.find_socket(source.outputs, "Depth"), node.inputs[depth_input])
        tree.links.new(node.outputs["Image"], compat.output_socket(tree))
        temp.render.filepath = os.path.join(folder, "defocus.exr")
        started = time.perf_counter()
        bpy.ops.render.render(write_still=True, scene=temp.name)
        return load_pixels(temp.render.filepath), time.perf_counter() - started
    finally:
        bpy.data.scenes.remove(temp)
        bpy.data.images.remove(image)


def _defocus_node(blur_max):
    """Blender's Defocus node: Z buffer, the scene camera, the ``LENS`` f-stop."""
    def add(tree, temp):
        node = tree.nodes.new("CompositorNodeDefocus")
        node.use_zbuffer, node.f_stop, node.blur_max, node.scene = True, LENS["f_stop"], \
            blur_max, temp
        return node, "Z"
    return add


def _group_node(width, blur_max):
    """The RTFX Z Defocus group with the ``LENS`` camera and horizontal sensor fit."""
    def add(tree, temp):
        from .. import api, compat

        group = api.ensure_node_group("RTFX Z Defocus", width=width, max_blur=blur_max / width)
        node = tree.nodes.new(compat.group_node_type(compat.COMPOSITOR))
        node.node_tree = group
        values = {"Focal Length": LENS["focal_length"], "Sensor Width": LENS["sensor_width"],
                  "Sensor Fit": 1, "F-Stop": LENS["f_stop"],
                  "Focus Distance": LENS["focus_distance"], "Max Blur": blur_max / width}
        for name, value in values.items():
            node.inputs[name].default_value = value
        return node, "Depth"
    return add


def thin_lens_rows(folder, *, width=640, height=360, pinhole_samples=32, lens_samples=256,
                   blur_max_px=32):
    """The pinhole frame and its Z pass through RTFX and through Blender's Defocus,
    against the same frame rendered by Cycles with a real thin lens (same seed),
    PSNR after the tone map. Starts a new empty Blender file; renders into ``folder``.
    Measured here at 640x360 (32 and 256 samples, bpy 5.0.1): nothing 22.4 dB, Defocus
    31.0 dB in 1.6-2.3 s, the RTFX Z Defocus group 32.1 dB in 0.15 s (both with the
    EXR's load), RTFX fast 32.1 dB in 0.025-0.04 s (32.8 with near blur 0.5), reference
    35.6 dB."""
    import bpy

    from ..passes.render import render_frame

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    camera = _lens_scene(scene, width, height)
    size = f"{width}x{height}"
    os.makedirs(os.path.join(folder, "lens"), exist_ok=True)
    scene.cycles.samples = pinhole_samples
    pin, pin_exr, _ = render_frame(scene, scene.frame_current, ["image", "depth"], folder)
    camera.data.dof.use_dof, scene.cycles.samples = True, lens_samples
    lens = render_frame(scene, scene.frame_current, ["image"], os.path.join(folder, "lens"))[0]
    truth, image, depth = lens["image"][..., :3], pin["image"][..., :3], pin["depth"]
    defocused, t_defocus = _composite(scene, pin_exr, (width, height), folder,
                                      _defocus_node(blur_max_px))
    grouped, t_group = _composite(scene, pin_exr, (width, height), folder,
                                  _group_node(width, blur_max_px))
    settings = dict(LENS, max_blur=blur_max_px / width)
    rows = [{"effect": "dof", "path": "none (pinhole)", "seconds": 0.0, "size": size,
             "error": {"psnr_db": psnr(image, truth)}, "note": "against Cycles thin lens"},
            {"effect": "dof", "path": f"blender: Defocus max blur {blur_max_px}",
             "seconds": t_defocus, "size": size,
             "error": {"psnr_db": psnr(defocused[..., :3], truth)},
             "note": "compositor on the pinhole EXR, including its load"},
            {"effect": "dof", "path": "RTFX Z Defocus node group", "seconds": t_group,
             "size": size, "error": {"psnr_db": psnr(grouped[..., :3], truth)},
             "note": "compositor on the pinhole EXR, including its load"}]
    for path, near in (("fast", 0.0), ("fast + near blur 0.5", 0.5)):
        t, out = timed(lambda n=near: dof.apply(image, {"depth": depth}, near_blur=n,
                                                 sensor_fit="HORIZONTAL", **settings), 3)
        rows.append({"effect": "dof", "path": path, "seconds": t, "size": size,
                     "error": {"psnr_db": psnr(out, truth)}, "note": "against Cycles thin lens"})
    t, out = timed(lambda: dof.reference(image, {"depth": depth}, sensor_fit="HORIZONTAL",
                                          **settings), 1)
    rows.append({"effect": "dof", "path": "reference", "seconds": t, "size": size,
                 "error": {"psnr_db": psnr(out, truth)}, "note": "against Cycles thin lens"})
    return rows
