"""Write the example scenes into example_blends/ (run with the pip bpy module)::

    .venv/blender-4.5/bin/python example_blends/make_scenes.py [--output-dir DIR]
        [--render PNG [--resolution 640x360] [--samples 16]]

``night_street.blend`` is a rainy street at night built to exercise every effect of the
talk:

- glare: lit windows (emission 6), neon signs (25) and street lamp bulbs (50), all far
  brighter than 1.0, near and far, so that glows and star streaks have sources at every
  distance;
- depth of field: the camera focuses on a figure ("Focus", 5 m away) with a lit sign on
  a pole 1.5 m from the lens ("NearSign") and buildings and lamps out to 75 m, at f/1.4 on
  a 50 mm lens: the near sign blurs by about 15 px and the far lamps by about 6 px at
  640x360 (circle of confusion A*f*|1/zf - 1/z|, as Cycles renders it, on a 36 mm sensor);
- afterimages: a car ("Car") whose headlights (emission 40) drive towards the camera
  over frames 1-48, so the bright pass moves from frame to frame;
- water: a dark glossy plane named "Water" on the road (a puddle the lamps reflect in);
  :func:`setup_water` is the hook the water simulation fills;
- filters (edges, illustration): strongly coloured boxes and a green/magenta pair of
  equal Rec.709 luminance side by side ("EdgeGreen", "EdgeMagenta"), which only a colour
  difference edge detector sees.

Cycles on the CPU, 640x360, 16 samples, no denoiser (a denoiser would smear the noise the
filters should be judged on, and it costs more than the render here). The view transform
is Standard: the plain render clips the bright sources, as the talk's 8-bit frame buffer
did, and the effects are what make them read as bright. The file is saved compressed,
with no packed data.

The committed file is written with the oldest Blender RTFX supports
(``.venv/blender-4.5/bin/python example_blends/make_scenes.py``): newer Blender versions
read older files fully, whereas Blender 4.5 opens a 5.x file only with a "written by
newer Blender binary, expect loss of data" warning.
"""

import argparse
import contextlib
import math
import os
import random
import sys
from pathlib import Path

import bpy

HERE = Path(__file__).resolve().parent
SCENE_NAME = "night_street"

RESOLUTION = (640, 360)
SAMPLES = 16
LENS_MM = 50.0
FSTOP = 1.4
CAMERA_LOCATION = (0.4, -5.0, 1.6)
CAMERA_TARGET = (0.0, 20.0, 1.2)  # a little downwards: the puddle shows the reflections
FOCUS_LOCATION = (-0.5, 0.0, 0.0)  # the figure stands 5 m in front of the camera
NIGHT_SKY = (0.010, 0.016, 0.045)  # dark blue, linear
NIGHT_SKY_STRENGTH = 0.6

# Emission strengths (1.0 renders at the colour's own value): all far above 1.
WINDOW_STRENGTH = 6.0
NEON_STRENGTH = 25.0
BULB_STRENGTH = 50.0
LAMP_POWER_W = 150.0
HEADLIGHT_STRENGTH = 40.0
FRAMES = (1, 48)
CAR_PATH_Y = (70.0, 12.0)  # the car's centre at the first and the last frame

# Rec.709 luminance of both halves = 0.2146: (0, 0.3, 0) and (0.7535, 0, 0.7535).
EDGE_GREEN = (0.0, 0.3, 0.0)
EDGE_MAGENTA = (0.7535, 0.0, 0.7535)


# --- small builders ----------------------------------------------------------------------


def _node_tree(block):
    """The shader node tree of a material or world (5.x always has one; 4.5 on request)."""
    if block.node_tree is None:
        block.use_nodes = True
    return block.node_tree


def _material(name, *, color=(0.8, 0.8, 0.8), roughness=0.6, metallic=0.0, emission=None,
              strength=0.0):
    """A Principled material, or a pure emitter when ``emission`` is an RGB colour."""
    mat = bpy.data.materials.new(name)
    tree = _node_tree(mat)
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    if emission is not None:
        shader = tree.nodes.new("ShaderNodeEmission")
        shader.inputs["Color"].default_value = (*emission, 1.0)
        shader.inputs["Strength"].default_value = strength
        tree.links.new(shader.outputs["Emission"], out.inputs["Surface"])
    else:
        shader = tree.nodes.new("ShaderNodeBsdfPrincipled")
        shader.inputs["Base Color"].default_value = (*color, 1.0)
        shader.inputs["Roughness"].default_value = roughness
        shader.inputs["Metallic"].default_value = metallic
        tree.links.new(shader.outputs["BSDF"], out.inputs["Surface"])
    mat.diffuse_color = (*(emission or color), 1.0)  # the viewport's solid colour
    return mat


