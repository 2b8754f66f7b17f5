"""Python API for scripts and other add-ons; works in a plain ``bpy`` session
without the extension being registered (batch scripts)::

    from addon import api
    group = api.ensure_node_group("RTFX Glare", streaks=4)
    node = api.add_effect(bpy.context.scene, "RTFX Glare", strength=0.8)
    api.remove_effect(bpy.context.scene, node)

:func:`add_effect` wires the effect into the scene's compositor tree after the
Render Layers node and before the output, and enables only the render passes the
effect needs (the Z pass for defocus; the ``rtfx_luminance`` AOV when the glare
weight is used). It records what it changed on the node, so :func:`remove_effect`
restores the tree and the view layer as they were.
"""

import json

from . import compat
from .core import effects
from .core.params import GLARE_WEIGHT_AOV
from .nodes import builder
from .nodes.specs import SHADER_GROUPS, SPECS, VARIANTS
from .nodes.specs import dof as dof_spec
from .nodes.specs import gloss as gloss_spec
from .nodes.specs import haze as haze_spec

GLARE_AOV = GLARE_WEIGHT_AOV
RECORD_KEY = "rtfx_effect"
#: Render pass -> the kind of render-layer output that carries it (and the name the
#: node's record keeps for what it enabled).
PASS_KINDS = {"depth": "depth", "glare_weight": "aov", "normal": "normal"}


def group_names(kind=None):
    """Names of the node groups RTFX can build; ``kind`` ``"compositor"`` or
    ``"shader"`` keeps only those for that tree type."""
    if kind is None:
        return tuple(SPECS)
    return tuple(n for n in SPECS if (n in SHADER_GROUPS) == (kind == compat.SHADER))


def _check_name(name):
    if name not in SPECS:
        raise ValueError(f"unknown RTFX node group {name!r} (known: {', '.join(SPECS)})")


def ensure_node_group(name, **settings):
    """The node group ``name`` built for ``settings`` (the parameters that set its
    structure, e.g. ``streaks=0`` builds no streak branch; others are ignored).
    Idempotent: a current group is returned as is, a stale one rebuilt in place."""
    _check_name(name)
    if name == gloss_spec.NAME and not settings.get("images"):
        existing = builder.find(name)
        if existing is not None and builder.meta(existing).get("images"):
            # Built for level images (gloss-mips, the Image editor operator): adding it
            # from a menu must not empty it; building it for new levels replaces them.
            return existing
    variant = VARIANTS[name](**settings)
    return builder.ensure(SPECS[name](**variant), variant=variant)


def load_encoded_image(path):
    """Load an RGBA8 luminance-in-alpha PNG for ``RTFX HDR Alpha Decode``: as data
    (Non-Color, no sRGB decode) with alpha Channel Packed, so that Blender does not
    multiply RGB by alpha (which would erase every alpha-0 pixel). Returns the image."""
    import bpy

    image = bpy.data.images.load(path, check_existing=False)
    image.colorspace_settings.name = "Non-Color"
    image.alpha_mode = "CHANNEL_PACKED"
    return image


def structural(name):
    """The keyword arguments of :func:`add_effect` for group ``name`` that choose its
    structure and are not sockets: its effect's rows marked ``variant`` and not
    ``socket``, and the keys of the group's variant (``width``, ``levels``, ...)."""
    rows = effects.by_group(name)
    out = set(VARIANTS[name]())
    if rows is not None:
        out |= {p.name for p in rows.params if p.variant}
        out -= {p.name for p in rows.params if p.socket}  # Streaks: a socket too
    return frozenset(out)


def _socket_name(group, key):
    """The group input for ``key``: a row name of the group's effect (``glow_size``)
    or a socket label. Groups without setting rows (HDR alpha, shader groups) also
    take their labels in snake case. A setting that is not on the node is refused."""
    names = [s.name for s in compat.interface_sockets(group, "INPUT")]
    rows = effects.by_group(group.name)
    label = key if key in names else None
    if rows is not None and label is None:
        param = next((p for p in rows.params if p.name == key), None)
        if param is not None and not param.socket:
            raise ValueError(f"{group.name}: {key!r} is a setting of the render path, not an "
                             "input of the node group")
        row = next((r for r in rows.sockets() if r.name == key), None)
        label = row.label if row is not None else None
    elif rows is None and label is None:
        label = next((n for n in names
                      if n.lower().replace(" ", "_").replace("-", "_") == key.lower()), None)
    if label not in names:
        raise ValueError(f"{group.name}: no input {key!r} (inputs: {', '.join(names)})")
    return label


def _render_layers(tree):
    for node in tree.nodes:
        if node.bl_idname == "CompositorNodeRLayers":
            return node, False
    node = tree.nodes.new("CompositorNodeRLayers")
    node.location = (-400, 0)
    return node, True


def _needs(name, settings):
    """Passes the group's effect needs with these settings: {pass: group input}."""
    rows = effects.by_group(name)
    if rows is None:
        return {}
    needed = rows.needs(settings)
    return {p.feed: p.label for p in rows.ports if p.feed in needed}


