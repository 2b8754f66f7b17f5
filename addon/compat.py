"""The one place where Blender 4.5 LTS and 5.x differ for RTFX.

Everything else in RTFX calls these functions instead of checking
``bpy.app.version``. What differs:

- The scene's compositor tree: 4.5 has ``scene.use_nodes`` + ``scene.node_tree``
  with a Composite node; 5.0-5.2 assign a node group to
  ``scene.compositing_node_group`` whose Group Output has an Image socket; 5.3 keeps
  a stack of compositor effects (``scene.compositor_effects``), each with a node
  group, and deprecates ``compositing_node_group`` (the active effect's group).
- Shader trees: 4.5 creates a material's or world's tree on ``use_nodes = True``;
  5.x always has one and deprecates ``use_nodes`` (:func:`shader_tree`).
- Node options: many are RNA properties in 4.5 and menu input sockets in 5.x
  (Glare type/quality, Scale type, Translate interpolation/extension, Filter type,
  Set Alpha mode). :func:`set_option` takes one canonical key and an upper-case
  value (``"BILINEAR"``) and writes whichever form the running Blender has.
- A few socket names (Filter ``Fac`` -> ``Factor``): :func:`find_socket`.
- The Blur node's circular (non-separable) filter: 4.5 draws a disc only with its
  ``use_bokeh`` property set as well as the Separable socket off (the socket alone
  gives a square); 5.x has the socket only (option ``"blur_disc"``).
- The Bokeh Blur node with a Bokeh Image: on 5.x a point spreads into the Bokeh
  Image's polygon with circumradius Size + 1/2 px (Size truncated to a whole
  number); on 4.5 Size is relative to the image (about Size x the larger side /
  102.4 px, no larger than at Size 10), and one 640x360 blur of Size 5 costs 14-18 s
  (5.x: 0.1 s): :func:`bokeh_blur_radius`, :data:`HAS_USABLE_BOKEH_BLUR`.
- Multilayer EXR: ``file_format = 'OPEN_EXR_MULTILAYER'`` (4.5) vs
  ``media_type = 'MULTI_LAYER_IMAGE'`` (5.x).
"""

import contextlib
import math

import bpy

VERSION = tuple(bpy.app.version)
#: True on Blender 5.0 and later (compositor trees are node groups; options are sockets).
IS_5X = VERSION >= (5, 0, 0)
#: True where the scene has a stack of compositor effects (5.3 and later).
HAS_EFFECT_STACK = "compositor_effects" in bpy.types.Scene.bl_rna.properties

COMPOSITOR = "compositor"
SHADER = "shader"
TREE_TYPES = {COMPOSITOR: "CompositorNodeTree", SHADER: "ShaderNodeTree"}
GROUP_NODE_TYPES = {COMPOSITOR: "CompositorNodeGroup", SHADER: "ShaderNodeGroup"}

#: Canonical option key -> (4.5 property name, 5.x menu socket name).
OPTIONS = {
    "interpolation": ("interpolation", "Interpolation"),
    "scale_type": ("space", "Type"),
    "frame_type": ("frame_method", "Frame Type"),
    "filter_type": ("filter_type", "Type"),
    "glare_type": ("glare_type", "Type"),
    "quality": ("quality", "Quality"),
    "alpha_mode": ("mode", "Type"),
    "map_uv_filter": ("filter_type", "Interpolation"),
}

#: Upper-case identifiers whose 5.x menu item is not simply their title case.
_MENU_NAMES = {"APPLY": "Apply Mask", "REPLACE_ALPHA": "Replace Alpha"}

#: Socket names renamed between versions: name used in specs -> older names.
SOCKET_ALIASES = {"Factor": ("Fac",)}

#: Translate/Scale edge handling. 4.5 has no "extend": outside samples read zero.
EXTENSIONS = ("CLIP", "EXTEND", "REPEAT")


def menu_name(value):
    """The 5.x menu item name for an upper-case option identifier."""
    return _MENU_NAMES.get(value, value.replace("_", " ").title())