def _mesh_object(collection, name, verts, faces, material):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    mesh.validate()
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    collection.objects.link(obj)
    return obj


def _box_geometry(center, size, offset=0):
    (cx, cy, cz), (sx, sy, sz) = center, size
    verts = [
        (cx + dx * sx / 2, cy + dy * sy / 2, cz + dz * sz / 2)
        for dz in (-1, 1) for dy in (-1, 1) for dx in (-1, 1)
    ]
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    return verts, [tuple(i + offset for i in q) for q in quads]


def _boxes(collection, name, boxes, material):
    """One object made of axis-aligned boxes, each given as (center, size)."""
    verts, faces = [], []
    for center, size in boxes:
        v, f = _box_geometry(center, size, len(verts))
        verts += v
        faces += f
    return _mesh_object(collection, name, verts, faces, material)


def _quads(collection, name, rects, material, *, x=None, y=None):
    """Rectangles in the plane x = const (each (y, z, width, height)) or y = const
    (each (x, z, width, height))."""
    verts, faces = [], []
    for u, z, w, h in rects:
        n = len(verts)
        corners = [(u - w / 2, z - h / 2), (u + w / 2, z - h / 2),
                   (u + w / 2, z + h / 2), (u - w / 2, z + h / 2)]
        verts += [(x, a, b) if y is None else (a, y, b) for a, b in corners]
        faces.append((n, n + 1, n + 2, n + 3))
    return _mesh_object(collection, name, verts, faces, material)


def _sphere(collection, name, location, radius, material, segments=16, rings=8):
    verts = [(0.0, 0.0, radius)]
    for i in range(1, rings):
        theta = math.pi * i / rings
        for j in range(segments):
            phi = 2 * math.pi * j / segments
            verts.append((radius * math.sin(theta) * math.cos(phi),
                          radius * math.sin(theta) * math.sin(phi), radius * math.cos(theta)))
    verts.append((0.0, 0.0, -radius))
    faces = [(0, 1 + (j + 1) % segments, 1 + j) for j in range(segments)]
    for i in range(rings - 2):
        a, b = 1 + i * segments, 1 + (i + 1) * segments
        faces += [(a + j, a + (j + 1) % segments, b + (j + 1) % segments, b + j)
                  for j in range(segments)]
    last, bottom = 1 + (rings - 2) * segments, len(verts) - 1
    faces += [(bottom, last + j, last + (j + 1) % segments) for j in range(segments)]
    obj = _mesh_object(collection, name, verts, faces, material)
    obj.location = location
    for poly in obj.data.polygons:
        poly.use_smooth = True
    return obj


# --- the scene ---------------------------------------------------------------------------


def setup_water(scene, plane):
    """Make ``plane`` an RTFX water surface: rain, and a ball rolling through the puddle
    leaving a wake. The simulation starts 48 frames before frame 1, so the still frame
    shows rain rings that have had time to spread."""
    if str(HERE.parent) not in sys.path:
        sys.path.insert(0, str(HERE.parent))
    from addon import water
    from addon.water import ops

    if not hasattr(bpy.types.Object, "rtfx_water"):
        water.register()
    ball = _sphere(plane.users_collection[0], "RollingBall", (2.2, 2.5, 0.12), 0.12,
                   _material("RollingBall", color=(0.6, 0.05, 0.04), roughness=0.3))
    start = scene.frame_start - 48
    for frame, x in ((start, 2.2), (scene.frame_start, 0.9)):
        ball.location.x = x
        ball.keyframe_insert("location", index=0, frame=frame)
    colliders = bpy.data.collections.new("Water Colliders")
    scene.collection.children.link(colliders)
    colliders.objects.link(ball)
    s = plane.rtfx_water
    s.resolution, s.start_frame, s.half_life = 384, start, 40.0
    s.rain_rate, s.drop_size, s.drop_amount, s.seed = 12.0, 0.004, 0.6, 7
    s.collider_collection, s.collider_strength, s.normal_strength = colliders, 20.0, 2.0
    message = ops.add_water(plane, scene)
    if message:
        raise RuntimeError(message)
    inputs = s.material.node_tree.nodes["RTFX Water"].inputs
    inputs["Base Color"].default_value = (0.01, 0.012, 0.016, 1.0)
    inputs["Roughness"].default_value = 0.04


