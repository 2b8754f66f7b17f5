"""Write example_blends/smoke_yard.blend: a smoke cloud and a swarm of translucent
particle sprites drifting between pillars, for the reduced-resolution translucent
buffer (run with the pip bpy module)::

    .venv/blender-4.5/bin/python example_blends/make_smoke_yard.py [--output-dir DIR]
        [--compare PNG [--scale 0.25] [--resolution 640x360] [--samples 16]]
        [--water PNG]

The collection ``Smoke`` holds what the talk would draw into its small buffer: a
volume cube whose density is a noise cloud (Principled Volume) and 48 camera-facing
sprites with a soft round alpha, overlapping up to a dozen deep. The rest (ground,
pillars in front of and behind the smoke, a back wall) is opaque and gives the
silhouettes where a shrunk depth buffer aliases. Cycles on the CPU, 320x180, 16
samples, transparent bounces enough for every sprite layer.

Rendered with ``render smoke_yard.blend --reduced Smoke --reduced-scale 0.25``.
``--compare PNG`` renders the saved scene the way the render path does and writes
three frames side by side: the smoke layer at full size, at ``--scale`` grown with
the depth-aware upsample, and at ``--scale`` grown bilinearly. ``--water PNG`` turns
the ground into rippled water (the water-reflection benchmark's frame) and writes
Cycles' ray-traced reflection beside RTFX's offset reflection from the mirror
camera and from the frame flipped at the horizon.
Saved with the oldest Blender RTFX supports so that every version opens it.
"""

import argparse
import math
import random
import sys
from pathlib import Path

import bpy

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]

from make_scenes import _boxes, _material, _node_tree, save  # noqa: E402

SCENE_NAME = "smoke_yard"
COLLECTION = "Smoke"
RESOLUTION = (320, 180)
SAMPLES = 16
SPRITES = 48
SEED = 7
CAMERA_LOCATION = (0.0, -9.0, 2.2)
CAMERA_TARGET = (0.0, 0.0, 1.6)


def _volume_material():
    mat = bpy.data.materials.new("SmokeVolume")
    tree = _node_tree(mat)
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    vol = tree.nodes.new("ShaderNodeVolumePrincipled")
    vol.inputs["Color"].default_value = (0.75, 0.72, 0.7, 1.0)
    noise = tree.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 1.6
    noise.inputs["Detail"].default_value = 4.0
    # density = max(noise - 0.45, 0) * 6: patchy, with thin edges and dense cores
    sub = tree.nodes.new("ShaderNodeMath")
    sub.operation = "SUBTRACT"
    sub.inputs[1].default_value = 0.45
    sub.use_clamp = True
    mul = tree.nodes.new("ShaderNodeMath")
    mul.operation = "MULTIPLY"
    mul.inputs[1].default_value = 6.0
    tree.links.new(noise.outputs["Fac"], sub.inputs[0])
    tree.links.new(sub.outputs[0], mul.inputs[0])
    tree.links.new(mul.outputs[0], vol.inputs["Density"])
    tree.links.new(vol.outputs["Volume"], out.inputs["Volume"])
    return mat


def _sprite_material():
    """A soft disc: alpha = (1 - r)^2 * 0.35 from the sprite's UV."""
    mat = bpy.data.materials.new("SmokeSprite")
    tree = _node_tree(mat)
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    bsdf = tree.nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (0.55, 0.5, 0.47, 1.0)
    bsdf.inputs["Roughness"].default_value = 1.0
    grad = tree.nodes.new("ShaderNodeTexGradient")
    grad.gradient_type = "SPHERICAL"
    mapping = tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Location"].default_value = (-1.0, -1.0, 0.0)
    mapping.inputs["Scale"].default_value = (2.0, 2.0, 1.0)
    coord = tree.nodes.new("ShaderNodeTexCoord")
    power = tree.nodes.new("ShaderNodeMath")
    power.operation = "POWER"
    power.inputs[1].default_value = 2.0
    scale = tree.nodes.new("ShaderNodeMath")
    scale.operation = "MULTIPLY"
    scale.inputs[1].default_value = 0.35
    tree.links.new(coord.outputs["UV"], mapping.inputs["Vector"])
    tree.links.new(mapping.outputs["Vector"], grad.inputs["Vector"])
    tree.links.new(grad.outputs["Fac"], power.inputs[0])
    tree.links.new(power.outputs[0], scale.inputs[0])
    tree.links.new(scale.outputs[0], bsdf.inputs["Alpha"])
    tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    if hasattr(mat, "surface_render_method"):  # EEVEE: sorted blending, not dithering
        mat.surface_render_method = "BLENDED"
    return mat


