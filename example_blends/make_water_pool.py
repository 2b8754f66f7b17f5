"""Write example_blends/water_pool.blend: balls falling into a pool make rings on an
RTFX water surface (run with the pip bpy module of the oldest Blender RTFX
supports, so that every supported version reads it without loss)::

    .venv/blender-4.5/bin/python example_blends/make_water_pool.py [--output-dir DIR]
        [--render PNG [--frame 52] [--resolution 480x270] [--samples 16]]

A 4 x 4 m pool (closed borders: the rings reflect off its walls), five balls
keyframed to fall in one after another with an accelerating fall (no rigid body
simulation, so every frame can be evaluated on its own), the water plane with a
256-cell grid and the ``RTFX Water`` material, a sky gradient to reflect and one
sun. Cycles on the CPU, 480x270, 16 samples, frames 1-120.
"""

import argparse
import math
import sys
from pathlib import Path

import bpy

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]

from make_scenes import render, save, water_as_found  # noqa: E402

from addon import water  # noqa: E402
from addon.water import ops  # noqa: E402

SCENE_NAME = "water_pool"
POOL = 4.0  # metres, side of the square pool
DEPTH = 1.0
GRID = 256
FRAMES = (1, 120)
RENDER_FRAME = 52
RESOLUTION = (480, 270)
SAMPLES = 16
FPS = 24
GRAVITY = 9.81
DROP_HEIGHT = 1.6  # metres above the water at release
# (release frame, x, y, radius, colour)
BALLS = [
    (4, -0.9, 0.6, 0.16, (0.8, 0.1, 0.05)),
    (14, 0.8, -0.4, 0.12, (0.9, 0.7, 0.05)),
    (24, 0.2, 1.1, 0.2, (0.9, 0.9, 0.9)),
    (34, -0.5, -0.9, 0.1, (0.1, 0.4, 0.9)),
    (44, 1.2, 1.0, 0.14, (0.1, 0.7, 0.2)),
]


def _principled(name, color, roughness=0.4):
    mat = bpy.data.materials.new(name)
    if mat.node_tree is None:
        mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    mat.diffuse_color = (*color, 1.0)
    return mat


def _cube(name, location, scale, material):
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=location, scale=scale)
    obj = bpy.context.object
    obj.name = name
    obj.data.materials.append(material)
    return obj


def _pool():
    tiles = _principled("Tiles", (0.25, 0.55, 0.6), 0.3)
    rim = _principled("Rim", (0.75, 0.73, 0.68), 0.6)
    _cube("Floor", (0, 0, -DEPTH - 0.05), (POOL, POOL, 0.1), tiles)
    wall = 0.3
    ground = _principled("Ground", (0.3, 0.3, 0.28), 0.8)
    inner, outer = POOL / 2 + wall, 8 * POOL  # a square ring of ground around the rim
    mid, width = (inner + outer) / 2, outer - inner
    for i, (x, y, sx, sy) in enumerate([(0, mid, 2 * outer, width), (0, -mid, 2 * outer, width),
                                        (mid, 0, width, 2 * inner), (-mid, 0, width, 2 * inner)]):
        _cube(f"Ground{i}", (x, y, -0.1), (sx, sy, 0.1), ground)
    for i, (x, y, sx, sy) in enumerate([
        (0, (POOL + wall) / 2, POOL + 2 * wall, wall), (0, -(POOL + wall) / 2, POOL + 2 * wall, wall),
        ((POOL + wall) / 2, 0, wall, POOL), (-(POOL + wall) / 2, 0, wall, POOL),
    ]):
        _cube(f"Wall{i}", (x, y, -DEPTH / 2 + 0.025), (sx, sy, DEPTH + 0.15), rim)


def _fall_keys(ball, release, radius):
    """Rest at DROP_HEIGHT until ``release``, fall freely to the floor."""
    z0, z1 = DROP_HEIGHT + radius, -DEPTH + radius
    fall = math.sqrt(2 * (z0 - z1) / GRAVITY) * FPS  # frames to the floor
    ball.location.z = z0
    ball.keyframe_insert("location", index=2, frame=release)
    ball.location.z = z1
    ball.keyframe_insert("location", index=2, frame=release + fall)
    anim = ball.animation_data
    from bpy_extras import anim_utils

    bag = anim_utils.action_get_channelbag_for_slot(anim.action, anim.action_slot)
    first = bag.fcurves[0].keyframe_points[0]
    first.interpolation, first.easing = "QUAD", "EASE_IN"  # z = z0 - g t^2 / 2


