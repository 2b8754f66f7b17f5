"""Asset previews of the RTFX node groups: what each group does, as the Asset
Browser shows it.

A compositor group is run by the compositor (:mod:`addon.nodes.run`) on a small
reference frame made here: a night scene in miniature, with lights far above white
(glare), a depth ramp with a near object (depth of field), saturated shapes and a
green/magenta pair of equal luminance (edges and the filters). A shader group is
rendered by Cycles on a sphere under a sky gradient: Fresnel's colour, the water
surface with ripples, the glare weight of a striped luminous texture. The preview is
the result seen through the Standard view (sRGB, clipped), stored in the group's
ID preview, which ``bpy.data.libraries.write`` saves with the asset.
"""

import os
import tempfile

import numpy as np

from .. import compat
from ..core import gloss, hdr_alpha

#: Preview size in pixels (Blender's large ID previews are 128 x 128).
SIZE = 128
#: Cycles samples of a shader swatch: the sphere and sky are smooth, few suffice.
SWATCH_SAMPLES = 8


def reference_frame(size=SIZE):
    """The reference frame: ``(colour (size, size, 4), depth (size, size))``,
    linear HDR, row 0 at the bottom."""
    n = size
    y, x = (np.mgrid[0:n, 0:n].astype(np.float32) + 0.5) / n
    img = np.ones((n, n, 4), np.float32)
    sky = np.clip(y - 0.45, 0.0, 1.0)
    img[..., 0] = 0.02 + 0.05 * sky
    img[..., 1] = 0.03 + 0.08 * sky
    img[..., 2] = 0.06 + 0.25 * sky
    # Blender's background depth above the horizon, the street nearer towards the bottom.
    depth = np.where(y > 0.45, 1e10, 2.0 + 30.0 * np.sqrt(np.maximum(0.45 - y, 0.0)))
    depth = depth.astype(np.float32)
    # Buildings: saturated blocks at 12 m with lit windows far above white.
    for i, (x0, x1, h, colour) in enumerate(((0.05, 0.3, 0.75, (0.6, 0.15, 0.1)),
                                             (0.35, 0.55, 0.85, (0.1, 0.35, 0.6)),
                                             (0.62, 0.95, 0.7, (0.5, 0.45, 0.1)))):
        block = (x >= x0) & (x < x1) & (y >= 0.3) & (y < h)
        img[block, :3] = colour
        depth[block] = 12.0 + 4.0 * i
        windows = block & (np.mod(x * 24, 1) < 0.4) & (np.mod(y * 24, 1) < 0.4) & (y > 0.4)
        img[windows, :3] = (6.0, 4.5, 2.5)
    # A green/magenta pair of equal Rec. 709 luminance (only colour edges see it).
    pair = (y >= 0.08) & (y < 0.22)
    img[pair & (x >= 0.3) & (x < 0.5), :3] = (0.0, 0.5, 0.0)
    img[pair & (x >= 0.5) & (x < 0.7), :3] = (1.0, 0.1173, 1.0)
    depth[pair & (x >= 0.3) & (x < 0.7)] = 5.0
    # Street lamps: tiny and very bright, near and far.
    for cx, cy, power in ((0.2, 0.88, 60.0), (0.5, 0.93, 40.0), (0.8, 0.86, 80.0),
                          (0.12, 0.2, 120.0)):
        lamp = (x - cx) ** 2 + (y - cy) ** 2 < (1.5 / n) ** 2 * 2
        img[lamp, :3] = (power, 0.8 * power, 0.5 * power)
    # A near sign, 1.5 m from the lens: blurred by depth of field.
    sign = (x >= 0.78) & (x < 0.95) & (y >= 0.05) & (y < 0.25)
    img[sign, :3] = (0.1, 3.0, 2.0)
    depth[sign] = 1.5
    return img, depth


def _inputs(name, size):
    """The group inputs of the compositor group ``name`` on the reference frame."""
    img, depth = reference_frame(size)
    if name == "RTFX Z Defocus":
        return {"Image": img, "Depth": depth, "Focus Distance": 12.0, "F-Stop": 1.4,
                "Focal Length": 50.0}
    if name == "RTFX HDR Alpha Decode":
        return {"Image": hdr_alpha.encode(img)}
    if name == "RTFX Water Reflection":
        # The street as a puddle: the frame mirrored, rippled normals, water below.
        y, x = (np.mgrid[0:size, 0:size].astype(np.float32) + 0.5) / size
        normal = np.zeros((size, size, 3), np.float32)
        normal[..., 0] = 0.08 * np.sin(40.0 * x + 9.0 * y)
        normal[..., 1] = 0.08 * np.cos(33.0 * y - 5.0 * x)
        normal[..., 2] = 1.0
        return {"Image": img, "Reflection": img[::-1].copy(), "Normal": normal,
                "Mask": (y < 0.3).astype(np.float32)}
    return {"Image": img}