def set_option(node, key, value):
    """Set a node option given as canonical ``key`` and upper-case ``value``.

    Works whether the running Blender keeps the option as a property (4.5) or as a
    menu input socket (5.x). Raises ValueError for an unknown key.
    """
    if key in ("extension_x", "extension_y"):
        return set_extension(node, **{key[len("extension_") :]: value})
    if key == "blur_disc":
        return set_blur_disc(node, value)
    if key not in OPTIONS:
        raise ValueError(f"unknown node option {key!r} (known: {', '.join(OPTIONS)})")
    if key == "map_uv_filter" and not IS_5X and value == "BILINEAR":
        value = "ANISOTROPIC"  # 4.5's Map UV filters only as nearest or anisotropic (EWA)
    prop, socket = OPTIONS[key]
    if hasattr(node, prop) and not (IS_5X and socket in node.inputs):
        setattr(node, prop, value)
    else:
        node.inputs[socket].default_value = menu_name(value)


def set_extension(node, *, x=None, y=None):
    """Edge handling of a Translate/Scale/Transform node per axis: ``"CLIP"``
    (outside is zero), ``"EXTEND"`` (repeat the border texel; 5.x only, 4.5 falls
    back to clip) or ``"REPEAT"`` (tile)."""
    for value in (x, y):
        if value is not None and value not in EXTENSIONS:
            raise ValueError(f"extension: must be one of {EXTENSIONS}, got {value!r}")
    if "Extension X" in node.inputs:
        if x is not None:
            node.inputs["Extension X"].default_value = menu_name(x)
        if y is not None:
            node.inputs["Extension Y"].default_value = menu_name(y)
        return
    if hasattr(node, "wrap_axis"):
        wx = x == "REPEAT" if x is not None else node.wrap_axis in ("XAXIS", "BOTH")
        wy = y == "REPEAT" if y is not None else node.wrap_axis in ("YAXIS", "BOTH")
        node.wrap_axis = {(False, False): "NONE", (True, False): "XAXIS",
                          (False, True): "YAXIS", (True, True): "BOTH"}[(wx, wy)]


def set_blur_disc(node, on=True):
    """Make a Blur node's filter circular (``on``: a disc or ellipse of the node's
    Size, the pixels with ``(x / Sx)**2 + (y / Sy)**2 <= 1`` for the Flat type, the
    same on 4.5 and 5.x) or separable (a rectangle)."""
    on = bool(on) and on != "OFF"
    node.inputs["Separable"].default_value = not on
    if hasattr(node, "use_bokeh"):
        node.use_bokeh = on


#: Translate's "extend" edge handling (the border texel repeated outside the image):
#: 5.x. On 4.5 outside samples read zero, so an image cannot be put on a larger grid
#: with its edge pixels repeated.
HAS_EXTEND = IS_5X

#: Blender's Bokeh Blur node is fast enough to blur a frame per depth layer (5.x; on
#: 4.5 one 640x360 blur of Size 5 costs 14-18 s, more than Defocus on the frame).
HAS_USABLE_BOKEH_BLUR = IS_5X


def bokeh_blur_radius(size, side):
    """Circumradius in px of the polygon a point spreads into through the Bokeh Blur
    node with Size ``size`` on an image whose larger side is ``side`` px (measured by
    a point's spread, tests/blender/test_dof_bokeh_group.py)."""
    if IS_5X:
        return math.floor(size) + 0.5
    return min(size, 10.0) * side / 102.4


def bokeh_blur_size(radius):
    """The Bokeh Blur node's Size for a polygon of circumradius ``radius`` px, where
    Bokeh Blur is usable (:data:`HAS_USABLE_BOKEH_BLUR`; there Size is in pixels and
    whole)."""
    if not HAS_USABLE_BOKEH_BLUR:
        raise ValueError("Bokeh Blur is not used on this Blender (too slow)")
    return max(0.0, radius - 0.5)


