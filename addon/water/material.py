"""The ``RTFX Water`` material on a water plane.

Generated texture coordinates span the plane mesh's bounds, the same box the
simulation grid covers, so the images line up without relying on the UV map.
"""

import bpy

from .. import api, compat
from ..nodes.specs import water as water_spec

IMAGE_NODE = "RTFX Water Normal"
HEIGHT_NODE = "RTFX Water Height"
GROUP_NODE = "RTFX Water"


def ensure_group():
    return api.ensure_node_group(water_spec.NAME)


def _image_node(nodes, name, image, location):
    node = nodes.new("ShaderNodeTexImage")
    node.name = node.label = name
    node.image = image
    node.interpolation = "Linear"
    node.extension = "REPEAT"
    node.location = location
    return node


def create(obj):
    """Make the plane's material (first slot) and return it."""
    s = obj.rtfx_water
    group = ensure_group()
    mat = bpy.data.materials.new(f"{obj.name} RTFX Water")
    tree = compat.shader_tree(mat)
    nodes = tree.nodes
    for node in list(nodes):
        nodes.remove(node)
    coords = nodes.new("ShaderNodeTexCoord")
    coords.location = (-700, 0)
    normal = _image_node(nodes, IMAGE_NODE, s.normal_image, (-450, 0))
    height = _image_node(nodes, HEIGHT_NODE, s.height_image, (-450, -300))
    water = nodes.new("ShaderNodeGroup")
    water.name = GROUP_NODE
    water.node_tree = group
    water.location = (-150, 0)
    out = nodes.new("ShaderNodeOutputMaterial")
    out.location = (150, 0)
    links = tree.links
    links.new(coords.outputs["Generated"], normal.inputs["Vector"])
    links.new(coords.outputs["Generated"], height.inputs["Vector"])
    links.new(normal.outputs["Color"], water.inputs["Normal Color"])
    links.new(water.outputs["Shader"], out.inputs["Surface"])
    if obj.data.materials:
        obj.data.materials[0] = mat
    else:
        obj.data.materials.append(mat)
    s.material = mat
    return mat


def set_images(mat, normal, height):
    """Point the material's image nodes at ``normal`` and ``height`` (live
    images or baked sequences)."""
    nodes = mat.node_tree.nodes
    for name, img in ((IMAGE_NODE, normal), (HEIGHT_NODE, height)):
        node = nodes.get(name)
        if node is not None:
            node.image = img


def use_sequence(mat, frame_start, frame_count):
    """Make the image nodes play their sequences: file N shows on scene frame N."""
    for name in (IMAGE_NODE, HEIGHT_NODE):
        node = mat.node_tree.nodes.get(name)
        if node is None or node.image is None:
            continue
        user = node.image_user
        user.frame_start = frame_start
        user.frame_offset = frame_start - 1
        user.frame_duration = frame_count
        user.use_auto_refresh = True


def remove(obj):
    """Take the material off the plane and delete it."""
    s = obj.rtfx_water
    mat = s.material
    if mat is None:
        return
    mats = obj.data.materials
    for i in reversed(range(len(mats))):
        if mats[i] == mat:
            mats.pop(index=i)
    s.material = None
    if mat.name in bpy.data.materials:
        bpy.data.materials.remove(mat)
    group = bpy.data.node_groups.get(water_spec.NAME)
    if group is not None and group.users == 0:  # the last water plane is gone
        bpy.data.node_groups.remove(group)