def to_display(linear):
    """Linear RGB(A) to what the Standard view shows: sRGB-encoded, clipped to [0, 1],
    opaque."""
    rgb = np.clip(np.nan_to_num(np.asarray(linear, np.float32)[..., :3]), 0.0, 1.0)
    srgb = np.where(rgb <= 0.0031308, rgb * 12.92, 1.055 * rgb ** (1.0 / 2.4) - 0.055)
    out = np.ones(rgb.shape[:2] + (4,), np.float32)
    out[..., :3] = srgb
    return out


def compositor_preview(group, size=SIZE):
    """The group applied to the reference frame: ``(size, size, 4)`` display values."""
    from . import run

    return to_display(run.run_group(group, _inputs(group.name, size), size=(size, size)))


def _swatch_material(group):
    """A material showing the shader group: its shader output when it has one,
    otherwise its first colour output as emission (Fresnel, environments); the
    glare weight as brightness of a striped luminous texture."""
    import bpy

    mat = bpy.data.materials.new(".rtfx-swatch")
    tree = compat.shader_tree(mat)
    nodes, links = tree.nodes, tree.links
    for node in list(nodes):
        nodes.remove(node)
    out = nodes.new("ShaderNodeOutputMaterial")
    node = nodes.new("ShaderNodeGroup")
    node.node_tree = group
    if "Normal Color" in node.inputs:  # water: ripples from a wave texture
        wave = nodes.new("ShaderNodeTexWave")
        wave.wave_type = "RINGS"
        wave.inputs["Scale"].default_value = 3.0
        bump = nodes.new("ShaderNodeMix")
        bump.data_type = "RGBA"
        links.new(wave.outputs["Fac"], bump.inputs[0])
        compat.find_socket(bump.inputs, "A", kind="RGBA").default_value = (0.4, 0.4, 1.0, 1.0)
        compat.find_socket(bump.inputs, "B", kind="RGBA").default_value = (0.6, 0.6, 1.0, 1.0)
        links.new(compat.find_socket(bump.outputs, "Result", kind="RGBA"),
                  node.inputs["Normal Color"])
        node.inputs["Base Color"].default_value = (0.02, 0.12, 0.2, 1.0)
    if "Luminous" in node.inputs:  # glare weight: show the weight itself
        stripes = nodes.new("ShaderNodeTexWave")
        stripes.inputs["Scale"].default_value = 4.0
        links.new(stripes.outputs["Fac"], node.inputs["Luminous"])
        emit = nodes.new("ShaderNodeEmission")
        links.new(node.outputs["Weight"], emit.inputs["Strength"])
        links.new(emit.outputs["Emission"], out.inputs["Surface"])
        return mat
    if "Shader" in node.outputs:
        links.new(node.outputs["Shader"], out.inputs["Surface"])
        return mat
    if "Specular" in node.inputs:  # Fresnel: a red diffuse with a bluish-white sheen
        node.inputs["Specular"].default_value = (0.9, 0.95, 1.0, 1.0)
        node.inputs["Diffuse"].default_value = (0.6, 0.12, 0.05, 1.0)
    colour = next((o for o in node.outputs if o.type == "RGBA"), node.outputs[0])
    emit = nodes.new("ShaderNodeEmission")
    links.new(colour, emit.inputs["Color"])
    links.new(emit.outputs["Emission"], out.inputs["Surface"])
    return mat


def preview_sky(height):
    """A small HDR sky for the swatch of an environment group: ``(height, 2 height, 4)``,
    equirectangular, row 0 at the bottom: a blue gradient above a dark ground, a band
    of warm windows on the horizon and a sun, so that blur is visible at every level."""
    lat = ((np.arange(height) + 0.5) / height - 0.5) * np.pi
    lon = (np.arange(2 * height) + 0.5) / (2 * height) * 2.0 * np.pi
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    sky = np.where(la > 0, 0.2 + 0.8 * np.sin(la), 0.05)[..., None] * np.array([0.4, 0.6, 1.0])
    windows = (np.floor(lo / (2 * np.pi) * 24) % 2 == 0) & (la > 0.0) & (la < 0.1)
    sun = np.cos(la) * np.cos(lo - 2.0) * np.cos(0.6) + np.sin(la) * np.sin(0.6) > np.cos(0.06)
    rgb = sky + windows[..., None] * np.array([3.0, 2.2, 1.0]) + sun[..., None] * 40.0
    return np.concatenate([rgb, np.ones_like(rgb[..., :1])], axis=-1).astype(np.float32)