def has_extend():
    """True when Translate can clamp to the border texel (5.x)."""
    return IS_5X


def has_bilinear_map_uv():
    """True when Map UV samples bilinearly (5.x; 4.5 has nearest or anisotropic)."""
    return IS_5X


def find_socket(sockets, name, *, kind=None):
    """The enabled socket called ``name`` (or an older alias) among ``sockets``.

    kind: optional socket type (``"RGBA"``, ``"VALUE"``, ``"VECTOR"``...) to choose
    between same-named sockets such as the Mix node's A/B per data type.
    Raises KeyError naming the node when there is none.
    """
    names = (name, *SOCKET_ALIASES.get(name, ()))
    for candidate in names:
        for sock in sockets:
            if sock.name != candidate or not getattr(sock, "enabled", True):
                continue
            if kind is None or sock.type == kind:
                return sock
    # A socket hidden by the node's mode is still a valid link target by index.
    for candidate in names:
        for sock in sockets:
            if sock.name == candidate and (kind is None or sock.type == kind):
                return sock
    owner = sockets[0].node.name if len(sockets) else "?"
    raise KeyError(f"node {owner!r} has no socket {name!r}")


# --- node groups ---------------------------------------------------------------


def new_tree(name, kind=COMPOSITOR):
    """A new, empty node group of ``kind`` (``"compositor"`` or ``"shader"``)."""
    return bpy.data.node_groups.new(name, TREE_TYPES[kind])


def tree_kind(tree):
    for kind, idname in TREE_TYPES.items():
        if tree.bl_idname == idname:
            return kind
    raise ValueError(f"{tree.name!r}: not a compositor or shader tree ({tree.bl_idname})")


def group_node_type(kind):
    return GROUP_NODE_TYPES[kind]


#: Interface socket kinds used by RTFX specs -> Blender socket types.
SOCKET_TYPES = {
    "RGBA": "NodeSocketColor",
    "VALUE": "NodeSocketFloat",
    "INT": "NodeSocketInt",
    "BOOLEAN": "NodeSocketBool",
    "VECTOR": "NodeSocketVector",
    "SHADER": "NodeSocketShader",
}


def add_interface_socket(tree, name, in_out, kind, *, default=None, min_value=None,
                         max_value=None, description="", hide_value=False):
    """Add one input or output (``in_out`` ``"INPUT"``/``"OUTPUT"``) to a group's
    interface, with its default, range and tooltip."""
    item = tree.interface.new_socket(
        name, description=description, in_out=in_out, socket_type=SOCKET_TYPES[kind]
    )
    if min_value is not None and hasattr(item, "min_value"):
        item.min_value = min_value
    if max_value is not None and hasattr(item, "max_value"):
        item.max_value = max_value
    if default is not None and hasattr(item, "default_value"):
        if kind == "RGBA" and len(default) == 3:
            default = (*default, 1.0)
        item.default_value = default
    if hide_value and hasattr(item, "hide_value"):
        item.hide_value = True
    return item


def interface_sockets(tree, in_out):
    """The group's interface sockets of one direction, in order."""
    return [
        item for item in tree.interface.items_tree
        if item.item_type == "SOCKET" and item.in_out == in_out
    ]


# --- the scene's compositor tree -------------------------------------------------


def _scene_group(scene):
    if HAS_EFFECT_STACK:
        effect = scene.compositor_effects.active
        return effect.node_group if effect is not None else None
    return scene.compositing_node_group


def _set_scene_group(scene, tree):
    if not HAS_EFFECT_STACK:
        scene.compositing_node_group = tree
        return
    effects = scene.compositor_effects
    effect = effects.active
    if tree is None:
        if effect is not None:
            effects.remove(effect)
        return
    if effect is None:
        effect = effects.new(name=tree.name)
    effect.node_group = tree