def _pass_socket(scene, rl, kind):
    view_layer = scene.view_layers[rl.layer] if rl.layer else scene.view_layers[0]
    changed = []
    if kind == "depth":
        if not compat.depth_enabled(view_layer):
            compat.enable_depth(view_layer, True)
            changed.append(["depth", view_layer.name])
        name = "Depth"
    elif kind == "normal":
        if not view_layer.use_pass_normal:
            view_layer.use_pass_normal = True
            changed.append(["normal", view_layer.name])
        name = "Normal"
    else:
        if compat.find_aov(view_layer, GLARE_AOV) is None:
            compat.ensure_aov(view_layer, GLARE_AOV, "VALUE")
            changed.append(["aov", view_layer.name])
        name = GLARE_AOV
    return compat.render_layer_socket(rl, name), changed


def add_effect(scene, name, **inputs):
    """Add the RTFX group ``name`` to ``scene``'s compositor between what feeds the
    output (the Render Layers image in a fresh tree) and the output.

    inputs: socket values by parameter name or label (``strength=0.8``); structural
    settings (``streaks``, ``weight_source="aov"``) choose the variant. Returns the
    group node. Raises ValueError for an unknown group or input.
    """
    _check_name(name)
    if name in SHADER_GROUPS:
        raise ValueError(f"{name} is a shader group for materials, not a compositor effect")
    if name == dof_spec.NAME and "width" not in inputs:  # blur levels for this frame
        inputs["width"] = max(1, scene.render.resolution_x * scene.render.resolution_percentage
                              // 100)
    group = ensure_node_group(name, **inputs)
    skip = structural(name)
    values = {}
    for key, value in inputs.items():
        if key in skip:
            continue
        if key == "sensor_fit" and isinstance(value, str):
            value = dof_spec.sensor_fit_code(value)
        values[_socket_name(group, key)] = value
    made_tree = compat.compositor_tree(scene, create=False) is None
    tree = compat.compositor_tree(scene)
    out = compat.output_socket(tree)
    rl, made_rl = _render_layers(tree)
    record = {"made_render_layers": rl.name if made_rl else "", "passes": [], "source": None,
              "made_tree": made_tree}
    source = out.links[0].from_socket if out.is_linked else rl.outputs["Image"]
    if out.is_linked:
        record["source"] = [source.node.name, source.identifier]
    node = tree.nodes.new(compat.group_node_type(compat.COMPOSITOR))
    node.node_tree = group
    node.location = (source.node.location.x + 250, source.node.location.y)
    tree.links.new(source, node.inputs["Image"])
    tree.links.new(node.outputs["Image"], out)
    for pass_name, socket_name in _needs(name, inputs).items():
        sock, changed = _pass_socket(scene, rl, PASS_KINDS[pass_name])
        record["passes"] += changed
        if sock is not None:
            tree.links.new(sock, node.inputs[socket_name])
    for socket_name, value in values.items():
        node.inputs[socket_name].default_value = value
    if name == haze_spec.NAME and "Time" not in values:
        drive_by_frame(node.inputs["Time"])
    node[RECORD_KEY] = json.dumps(record)
    return node


def drive_by_frame(socket):
    """A driver that keeps ``socket``'s value equal to the scene frame (Heat Haze's
    Time: its ripples move as the animation plays). A simple expression: it runs
    without Python script execution."""
    socket.driver_remove("default_value")
    drv = socket.driver_add("default_value").driver
    drv.type = "SCRIPTED"
    drv.expression = "frame"
    return drv


def remove_effect(scene, node):
    """Undo :func:`add_effect`: relink what fed the effect to what it fed, remove the
    node, disable the passes and AOVs it enabled, remove a Render Layers node it
    added. ``node`` may be the node or its name."""
    tree = compat.compositor_tree(scene, create=False)
    if tree is None:
        raise ValueError(f"scene {scene.name!r} has no compositor tree")
    if isinstance(node, str):
        node = tree.nodes[node]
    record = json.loads(node.get(RECORD_KEY, "{}"))
    inp = node.inputs["Image"]
    source = inp.links[0].from_socket if inp.is_linked else None
    targets = [link.to_socket for link in node.outputs["Image"].links]
    tree.nodes.remove(node)
    if record.get("source") is not None and source is not None:
        for target in targets:
            tree.links.new(source, target)
    for kind, layer in record.get("passes", []):
        view_layer = scene.view_layers[layer]
        if kind == "depth":
            compat.enable_depth(view_layer, False)
        elif kind == "normal":
            view_layer.use_pass_normal = False
        else:
            compat.remove_aov(view_layer, GLARE_AOV)
    made = record.get("made_render_layers")
    if made and made in tree.nodes:
        rl = tree.nodes[made]
        if not any(link.from_node == rl for link in tree.links):
            tree.nodes.remove(rl)
    rest = [n for n in tree.nodes if n != compat.output_node(tree, create=False)]
    if record.get("made_tree") and not rest:
        compat.remove_compositor_tree(scene)


def effect_passes(scene):
    """Which passes RTFX effects in the scene's compositor use, and why:
    a list of ``(pass, node name, group input)``."""
    tree = compat.compositor_tree(scene, create=False)
    rows = []
    if tree is None:
        return rows
    for node in tree.nodes:
        group = getattr(node, "node_tree", None)
        if group is None or not group.name.startswith("RTFX"):
            continue
        for sock in node.inputs:
            if sock.is_linked and sock.links[0].from_node.bl_idname == "CompositorNodeRLayers":
                rows.append((sock.links[0].from_socket.name, node.name, sock.name))
    return rows