def _balls(scene):
    coll = bpy.data.collections.new("Balls")
    scene.collection.children.link(coll)
    for i, (release, x, y, radius, color) in enumerate(BALLS):
        bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, location=(x, y, 0), segments=24,
                                             ring_count=12)
        ball = bpy.context.object
        ball.name = f"Ball{i}"
        bpy.ops.object.shade_smooth()
        for c in ball.users_collection:
            c.objects.unlink(ball)
        coll.objects.link(ball)
        ball.data.materials.append(_principled(f"Ball{i}", color, 0.25))
        _fall_keys(ball, release, radius)
    return coll


def _sky(scene):
    world = bpy.data.worlds.new("Sky")
    if world.node_tree is None:
        world.use_nodes = True
    tree = world.node_tree
    nodes, links = tree.nodes, tree.links
    coords = nodes.new("ShaderNodeTexCoord")
    split = nodes.new("ShaderNodeSeparateXYZ")
    ramp = nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.85, 0.8, 0.7, 1.0)  # horizon
    ramp.color_ramp.elements[1].color = (0.15, 0.35, 0.85, 1.0)  # zenith
    ramp.color_ramp.elements[1].position = 0.6
    links.new(coords.outputs["Generated"], split.inputs["Vector"])
    links.new(split.outputs["Z"], ramp.inputs["Fac"])
    links.new(ramp.outputs["Color"], nodes["Background"].inputs["Color"])
    scene.world = world
    bpy.ops.object.light_add(type="SUN", rotation=(math.radians(50), 0, math.radians(30)))
    bpy.context.object.data.energy = 3.0


def _camera(scene):
    bpy.ops.object.camera_add(location=(0.0, -5.2, 2.6), rotation=(math.radians(62), 0, 0))
    scene.camera = bpy.context.object
    scene.camera.data.lens = 30


def _water(scene, balls):
    bpy.ops.mesh.primitive_plane_add(size=POOL)
    plane = bpy.context.object
    plane.name = "Water"
    s = plane.rtfx_water
    s.resolution, s.edge, s.half_life = GRID, "CLOSED", 60.0
    s.collider_collection, s.collider_strength = balls, 1.0
    s.normal_strength = 3.0
    message = ops.add_water(plane, scene)
    if message:
        raise RuntimeError(message)
    group = s.material.node_tree.nodes["RTFX Water"]
    group.inputs["Base Color"].default_value = (0.02, 0.12, 0.14, 1.0)
    return plane


def _render_settings(scene):
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = SAMPLES
    scene.cycles.use_denoising = False
    scene.cycles.seed = 0
    scene.render.resolution_x, scene.render.resolution_y = RESOLUTION
    scene.render.resolution_percentage = 100
    scene.render.fps = FPS
    scene.view_settings.view_transform = "Standard"
    scene.frame_start, scene.frame_end = FRAMES


def build_water_pool():
    """Replace the current file with the pool scene and return its scene."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    if not hasattr(bpy.types.Object, "rtfx_water"):
        water.register()
    scene = bpy.context.scene
    scene.name = SCENE_NAME
    _render_settings(scene)
    _pool()
    balls = _balls(scene)
    _sky(scene)
    _camera(scene)
    _water(scene, balls)
    scene.frame_set(RENDER_FRAME)
    return scene


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output-dir", type=Path, default=HERE)
    parser.add_argument("--render", type=Path, metavar="PNG", help="also render a frame to this PNG")
    parser.add_argument("--frame", type=int, default=RENDER_FRAME)
    parser.add_argument("--resolution", default=None, metavar="WxH")
    parser.add_argument("--samples", type=int, default=None)
    args = parser.parse_args(argv)
    args.output_dir.mkdir(parents=True, exist_ok=True)
    with water_as_found():
        scene = build_water_pool()
        print(save(args.output_dir / f"{SCENE_NAME}.blend"))
        if args.render:
            scene.frame_set(args.frame)
            size = tuple(int(v) for v in args.resolution.lower().split("x")) if args.resolution else None
            print(render(scene, args.render, resolution=size, samples=args.samples))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else None))
