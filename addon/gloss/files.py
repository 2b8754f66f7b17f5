"""Write gloss mip levels as EXR files and load them back as Blender images.

Level ``n`` of ``STEM`` is ``STEM_gloss_NN.exr`` (32-bit float RGBA, ZIP): every file
is written under a temporary name and renamed, so an interrupted run never leaves a
partial level under its final name. Nothing is overwritten unless asked.
"""

import os

import numpy as np

from ..core import gloss

SUFFIX = "_gloss_{:02d}.exr"


def level_paths(folder, stem, count):
    """The file of each of ``count`` levels."""
    return [os.path.join(folder, stem + SUFFIX.format(n)) for n in range(count)]


def is_equirectangular(height, width):
    """An image twice as wide as high is taken for an equirectangular environment."""
    return width == 2 * height


def _rgba(level):
    arr = np.asarray(level, np.float32)
    if arr.ndim == 2:
        arr = arr[..., None]
    h, w, c = arr.shape
    out = np.ones((h, w, 4), np.float32)
    if c == 1:
        out[..., :3] = arr
    else:
        out[..., : min(c, 4)] = arr[..., :4]
    if c < 4:
        out[..., 3] = 1.0
    return out


def build(pixels, folder, stem, *, levels=None, spread=1.0, environment=True,
          overwrite=False):
    """Build the levels of ``pixels`` (``(H, W, C)`` linear, row 0 at the bottom) and
    write them into ``folder``. Alpha is filtered like colour. Returns the paths.
    ValueError (nothing written) when a level file exists and ``overwrite`` is off,
    or for bad settings."""
    from ..passes.write import output_scene, remove_scene, write_image

    mips = gloss.gloss_mips(pixels, levels, spread=spread, environment=environment)
    paths = level_paths(folder, stem, len(mips))
    existing = [p for p in paths if os.path.exists(p)]
    if existing and not overwrite:
        raise ValueError(f"{existing[0]} exists (and {len(existing) - 1} more); "
                         "choose another folder or allow overwriting")
    os.makedirs(folder, exist_ok=True)
    scene = output_scene(paths[0])
    try:
        for level, path in zip(mips, paths, strict=True):
            write_image(_rgba(level), path, scene)
    finally:
        remove_scene(scene)
    return paths


def load(paths):
    """Load level files as Blender images (float EXRs load as linear data), reusing
    and refreshing images already loaded from the same files. Returns them."""
    import bpy

    images = []
    for path in paths:
        image = bpy.data.images.load(os.path.abspath(path), check_existing=True)
        image.reload()
        images.append(image)
    return images


def image_pixels(image):
    """A Blender image's pixels as ``(H, W, C)`` float32 linear, row 0 at the bottom
    (8-bit sRGB images decoded); ValueError when it has none."""
    width, height = image.size
    channels = image.channels
    if width == 0 or height == 0 or channels == 0:
        raise ValueError(f"image {image.name!r} has no pixels (not loaded, or missing file)")
    flat = np.empty(width * height * channels, np.float32)
    image.pixels.foreach_get(flat)
    pixels = flat.reshape(height, width, channels)
    if not image.is_float and image.colorspace_settings.name == "sRGB":
        from ..passes.read import _srgb_to_linear

        pixels = pixels.copy()
        pixels[..., :3] = _srgb_to_linear(pixels[..., :3])
    return pixels


def gloss_environment(image, folder, *, levels=None, spread=1.0, environment=None,
                      overwrite=False, world=None):
    """Build ``image``'s levels into ``folder``, load them and (re)build the ``RTFX
    Gloss Environment`` group for them. With ``world``, make it that World's
    background (its node tree is replaced only when it holds nothing but a
    Background and its output, so a hand-made World is never lost). Returns
    ``(group, paths)``; ValueError with nothing changed for bad settings."""
    from .. import api
    from ..nodes.specs import gloss as spec

    pixels = image_pixels(image)
    h, w = pixels.shape[:2]
    if environment is None:
        environment = is_equirectangular(h, w)
    stem = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in image.name)
    if world is not None:
        _check_world(world)
    paths = build(pixels, folder, stem, levels=levels, spread=spread,
                  environment=environment, overwrite=overwrite)
    images = load(paths)
    group = api.ensure_node_group(spec.NAME, images=[i.name for i in images], height=h,
                                  spread=spread)
    if world is not None:
        _use_in_world(world, group)
    return group, paths


def _plain_world(tree):
    kinds = sorted(n.bl_idname for n in tree.nodes)
    return kinds in ([], ["ShaderNodeOutputWorld"],
                     ["ShaderNodeBackground", "ShaderNodeOutputWorld"])


def _check_world(world):
    from .. import compat

    if not _plain_world(compat.shader_tree(world)):
        raise ValueError(f"world {world.name!r} has its own nodes; add the RTFX Gloss "
                         "Environment group to it by hand")


def _use_in_world(world, group):
    from .. import compat

    tree = compat.shader_tree(world)
    out = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"), None)
    out = out or tree.nodes.new("ShaderNodeOutputWorld")
    bg = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeBackground"), None)
    bg = bg or tree.nodes.new("ShaderNodeBackground")
    node = tree.nodes.new(compat.group_node_type(compat.SHADER))
    node.node_tree = group
    node.inputs["World"].default_value = 1.0
    node.location = (bg.location.x - 250, bg.location.y)
    tree.links.new(node.outputs["Color"], bg.inputs["Color"])
    tree.links.new(bg.outputs["Background"], out.inputs["Surface"])
    return node