def _sprites(col, rng, material, camera):
    """Camera-facing unit quads with UVs, scattered in the smoke's box."""
    verts, faces, uvs = [], [], []
    for _ in range(SPRITES):
        cx, cy, cz = rng.uniform(-2.6, 2.6), rng.uniform(-1.5, 1.5), rng.uniform(0.6, 3.0)
        half = rng.uniform(0.5, 1.1)
        n = len(verts)
        for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            verts.append((cx + du * half, cy, cz + dv * half))  # faces the camera (-y)
            uvs.append(((du + 1) / 2, (dv + 1) / 2))
        faces.append((n, n + 1, n + 2, n + 3))
    mesh = bpy.data.meshes.new("SmokeSprites")
    mesh.from_pydata(verts, [], faces)
    layer = mesh.uv_layers.new(name="UVMap")
    for loop in mesh.loops:
        layer.data[loop.index].uv = uvs[loop.vertex_index]
    mesh.validate()
    mesh.materials.append(material)
    obj = bpy.data.objects.new("SmokeSprites", mesh)
    col.objects.link(obj)
    return obj


def build():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.name = SCENE_NAME
    rng = random.Random(SEED)
    stage = bpy.data.collections.new("Yard")
    smoke = bpy.data.collections.new(COLLECTION)
    scene.collection.children.link(stage)
    scene.collection.children.link(smoke)

    ground = _material("Ground", color=(0.32, 0.3, 0.27), roughness=0.9)
    stone = _material("Pillar", color=(0.55, 0.22, 0.12), roughness=0.7)
    wall = _material("Wall", color=(0.18, 0.3, 0.42), roughness=0.8)
    _boxes(stage, "Ground", [((0, 2, -0.05), (30, 30, 0.1))], ground)
    _boxes(stage, "BackWall", [((0, 4.5, 2.5), (16, 0.3, 5))], wall)
    front = [((-1.4, -2.4, 1.2), (0.35, 0.35, 2.4)), ((1.1, -2.0, 0.9), (0.5, 0.5, 1.8))]
    inside = [((x, y, 1.5), (0.4, 0.4, 3.0)) for x, y in ((-2.2, 0.3), (0.2, -0.4), (2.4, 0.8))]
    _boxes(stage, "PillarsFront", front, stone)
    _boxes(stage, "PillarsInside", inside, stone)

    cloud = bpy.data.meshes.new("SmokeCloud")
    verts = [(x * 3.0, y * 1.8, 1.7 + z * 1.6) for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)]
    cloud.from_pydata(verts, [], [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3),
                                  (0, 4, 6, 2), (1, 3, 7, 5)])
    cloud.validate()
    cloud.materials.append(_volume_material())
    smoke.objects.link(bpy.data.objects.new("SmokeCloud", cloud))

    cam_data = bpy.data.cameras.new("Camera")
    cam_data.lens = 32.0
    camera = bpy.data.objects.new("Camera", cam_data)
    camera.location = CAMERA_LOCATION
    direction = [t - c for t, c in zip(CAMERA_TARGET, CAMERA_LOCATION, strict=True)]
    camera.rotation_euler = (math.atan2(math.hypot(direction[0], direction[1]), -direction[2]),
                             0.0, math.atan2(direction[0], direction[1]) * -1.0)
    stage.objects.link(camera)
    scene.camera = camera
    _sprites(smoke, rng, _sprite_material(), camera)

    sun = bpy.data.lights.new("Sun", "SUN")
    sun.energy = 3.0
    sun_obj = bpy.data.objects.new("Sun", sun)
    sun_obj.rotation_euler = (math.radians(50), math.radians(10), math.radians(30))
    stage.objects.link(sun_obj)
    world = bpy.data.worlds.new("Sky")
    scene.world = world
    tree = _node_tree(world)
    tree.nodes["Background"].inputs["Color"].default_value = (0.35, 0.45, 0.6, 1.0)
    tree.nodes["Background"].inputs["Strength"].default_value = 0.8

    render = scene.render
    render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = SAMPLES
    scene.cycles.use_denoising = False
    scene.cycles.seed = SEED
    scene.cycles.transparent_max_bounces = 64
    scene.cycles.volume_step_rate = 1.0
    render.resolution_x, render.resolution_y = RESOLUTION
    render.resolution_percentage = 100
    render.image_settings.file_format = "PNG"
    scene.view_settings.view_transform = "Standard"
    scene.frame_start = scene.frame_end = scene.frame_current = 1
    return scene