def _street(col, rng):
    asphalt = _material("Asphalt", color=(0.03, 0.03, 0.035), roughness=0.55)
    _boxes(col, "Road", [((0, 30, -0.05), (12, 90, 0.1))], asphalt)
    kerb = _material("Kerb", color=(0.12, 0.12, 0.12), roughness=0.7)
    _boxes(col, "Pavements", [((-4.5, 30, 0.07), (3, 90, 0.14)), ((4.5, 30, 0.07), (3, 90, 0.14))],
           kerb)

    water = _mesh_object(col, "Water", [(-2.6, -5, 0.005), (2.6, -5, 0.005), (2.6, 9, 0.005),
                                        (-2.6, 9, 0.005)], [(0, 1, 2, 3)],
                         _material("Water", color=(0.01, 0.012, 0.016), roughness=0.04))

    wall = _material("Building", color=(0.09, 0.085, 0.08), roughness=0.85)
    window = _material("Window", emission=(1.0, 0.78, 0.45), strength=WINDOW_STRENGTH)
    blocks, rects = [], {-6.0: [], 6.0: []}
    for side in (-1, 1):
        y = -8.0
        while y < 75.0:
            depth = rng.uniform(7.0, 12.0)
            height = rng.uniform(7.0, 18.0)
            blocks.append(((side * 9.0, y + depth / 2, height / 2), (6.0, depth - 0.4, height)))
            for wy in range(int(depth // 2.0)):
                for wz in range(int((height - 2.0) // 2.6)):
                    if rng.random() < 0.45:
                        rects[side * 6.0].append((y + 1.2 + wy * 2.0, 2.6 + wz * 2.6, 1.1, 1.4))
            y += depth
    _boxes(col, "Buildings", blocks, wall)
    for x, r in rects.items():
        # Just in front of the facade (towards the street) so that they are not z-fighting.
        _quads(col, "Windows" + ("L" if x < 0 else "R"), r, window,
               x=x - math.copysign(0.02, x))
    return water


def _lights(col):
    pole = _material("LampPole", color=(0.05, 0.05, 0.05), roughness=0.4, metallic=1.0)
    bulb = _material("LampBulb", emission=(1.0, 0.85, 0.6), strength=BULB_STRENGTH)
    poles = []
    for i, y in enumerate((-3.0, 7.0, 17.0, 27.0, 37.0, 47.0, 57.0, 67.0)):
        x = -3.6 if i % 2 else 3.6
        poles.append(((x, y, 1.9), (0.12, 0.12, 3.8)))
        poles.append(((x * 0.9, y, 3.8), (0.8, 0.1, 0.1)))
        _sphere(col, f"StreetLamp.{i:02d}", (x * 0.8, y, 3.65), 0.18, bulb)
        light = bpy.data.lights.new(f"StreetLamp.{i:02d}", "POINT")
        light.energy = LAMP_POWER_W
        light.color = (1.0, 0.85, 0.6)
        light.shadow_soft_size = 0.15
        obj = bpy.data.objects.new(f"StreetLamp.{i:02d}.Light", light)
        obj.location = (x * 0.8, y, 3.4)
        col.objects.link(obj)
    _boxes(col, "LampPoles", poles, pole)

    signs = (
        ("NeonPink", (1.0, 0.08, 0.45), -1, 14.0, 3.4, 2.8),
        ("NeonCyan", (0.1, 0.75, 1.0), 1, 19.0, 3.8, 3.4),
        ("NeonGreen", (0.25, 1.0, 0.2), -1, 28.0, 4.6, 2.2),
        ("NeonOrange", (1.0, 0.35, 0.05), 1, 44.0, 6.0, 3.0),
    )
    for name, color, side, y, z, width in signs:
        neon = _material(name, emission=color, strength=NEON_STRENGTH)
        x = side * 5.85
        # A frame of thin tubes on the facade, plus a bar across: sharp, thin, very bright.
        t, h = 0.08, width * 0.45
        tubes = [((x, y, z + h / 2), (t, width, t)), ((x, y, z - h / 2), (t, width, t)),
                 ((x, y - width / 2, z), (t, t, h)), ((x, y + width / 2, z), (t, t, h)),
                 ((x, y, z), (t, width * 0.7, t))]
        _boxes(col, name, tubes, neon)


def _props(col):
    # The focus subject: a figure (legs, body, head) in the middle of the street.
    coat = _material("Coat", color=(0.55, 0.06, 0.04), roughness=0.5)
    fx, fy, _ = FOCUS_LOCATION
    focus = _boxes(col, "Focus", [((fx - 0.09, fy, 0.42), (0.13, 0.16, 0.84)),
                                  ((fx + 0.09, fy, 0.42), (0.13, 0.16, 0.84)),
                                  ((fx, fy, 1.16), (0.42, 0.26, 0.64))], coat)
    _sphere(col, "FocusHead", (fx, fy, 1.6), 0.12,
            _material("Skin", color=(0.6, 0.42, 0.33), roughness=0.6))

    # Near geometry for foreground blur: a lit sign on a pole 1.5 m from the camera.
    pole = _material("SignPole", color=(0.2, 0.2, 0.22), roughness=0.4, metallic=1.0)
    _boxes(col, "NearSignPole", [((-0.22, -3.5, 0.7), (0.04, 0.04, 1.4))], pole)
    _quads(col, "NearSign", [(-0.22, 1.45, 0.2, 0.2)],
           _material("NearSign", emission=(0.2, 0.45, 1.0), strength=2.0), y=-3.52)

    # Strongly coloured objects (saturated primaries) at several depths.
    for name, color, center in (
        ("ColorRed", (0.8, 0.02, 0.02), (-3.0, 4.0, 0.6)),
        ("ColorBlue", (0.02, 0.08, 0.8), (3.0, 12.0, 0.8)),
        ("ColorYellow", (0.85, 0.7, 0.02), (-3.0, 22.0, 0.7)),
    ):
        _boxes(col, name, [(center, (1.4, 2.6, 1.2))], _material(name, color=color, roughness=0.35))

    # Equal-luminance green/magenta poster halves side by side, facing the camera at the
    # focus distance (sharp), lit by nothing but themselves so their colours are exact.
    for name, color, x in (("EdgeGreen", EDGE_GREEN, 1.2), ("EdgeMagenta", EDGE_MAGENTA, 1.6)):
        _quads(col, name, [(x, 1.5, 0.4, 0.6)], _material(name, emission=color, strength=1.0),
               y=0.3)
    _boxes(col, "PosterStand", [((1.4, 0.32, 0.6), (0.05, 0.03, 1.2))],
           _material("PosterStand", color=(0.1, 0.1, 0.1), roughness=0.5))
    return focus


def _linear_keys(obj):
    """Make the object's keyframes linear (constant speed, no easing)."""
    for layer in obj.animation_data.action.layers:
        for strip in layer.strips:
            for bag in strip.channelbags:
                for curve in bag.fcurves:
                    for key in curve.keyframe_points:
                        key.interpolation = "LINEAR"


def _car(col):
    body = _boxes(col, "Car", [((0, 0, 0.55), (1.8, 4.2, 0.7)), ((0, 0.4, 1.15), (1.6, 2.2, 0.5))],
                  _material("CarPaint", color=(0.02, 0.03, 0.08), roughness=0.25, metallic=0.8))
    lights = _quads(col, "CarHeadlights", [(-0.6, 0.65, 0.3, 0.14), (0.6, 0.65, 0.3, 0.14)],
                    _material("Headlight", emission=(1.0, 0.95, 0.85),
                              strength=HEADLIGHT_STRENGTH), y=-2.11)
    lights.parent = body
    body.location = (2.3, CAR_PATH_Y[0], 0.0)
    for frame, y in zip(FRAMES, CAR_PATH_Y, strict=True):
        body.location.y = y
        body.keyframe_insert("location", index=1, frame=frame)
    _linear_keys(body)
    return body


def _camera(scene, focus):
    cam = bpy.data.cameras.new("Camera")
    cam.lens = LENS_MM
    cam.sensor_fit = "AUTO"
    cam.sensor_width = 36.0
    cam.clip_start = 0.1
    cam.clip_end = 500.0
    cam.dof.use_dof = True
    cam.dof.focus_object = focus
    cam.dof.aperture_fstop = FSTOP
    obj = bpy.data.objects.new("Camera", cam)
    obj.location = CAMERA_LOCATION
    d = [t - c for t, c in zip(CAMERA_TARGET, CAMERA_LOCATION, strict=True)]
    obj.rotation_euler = (math.atan2(math.hypot(d[0], d[1]), -d[2]), 0.0,
                          math.atan2(d[1], d[0]) - math.pi / 2)
    scene.collection.objects.link(obj)
    scene.camera = obj
    return obj


def _world(scene):
    world = bpy.data.worlds.new("Night")
    tree = _node_tree(world)
    tree.nodes.clear()
    background = tree.nodes.new("ShaderNodeBackground")
    background.inputs["Color"].default_value = (*NIGHT_SKY, 1.0)
    background.inputs["Strength"].default_value = NIGHT_SKY_STRENGTH
    out = tree.nodes.new("ShaderNodeOutputWorld")
    tree.links.new(background.outputs["Background"], out.inputs["Surface"])
    world.color = NIGHT_SKY
    scene.world = world


def _render_settings(scene):
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = SAMPLES
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 4
    scene.cycles.seed = 0
    scene.render.resolution_x, scene.render.resolution_y = RESOLUTION
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.frame_start, scene.frame_end = FRAMES
    scene.frame_current = FRAMES[0]
    scene.render.fps = 24


def build_night_street():
    """Replace the current file with the night street scene and return its scene."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    scene.name = SCENE_NAME
    col = bpy.data.collections.new("Street")
    scene.collection.children.link(col)
    rng = random.Random(2002)  # the windows that are lit, fixed
    water = _street(col, rng)
    _lights(col)
    focus = _props(col)
    _car(col)
    _camera(scene, focus)
    _world(scene)
    _render_settings(scene)
    setup_water(scene, water)
    return scene


def save(path):
    """Save the current file to ``path`` atomically (no packed data, compressed)."""
    path = Path(path).resolve()
    partial = path.with_name(f".{path.stem}-{os.getpid()}.blend")
    try:
        bpy.ops.wm.save_as_mainfile(filepath=str(partial), compress=True, copy=True,
                                    check_existing=False)
        os.replace(partial, path)
    finally:
        if partial.exists():
            partial.unlink()
    return path


def render(scene, path, *, resolution=None, samples=None):
    """Render ``scene`` to the PNG ``path`` (atomically); returns the path.

    ``resolution`` (width, height) and ``samples`` override the scene's settings for
    this render only (tests use tiny frames); the scene's settings are restored after.
    The scene's output must be a still image format (it is in the scenes built here).
    """
    path = Path(path).resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.stem}-{os.getpid()}.png")
    r, image = scene.render, scene.render.image_settings
    saved = (r.resolution_x, r.resolution_y, scene.cycles.samples, r.filepath,
             r.use_file_extension, image.file_format, image.color_mode, image.color_depth)
    try:
        image.file_format, image.color_mode, image.color_depth = "PNG", "RGB", "8"
        if resolution:
            r.resolution_x, r.resolution_y = resolution
        if samples:
            scene.cycles.samples = samples
        r.filepath = str(partial)
        r.use_file_extension = False
        bpy.ops.render.render(write_still=True, scene=scene.name)
        if not partial.is_file():
            raise RuntimeError(f"the render wrote no image to {partial}")
        os.replace(partial, path)
    finally:
        (r.resolution_x, r.resolution_y, scene.cycles.samples, r.filepath,
         r.use_file_extension, image.file_format, image.color_mode, image.color_depth) = saved
        if partial.exists():
            partial.unlink()
    return path


def _positive(text):
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def _size(text):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise argparse.ArgumentTypeError(f"size must be 1..16384 on each side, got {text!r}")
    return w, h


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output-dir", type=Path, default=HERE,
                        help="where the .blend files go (default: example_blends/)")
    parser.add_argument("--render", type=Path, metavar="PNG",
                        help="also render the night street to this PNG")
    parser.add_argument("--resolution", type=_size, default=None, metavar="WxH",
                        help=f"render size (default {RESOLUTION[0]}x{RESOLUTION[1]})")
    parser.add_argument("--samples", type=_positive, default=None,
                        help=f"render samples (default {SAMPLES})")
    args = parser.parse_args(argv)
    args.output_dir.mkdir(parents=True, exist_ok=True)
    with water_as_found():
        scene = build_night_street()
        print(save(args.output_dir / f"{SCENE_NAME}.blend"))
        if args.render:
            print(render(scene, args.render, resolution=args.resolution, samples=args.samples))
    return 0


def _water_registered():
    return hasattr(bpy.types.Object, "rtfx_water")


@contextlib.contextmanager
def water_as_found():
    """Building water registers the water package: leave Blender as it was found
    (bpy 4.5 also hangs at exit while Python classes or handlers remain)."""
    was_registered = _water_registered()
    try:
        yield
    finally:
        if _water_registered() and not was_registered:
            from addon import water

            water.unregister()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
