"""Ground truth for depth of field: small Cycles scenes rendered twice with the same
samples and seed, once through a pinhole (image + Z, what RTFX and Blender's Defocus
get) and once through the camera's own thin lens (what they should give).

``render_truth(folder, name)`` renders scene ``name`` of :data:`SCENES` unless
``folder`` already holds it for the same settings (``NAME.json`` beside
``NAME_pinhole.exr`` and ``NAME_lens.exr``), so the slow renders are made once and
reused by every later comparison. Needs bpy; Cycles on the CPU.

Every scene: 50 mm lens on a 36 mm sensor, horizontal fit, camera at 0.6 m looking
along +Y, tilted 8 degrees down; a sun; objects with checker textures (detail that a
Gaussian blurs differently from a disc) and small emissive spheres (the highlights
whose bokeh matters).
"""

import json
import math
import os

#: Size and samples of the truth renders (small: the CPUs are shared). A scene may ask
#: for more samples (``pinhole_samples``, ``lens_samples``).
WIDTH, HEIGHT = 640, 360
PINHOLE_SAMPLES, LENS_SAMPLES = 32, 128

#: name -> camera (mm, f-number, m, blades, degrees, ratio), the scene's builder name
#: and what the scene tests.
SCENES = {
    "lights": dict(f_stop=0.5, focus=5.0, build="_lights", pinhole_samples=64,
                   lens_samples=512,
                   doc="small bright lights at 2.5-40 m, checkered cubes, ground"),
    "occluder": dict(f_stop=0.8, focus=4.0, build="_occluder",
                     doc="near posts at 1 m over an in-focus board at 4 m, far wall"),
    "close": dict(f_stop=2.8, focus=0.5, build="_close",
                  doc="close focus: 0.5 m at 50 mm, lights and cubes behind"),
    "sky": dict(f_stop=1.0, focus=2.0, build="_sky",
                doc="objects at 1.5-3 m against a checkered sky at Blender's 1e10 depth"),
    "blades": dict(f_stop=0.5, focus=5.0, blades=6, rotation=15.0, build="_points",
                   doc="point-like lights (a quarter of the lights scene's size) through "
                   "six blades rotated 15 degrees"),
    "anamorphic": dict(f_stop=0.5, focus=5.0, ratio=2.0, build="_points",
                       doc="point-like lights through an anamorphic aperture, ratio 2"),
}

#: The 1920x1080 frame used for timing only (pinhole render, no lens truth).
TIMING = dict(name="lights", width=1920, height=1080, samples=2)


def lens(name):
    """The camera of scene ``name`` with every default filled in."""
    s = SCENES[name]
    return dict(focal_length=50.0, sensor_width=36.0, f_stop=s["f_stop"],
                focus_distance=s["focus"], blades=s.get("blades", 0),
                rotation=s.get("rotation", 0.0), ratio=s.get("ratio", 1.0))


def _material(color, scale=6.0, emit=0.0):
    import bpy

    from ... import compat

    m = bpy.data.materials.new("m")
    tree = compat.shader_tree(m)
    bsdf = tree.nodes["Principled BSDF"]
    if emit:
        bsdf.inputs["Emission Color"].default_value = (*color, 1)
        bsdf.inputs["Emission Strength"].default_value = emit
        bsdf.inputs["Base Color"].default_value = (0, 0, 0, 1)
        return m
    checker = tree.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = scale
    checker.inputs["Color1"].default_value = (*color, 1)
    checker.inputs["Color2"].default_value = (*(0.15 * c for c in color), 1)
    tree.links.new(checker.outputs["Color"], bsdf.inputs["Base Color"])
    return m


def _add(kind, location, size, mat, **kw):
    import bpy

    op = {"plane": bpy.ops.mesh.primitive_plane_add, "cube": bpy.ops.mesh.primitive_cube_add,
          "sphere": bpy.ops.mesh.primitive_uv_sphere_add}[kind]
    if kind == "sphere":
        kw = dict(segments=16, ring_count=8, **kw)
    op(location=location, **kw)
    ob = bpy.context.active_object
    ob.scale = size if isinstance(size, tuple) else (size, size, size)
    ob.data.materials.append(mat)
    return ob


def _lights_at(points, strength=25.0, size=1.0):
    glow = _material((1.0, 0.85, 0.6), emit=strength)
    for x, y, z in points:
        _add("sphere", (x, y, z), size * (0.02 * y**0.7 + 0.01), glow)