def compare(blend, png, *, scale, resolution, samples):
    """Render ``blend`` with the collection at full size and at ``scale`` (depth-aware
    and bilinear upsample) and write the three frames side by side to ``png``."""
    import tempfile

    import numpy as np

    from addon.core import reduced
    from addon.dev.demo import side_by_side
    from addon.passes.reduced import _changed, collection_objects, render_layer
    from addon.passes.render import render_frame
    from addon.passes.write import set_format, write_image

    bpy.ops.wm.open_mainfile(filepath=str(blend), load_ui=False)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.cycles.samples = samples
    objects = collection_objects(scene, COLLECTION)
    with tempfile.TemporaryDirectory(prefix="rtfx-smoke-") as folder:
        with _changed([(o, "visible_camera", False) for o in objects]):
            main, _, _ = render_frame(scene, 1, ["image", "depth"], folder)
        full, _ = render_layer(scene, 1, objects, 1.0, folder)
        small, _ = render_layer(scene, 1, objects, scale, folder)
    frames = [reduced.over(full, main["image"])]
    for method in ("depth", "bilinear"):
        frames.append(reduced.composite(main["image"], small, upsample_method=method,
                                        depth=main["depth"]))
    strip = side_by_side(side_by_side(frames[0], frames[1]), frames[2])
    set_format(scene.render.image_settings, str(png))
    return write_image(np.ascontiguousarray(strip), str(png), scene)


def water(png):
    """Cycles' reflection | mirror camera + offset | flipped frame + offset, to ``png``."""
    import numpy as np

    from addon.dev.bench import reflection
    from addon.dev.demo import side_by_side
    from addon.passes.write import set_format, write_image

    frames = {}
    reflection.run(pictures=frames, repeats=1)
    strip = side_by_side(side_by_side(_rgba(frames["reference"]), _rgba(frames["mirror camera"])),
                         _rgba(frames["flipped frame"]))
    scene = bpy.context.scene
    set_format(scene.render.image_settings, str(png))
    return write_image(np.ascontiguousarray(strip), str(png), scene)


def _rgba(image):
    import numpy as np

    if image.shape[2] == 4:
        return image
    return np.concatenate([image, np.ones(image.shape[:2] + (1,), image.dtype)], axis=-1)


def _size(text):
    w, _, h = text.partition("x")
    return int(w), int(h)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", default=str(HERE))
    parser.add_argument("--compare", default="", metavar="PNG",
                        help="render the saved scene at full and reduced size into PNG")
    parser.add_argument("--water", default="", metavar="PNG",
                        help="render the water-reflection comparison into PNG")
    parser.add_argument("--scale", type=float, default=0.25)
    parser.add_argument("--resolution", type=_size, default=(640, 360), metavar="WxH")
    parser.add_argument("--samples", type=int, default=SAMPLES)
    args = parser.parse_args(argv)
    blend = Path(args.output_dir) / f"{SCENE_NAME}.blend"
    if args.water:
        print("wrote", water(Path(args.water).resolve()))
        return 0
    if args.compare:
        print("wrote", compare(blend, Path(args.compare).resolve(), scale=args.scale,
                               resolution=args.resolution, samples=args.samples))
        return 0
    build()
    print("wrote", save(blend))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