def compositor_tree(scene, *, create=True):
    """The scene's compositor node tree (None when it has none and not ``create``).

    A new tree is empty apart from its output (no Render Layers node)."""
    if IS_5X:
        tree = _scene_group(scene)
        if tree is None and create:
            tree = new_tree(f"{scene.name} Compositing", COMPOSITOR)
            _set_scene_group(scene, tree)
        if tree is not None:
            output_socket(tree)
        return tree
    if not scene.use_nodes and not create:
        return None
    if not scene.use_nodes:
        fresh = scene.node_tree is None
        scene.use_nodes = True
        if fresh:
            # use_nodes adds Render Layers + Composite; start from the output only.
            for node in list(scene.node_tree.nodes):
                if node.bl_idname != "CompositorNodeComposite":
                    scene.node_tree.nodes.remove(node)
    output_socket(scene.node_tree)
    return scene.node_tree


def remove_compositor_tree(scene):
    """Undo :func:`compositor_tree`'s creation: the scene has no compositor again."""
    if IS_5X:
        tree = _scene_group(scene)
        _set_scene_group(scene, None)
        if tree is not None and tree.users == 0:
            bpy.data.node_groups.remove(tree)
    else:
        scene.use_nodes = False


def scene_compositor(scene):
    """The scene's own compositor tree when it has one that runs on render (4.5:
    ``use_nodes``; 5.x: an assigned group or, on 5.3, the active effect's), else
    None. Changes nothing on the scene."""
    if IS_5X:
        tree = _scene_group(scene)
    else:
        tree = scene.node_tree if scene.use_nodes else None
    return tree if tree is not None and len(tree.nodes) else None


def shader_tree(block):
    """The shader node tree of a material, world or light, created if needed
    (4.5 makes it on ``use_nodes``; 5.x always has one)."""
    if block.node_tree is None:
        block.use_nodes = True
    return block.node_tree