def _ground():
    _add("plane", (0, 50, 0), 100, _material((0.8, 0.7, 0.5), 400))


def _lights(size=1.0, strength=25.0):
    _ground()
    for loc, size, color in (((-0.35, 2, 0.25), 0.12, (0.9, 0.2, 0.2)),
                             ((0.25, 5, 0.4), 0.3, (0.2, 0.8, 0.3)),
                             ((1.8, 12, 0.8), 0.8, (0.3, 0.4, 0.9)),
                             ((-4, 30, 2), 2.0, (0.9, 0.8, 0.2))):
        _add("cube", loc, size, _material(color))
    _lights_at(((-0.6, 3, 0.5), (0.9, 4, 0.3), (-1.5, 8, 1), (3, 15, 2), (-6, 25, 3.5),
                (8, 40, 5), (-0.1, 6, 0.9), (0.5, 2.5, 0.6)), strength, size)


def _points():
    """The lights scene with lights a quarter the size (and 8 times the radiance):
    their blur discs are several times their own size, so the aperture's shape
    shows."""
    _lights(size=0.25, strength=200.0)


def _occluder():
    _ground()
    _add("cube", (0.0, 4.0, 0.6), (0.5, 0.05, 0.5), _material((0.9, 0.9, 0.9), 8))
    _add("cube", (0.0, 20.0, 3.0), (12.0, 0.1, 4.0), _material((0.3, 0.5, 0.8), 30))
    post = _material((0.6, 0.3, 0.1), 20)
    for x in (-0.16, 0.05, 0.2):
        _add("cube", (x, 1.0, 0.6), (0.012, 0.012, 0.6), post)
    _lights_at(((-1.5, 19.5, 1.5), (1.0, 19.5, 2.2), (2.5, 19.5, 0.8), (-0.4, 3.9, 1.2),
                (0.3, 1.1, 0.68)))


def _close():
    _ground()
    _add("cube", (0.0, 0.5, 0.58), 0.025, _material((0.9, 0.9, 0.3), 10))
    _add("cube", (-0.05, 0.35, 0.59), 0.01, _material((0.9, 0.3, 0.3), 6))
    _add("cube", (0.12, 1.5, 0.6), 0.15, _material((0.3, 0.8, 0.4), 6))
    _add("cube", (-0.7, 4.0, 0.8), 0.5, _material((0.3, 0.4, 0.9), 6))
    _lights_at(((0.04, 0.8, 0.62), (-0.2, 2.0, 0.7), (0.4, 3.0, 0.9), (-0.5, 6.0, 1.0),
                (1.2, 10.0, 1.6)), strength=15.0)


def _sky(scene):
    import bpy

    from ... import compat

    tree = compat.shader_tree(scene.world)
    coords = tree.nodes.new("ShaderNodeTexCoord")
    checker = tree.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = 12.0
    checker.inputs["Color1"].default_value = (0.35, 0.5, 0.9, 1)
    checker.inputs["Color2"].default_value = (1.5, 1.4, 1.2, 1)
    tree.links.new(coords.outputs["Generated"], checker.inputs["Vector"])
    tree.links.new(checker.outputs["Color"], tree.nodes["Background"].inputs[0])
    _add("cube", (0.0, 2.0, 0.55), 0.15, _material((0.9, 0.9, 0.9), 8))
    _add("cube", (-0.45, 1.5, 0.45), 0.08, _material((0.9, 0.3, 0.2), 6))
    _add("sphere", (0.5, 3.0, 0.7), 0.25, _material((0.3, 0.8, 0.4), 10))
    _lights_at(((0.2, 2.2, 0.8), (-0.3, 2.6, 0.75)))
    del bpy


