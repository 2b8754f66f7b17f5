"""An effect chain as RTFX node groups in a compositor tree: what the numpy chain
(:func:`addon.core.pipeline.run`) does, built from the groups that are held to the
core in the tests (each within its stated tolerance).

:func:`not_as_nodes` says why a chain item cannot be built (an effect without a
group, a setting no group variant covers, state across frames), :func:`build`
links the groups of a chain from the Render Layers passes to an output socket,
and :func:`own_groups` keeps the file's own RTFX groups out of reach while a
render builds its groups, removing those afterwards.
"""

import contextlib

import bpy

from .. import api, compat
from ..core import pipeline
from ..core.effects import REGISTRY
from .specs import dof as dof_spec
from .specs import glare as glare_spec

#: Settings that are no socket of their group, with the one value at which the
#: group does what the core does (the group has no branch for other values).
FIXED = {
    "glare": {"afterimage": (0.0, "afterimages carry the bright pass across frames; "
                                  "a compositor keeps no state between frames")},
    "dof": {"quality": ("fast", "the node group builds the fast quality only"),
            "blur_lookup": ("exact", "the node group computes the exact circle of "
                                     "confusion, not a lookup table")},
}

#: DOF's octaves are exact 2x2 halvings while their sizes stay even; the group
#: rounds an odd half up to even, which the core does not: with the first octave
#: odd (a side of 2 mod 4) the mean differs by up to 15% (see the group's spec).
DOF_SIDE_MULTIPLE = 4


def not_as_nodes(chain, size=None):
    """Why ``chain`` cannot run as node groups ("" when it can): the first active
    item that has no group, keeps state, or has a setting no variant of its group
    covers. ``size``: the frame's ``(width, height)``, for the DOF octaves."""
    for name, settings in pipeline.active(chain):
        if not REGISTRY.effect(name).group:
            return f"{name} has no node group"
        for key, (value, why) in FIXED.get(name, {}).items():
            if settings[key] != value:
                return f"{name}.{key} = {settings[key]!r}: {why}"
        if name == "heat_haze" and not compat.has_bilinear_map_uv():
            return ("heat_haze: this Blender's Map UV filters anisotropically, so the "
                    "group is close to the core, not equal")
        if name == "glare" and size is not None:
            reason = glare_spec.not_exact(settings, size)
            if reason:
                return reason
        if name == "dof" and size is not None and any(s % DOF_SIDE_MULTIPLE for s in size):
            return (f"dof at {size[0]}x{size[1]}: the node group's octaves match the core "
                    f"only where both sides are multiples of {DOF_SIDE_MULTIPLE}")
    return ""


def _set_sockets(node, name, settings):
    """The group node's setting sockets from the core ``settings`` (rows with a
    socket; one built only for some variants is skipped where it was not built)."""
    for param in REGISTRY.effect(name).params:
        if not param.socket:
            continue
        if param.socket_when and node.inputs.get(param.label) is None:
            continue
        compat.find_socket(node.inputs, param.label).default_value = settings[param.name]


def _group_for(name, settings, width):
    variant = dict(settings)
    if name == "dof":
        variant["width"] = width
    return api.ensure_node_group(REGISTRY.effect(name).group, **variant)


def build(tree, chain, sources, output, *, width, extra=None):
    """Link the active items of ``chain`` as group nodes in ``tree``, from
    ``sources`` (chain pass name -> output socket: ``image`` and the passes
    :func:`addon.core.pipeline.needed_passes` lists, e.g. from
    :func:`render_layer_sources`) to ``output`` (an input socket). ``width``: the
    frame width in pixels (the DOF group's levels). ``extra``: ``{effect: {keyword:
    value}}`` as :func:`addon.core.pipeline.run` takes it (DOF: the camera's sensor
    fit and whether it is orthographic). Returns the group nodes in chain order."""
    reason = not_as_nodes(chain)
    if reason:
        raise ValueError(f"not as node groups: {reason}")
    extra = extra or {}
    image = sources["image"]
    nodes = []
    x = image.node.location.x + 300
    for name, settings in pipeline.active(chain):
        node = tree.nodes.new(compat.group_node_type(compat.COMPOSITOR))
        node.node_tree = _group_for(name, settings, width)
        node.location = (x, 0)
        x += 250
        tree.links.new(image, node.inputs["Image"])
        _set_sockets(node, name, settings)
        if name == "dof":
            given = extra.get("dof", {})
            node.inputs["Sensor Fit"].default_value = dof_spec.sensor_fit_code(
                given.get("sensor_fit", "AUTO"))
            node.inputs["Orthographic"].default_value = bool(given.get("ortho", False))
            tree.links.new(sources["depth"], node.inputs["Depth"])
        if name == "glare":
            source = settings["weight_source"]
            if source == "aov":
                tree.links.new(sources["glare_weight"], node.inputs["Glare Weight"])
            elif source == "alpha":
                split = tree.nodes.new("CompositorNodeSeparateColor")
                split.location = (x - 400, -250)
                tree.links.new(image, split.inputs[0])
                tree.links.new(split.outputs[3], node.inputs["Glare Weight"])
        image = node.outputs["Image"]
        nodes.append(node)
    tree.links.new(image, output)
    return nodes


def render_layer_sources(render_layers, names):
    """``{pass name: output socket}`` of a Render Layers node for the chain passes
    ``names``; RuntimeError naming a pass the layer does not render."""
    from ..passes.enable import PASSES

    out = {"image": render_layers.outputs["Image"]}  # the Combined pass
    for name in names:
        if name == "image":
            continue
        socket = compat.render_layer_socket(render_layers, PASSES[name].socket)
        if socket is None:
            raise RuntimeError(f"the render layer renders no {PASSES[name].socket} pass")
        out[name] = socket
    return out


#: The file's own groups of these names are kept out of reach while RTFX builds its
#: own (``ensure_node_group`` would rebuild a stale one in place).
_OWN_PREFIXES = ("RTFX ", ".RTFX ")
_ASIDE = ".rtfx-aside "


@contextlib.contextmanager
def own_groups():
    """Within the block the file's own RTFX node groups are renamed aside (their
    users keep them: datablocks are referenced, not named), so the groups built
    inside are fresh and the file's are never rebuilt; on exit, also after an
    exception, every node group made inside is removed and the file's get their
    names back."""
    groups = bpy.data.node_groups
    before = set(groups)
    aside = [(g, g.name) for g in groups if g.name.startswith(_OWN_PREFIXES)]
    try:
        for i, (group, name) in enumerate(aside):
            group.name = f"{_ASIDE}{i} {name}"[:63]
        yield
    finally:
        made = [g for g in groups if g not in before]
        # Outer groups first, so that the nested ones they use lose that user.
        for group in sorted(made, key=lambda g: g.name.startswith(".")):
            groups.remove(group)
        for group, name in aside:
            group.name = name