def output_node(tree, *, create=True):
    """The node that receives the final composite: Composite (4.5) or the active
    Group Output with an Image socket (5.x)."""
    if IS_5X:
        if not any(s.name == "Image" for s in interface_sockets(tree, "OUTPUT")):
            add_interface_socket(tree, "Image", "OUTPUT", "RGBA")
        nodes = [n for n in tree.nodes if n.bl_idname == "NodeGroupOutput"]
        active = [n for n in nodes if getattr(n, "is_active_output", False)]
        if active or nodes:
            return (active or nodes)[0]
        if not create:
            return None
        node = tree.nodes.new("NodeGroupOutput")
        node.location = (600, 0)
        return node
    nodes = [n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"]
    if nodes:
        return nodes[0]
    if not create:
        return None
    node = tree.nodes.new("CompositorNodeComposite")
    node.location = (600, 0)
    return node


def output_socket(tree):
    """The input socket whose image is the scene's composite."""
    node = output_node(tree)
    if IS_5X:
        return find_socket(node.inputs, "Image")
    return node.inputs["Image"]


def render_layer_socket(node, name):
    """A Render Layers output by pass name (``"Image"``, ``"Depth"``, an AOV name),
    or None when that pass is not enabled."""
    for sock in node.outputs:
        if sock.name == name and getattr(sock, "enabled", True):
            return sock
    return None


# --- render passes and output formats -------------------------------------------


def enable_depth(view_layer, on=True):
    view_layer.use_pass_z = on


def depth_enabled(view_layer):
    return bool(view_layer.use_pass_z)


def find_aov(view_layer, name):
    for aov in view_layer.aovs:
        if aov.name == name:
            return aov
    return None


def ensure_aov(view_layer, name, kind="VALUE"):
    """The view layer's AOV called ``name``, added (``kind`` VALUE or COLOR) if missing."""
    aov = find_aov(view_layer, name)
    if aov is None:
        aov = view_layer.aovs.add()
        aov.name = name
        aov.type = kind
    return aov


def remove_aov(view_layer, name):
    aov = find_aov(view_layer, name)
    if aov is not None:
        view_layer.aovs.remove(aov)


def set_exr(image_settings, *, multilayer=False, codec="NONE", depth="32"):
    """Choose (multilayer) OpenEXR output with ``codec`` and ``depth`` bits."""
    if IS_5X:
        image_settings.media_type = "MULTI_LAYER_IMAGE" if multilayer else "IMAGE"
        image_settings.file_format = "OPEN_EXR_MULTILAYER" if multilayer else "OPEN_EXR"
    else:
        image_settings.file_format = "OPEN_EXR_MULTILAYER" if multilayer else "OPEN_EXR"
    image_settings.color_depth = depth
    image_settings.exr_codec = codec
    if hasattr(image_settings, "color_mode"):
        image_settings.color_mode = "RGBA"


def is_multilayer(image_settings):
    if IS_5X:
        return image_settings.media_type == "MULTI_LAYER_IMAGE"
    return image_settings.file_format == "OPEN_EXR_MULTILAYER"



# --- a temporary compositor tree for a render -----------------------------------

#: Nodes of a 4.5 scene tree that write or show images on their own.
_SIDE_OUTPUTS = ("CompositorNodeOutputFile", "CompositorNodeViewer")


@contextlib.contextmanager
def temporary_compositor(scene):
    """A compositor tree that ``scene`` runs on render instead of its own, for the
    duration of the block; yields ``(tree, outputs)``: the tree to fill and the
    input sockets to link the final image into. On exit, also after an exception,
    the scene runs its own tree again and nothing made inside remains.

    5.0-5.2: a new group assigned to ``compositing_node_group`` (the scene's own
    group is not touched). 5.3: a new effect on the stack, the others' Enable for
    Render off meanwhile. 4.5, where the scene owns one tree: the nodes are added to
    it, the Composite nodes fed from the block's image and the File Output and
    Viewer nodes muted; afterwards the added nodes are removed and the links, mutes
    and Use Nodes restored (a scene that had no tree keeps the default one Use Nodes
    creates, unused)."""
    if not IS_5X:
        with _temporary_45(scene) as made:
            yield made
        return
    tree = new_tree(".rtfx-render", COMPOSITOR)
    try:
        out = output_socket(tree)
        if not HAS_EFFECT_STACK:
            own = scene.compositing_node_group
            scene.compositing_node_group = tree
            try:
                yield tree, [out]
            finally:
                scene.compositing_node_group = own
            return
        effects = scene.compositor_effects
        active = effects.active
        enabled = [(effect, effect.enable_for_render) for effect in effects]
        ours = None
        try:
            for effect, _ in enabled:
                effect.enable_for_render = False
            ours = effects.new(name=tree.name)
            ours.node_group = tree
            ours.enable_for_render = True
            yield tree, [out]
        finally:
            if ours is not None:
                effects.remove(ours)
            for effect, on in enabled:
                effect.enable_for_render = on
            if active is not None:
                effects.active = active
    finally:
        bpy.data.node_groups.remove(tree)


@contextlib.contextmanager
def _temporary_45(scene):
    use_nodes = scene.use_nodes
    scene.use_nodes = True
    tree = scene.node_tree
    before = {node.name for node in tree.nodes}
    composites = [n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"]
    feeds = [(n.name, n.inputs["Image"].links[0].from_node.name,
              n.inputs["Image"].links[0].from_socket.identifier)
             for n in composites if n.inputs["Image"].is_linked]
    muted = [(n.name, n.mute) for n in tree.nodes if n.bl_idname in _SIDE_OUTPUTS]
    try:
        for name, _ in muted:
            tree.nodes[name].mute = True
        if not composites:
            composites = [tree.nodes.new("CompositorNodeComposite")]
        yield tree, [n.inputs["Image"] for n in composites]
    finally:
        for node in [n for n in tree.nodes if n.name not in before]:
            tree.nodes.remove(node)
        for name, from_node, identifier in feeds:
            source = next(s for s in tree.nodes[from_node].outputs if s.identifier == identifier)
            tree.links.new(source, tree.nodes[name].inputs["Image"])
        for name, mute in muted:
            tree.nodes[name].mute = mute
        scene.use_nodes = use_nodes