def _fill_empty_levels(group):
    """Give an environment group's empty level slots (its asset form, built before any
    levels exist) temporary gloss levels of :func:`preview_sky`, so that its swatch
    shows a gloss reflection instead of missing textures. Returns the nodes filled and
    the images made, for :func:`_empty_levels_again`."""
    import bpy

    from .specs import gloss as gloss_spec

    slots = [n for n in group.nodes if n.bl_idname == "ShaderNodeTexEnvironment" and n.image is None]
    if not slots:
        return [], []
    levels = gloss.gloss_mips(preview_sky(gloss_spec.EMPTY_HEIGHT), len(slots), environment=True)
    images = []
    for node, level in zip(slots, levels, strict=False):
        h, w = level.shape[:2]
        image = bpy.data.images.new(".rtfx-swatch-level", w, h, alpha=True, float_buffer=True)
        image.pixels.foreach_set(np.ascontiguousarray(level, np.float32).ravel())
        node.image = image
        images.append(image)
    return slots, images


def _empty_levels_again(slots, images):
    import bpy

    for node in slots:
        node.image = None
    for image in images:
        bpy.data.images.remove(image)


def shader_preview(group, size=SIZE, samples=SWATCH_SAMPLES):
    """The shader group on a sphere under a sky gradient, rendered by Cycles:
    ``(size, size, 4)`` display values."""
    import bmesh
    import bpy

    from ..passes.read import load_pixels

    scene = bpy.data.scenes.new(".rtfx-swatch")
    made = {"mat": _swatch_material(group), "mesh": bpy.data.meshes.new(".rtfx-swatch"),
            "cam": bpy.data.cameras.new(".rtfx-swatch"), "world": bpy.data.worlds.new(".rtfx-swatch"),
            "light": bpy.data.lights.new(".rtfx-swatch", "SUN")}
    objects = []
    slots, level_images = _fill_empty_levels(group)
    folder = tempfile.mkdtemp(prefix="rtfx-swatch-")
    path = os.path.join(folder, "swatch.exr")
    try:
        bm = bmesh.new()
        bmesh.ops.create_uvsphere(bm, u_segments=48, v_segments=24, radius=1.0)
        for face in bm.faces:
            face.smooth = True
        bm.to_mesh(made["mesh"])
        bm.free()
        made["mesh"].materials.append(made["mat"])
        for name, data, loc, rot in (("sphere", made["mesh"], (0, 0, 0), (0, 0, 0)),
                                     ("cam", made["cam"], (0, -4.2, 0.6), (1.43, 0, 0)),
                                     ("sun", made["light"], (0, 0, 3), (0.7, 0.3, 0.5))):
            obj = bpy.data.objects.new(f".rtfx-swatch-{name}", data)
            obj.location, obj.rotation_euler = loc, rot
            scene.collection.objects.link(obj)
            objects.append(obj)
        scene.camera = objects[1]
        made["cam"].lens = 70.0
        made["light"].energy = 3.0
        world = made["world"]
        wtree = compat.shader_tree(world)
        background = next(n for n in wtree.nodes if n.bl_idname == "ShaderNodeBackground")
        coords = wtree.nodes.new("ShaderNodeTexCoord")
        sky = wtree.nodes.new("ShaderNodeTexGradient")
        wtree.links.new(coords.outputs["Generated"], sky.inputs["Vector"])
        ramp = wtree.nodes.new("ShaderNodeValToRGB")
        ramp.color_ramp.elements[0].color = (0.05, 0.04, 0.03, 1.0)
        ramp.color_ramp.elements[1].color = (0.5, 0.7, 1.2, 1.0)
        wtree.links.new(sky.outputs["Fac"], ramp.inputs["Fac"])
        wtree.links.new(ramp.outputs["Color"], background.inputs["Color"])
        scene.world = world
        render = scene.render
        render.engine = "CYCLES"
        scene.cycles.samples = samples
        scene.cycles.device = "CPU"
        scene.cycles.use_denoising = False
        render.resolution_x = render.resolution_y = size
        render.resolution_percentage = 100
        compat.set_exr(render.image_settings, codec="NONE", depth="32")
        render.filepath = path
        bpy.ops.render.render(write_still=True, scene=scene.name)
        return to_display(load_pixels(path))
    finally:
        for obj in objects:
            bpy.data.objects.remove(obj)
        bpy.data.scenes.remove(scene)
        bpy.data.meshes.remove(made["mesh"])
        bpy.data.cameras.remove(made["cam"])
        bpy.data.lights.remove(made["light"])
        bpy.data.worlds.remove(made["world"])
        bpy.data.materials.remove(made["mat"])
        _empty_levels_again(slots, level_images)
        if os.path.exists(path):
            os.remove(path)
        os.rmdir(folder)


def render_preview(group, size=SIZE):
    """What ``group`` does, as ``(size, size, 4)`` display values in [0, 1]."""
    if group.bl_idname == compat.TREE_TYPES[compat.SHADER]:
        return shader_preview(group, size)
    return compositor_preview(group, size)


def store(group, pixels):
    """Make ``pixels`` (``(h, w, 4)`` display values, row 0 at the bottom) the
    group's ID preview."""
    pixels = np.ascontiguousarray(pixels, np.float32)
    h, w = pixels.shape[:2]
    preview = group.preview_ensure()
    preview.image_size = (w, h)
    preview.image_pixels_float.foreach_set(pixels.ravel())
    return preview