def build(name, width=WIDTH, height=HEIGHT):
    """Start an empty Blender file holding scene ``name`` of :data:`SCENES`; returns
    the scene (its camera's depth of field off: the pinhole)."""
    import bpy

    from ... import compat

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.use_denoising, scene.cycles.seed = "CPU", False, 0
    scene.cycles.max_bounces, scene.cycles.use_adaptive_sampling = 2, False
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.world = bpy.data.worlds.new("sky")
    compat.shader_tree(scene.world).nodes["Background"].inputs[0].default_value = (
        0.35, 0.5, 0.9, 1)
    cam_lens = lens(name)
    cam = bpy.data.cameras.new("lens")
    cam.lens, cam.sensor_width = cam_lens["focal_length"], cam_lens["sensor_width"]
    cam.sensor_fit = "HORIZONTAL"
    cam.dof.use_dof = False
    cam.dof.focus_distance, cam.dof.aperture_fstop = cam_lens["focus_distance"], \
        cam_lens["f_stop"]
    cam.dof.aperture_blades = cam_lens["blades"]
    cam.dof.aperture_rotation = math.radians(cam_lens["rotation"])
    cam.dof.aperture_ratio = cam_lens["ratio"]
    scene.camera = bpy.data.objects.new("lens", cam)
    scene.collection.objects.link(scene.camera)
    scene.camera.location, scene.camera.rotation_euler = (0, 0, 0.6), (1.431, 0, 0)
    builder = globals()[SCENES[name]["build"]]
    builder(scene) if builder is _sky else builder()
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy, sun.rotation_euler = 3.0, (0.7, 0.35, 0.52)
    scene.collection.objects.link(sun)
    return scene


def _settings(name, width, height, pinhole, samples):
    import bpy

    return dict(scene=name, width=width, height=height, pinhole_samples=pinhole,
                lens_samples=samples, camera=lens(name), blender=bpy.app.version_string)


def render_truth(folder, name, *, width=WIDTH, height=HEIGHT, pinhole_samples=None,
                 lens_samples=None, log=print):
    """Paths ``(pinhole_exr, lens_exr or None)`` of scene ``name`` in ``folder``,
    rendering what is missing (samples None: the scene's own or :data:`PINHOLE_SAMPLES`
    and :data:`LENS_SAMPLES`; ``lens_samples`` 0: the pinhole only). The pinhole EXR is
    multilayer (Combined + Depth); the lens EXR holds the thin-lens Combined."""
    if pinhole_samples is None:
        pinhole_samples = SCENES[name].get("pinhole_samples", PINHOLE_SAMPLES)
    if lens_samples is None:
        lens_samples = SCENES[name].get("lens_samples", LENS_SAMPLES)
    import shutil

    from ...passes.render import render_frame
    from ...util.atomic import write_text

    os.makedirs(folder, exist_ok=True)
    tag = f"{name}_{width}x{height}"
    meta_path = os.path.join(folder, tag + ".json")
    pin_path = os.path.join(folder, tag + "_pinhole.exr")
    lens_path = os.path.join(folder, tag + "_lens.exr") if lens_samples else None
    want = None
    if os.path.isfile(meta_path):
        with open(meta_path) as f:
            want = json.load(f)
    scene = build(name, width, height)
    settings = _settings(name, width, height, pinhole_samples, lens_samples)
    done = want == settings and os.path.isfile(pin_path) and (
        lens_path is None or os.path.isfile(lens_path))
    if done:
        return pin_path, lens_path
    work = os.path.join(folder, tag + ".tmp")
    os.makedirs(work, exist_ok=True)
    scene.cycles.samples = pinhole_samples
    _, pin_exr, t_pin = render_frame(scene, scene.frame_current, ["image", "depth"], work)
    log(f"truth {tag}: pinhole {pinhole_samples} samples in {t_pin:.0f} s")
    if lens_path:
        scene.camera.data.dof.use_dof = True
        scene.cycles.samples = lens_samples
        lens_dir = os.path.join(work, "lens")
        os.makedirs(lens_dir, exist_ok=True)
        _, lens_exr, t_lens = render_frame(scene, scene.frame_current, ["image"], lens_dir)
        log(f"truth {tag}: thin lens {lens_samples} samples in {t_lens:.0f} s")
        os.replace(lens_exr, lens_path)
    os.replace(pin_exr, pin_path)
    shutil.rmtree(work, ignore_errors=True)
    write_text(meta_path, json.dumps(settings, indent=1, sort_keys=True) + "\n")
    return pin_path, lens_path


def render_all(folder, *, quick=False, log=print):
    """Render (or find) every scene of :data:`SCENES` and the timing frame. Returns
    ``{name: (pinhole_exr, lens_exr)}`` with the timing frame under ``"timing"``."""
    size = dict(width=160, height=90, pinhole_samples=8, lens_samples=32) if quick else {}
    out = {name: render_truth(folder, name, log=log, **size) for name in SCENES}
    if not quick:
        out["timing"] = render_truth(folder, TIMING["name"], width=TIMING["width"],
                                     height=TIMING["height"],
                                     pinhole_samples=TIMING["samples"], lens_samples=0,
                                     log=log)
    return out
