"""Turn a node-group spec (plain data) into a Blender node group.

A spec is a dict:

``name``      group name (``"RTFX Edges"``).
``kind``      ``"compositor"`` or ``"shader"``.
``version``   integer; bump it when the spec's meaning changes.
``inputs``    list of interface sockets: dicts with ``name``, ``kind`` (``"RGBA"``,
              ``"VALUE"``, ``"INT"``, ``"BOOLEAN"``, ``"VECTOR"``, ``"SHADER"``) and
              optional ``default``, ``min``, ``max``, ``doc``, ``hide_value``.
``outputs``   the same for outputs.
``nodes``     list of ``(key, bl_idname, settings)``; settings is a dict with optional
              ``props`` (RNA properties set as attributes, e.g. Math ``operation``),
              ``options`` (version-dependent options for :func:`compat.set_option`,
              e.g. ``{"interpolation": "BILINEAR"}``), ``values`` (unlinked input
              defaults by socket reference), ``outputs`` (output defaults, as a
              Value node's number), ``group`` (the spec of a nested group, for a
              group node) and ``label``.
``links``     list of ``(from_ref, to_ref)``. A reference is ``"key.Socket"``, with
              ``:KIND`` to choose among same-named sockets (``"mix.A:RGBA"``) or
              ``#n`` for the n-th socket (``"math.#1"``). The group's own sockets are
              ``"in.Name"`` and ``"out.Name"``.
``meta``      optional dict stored on the group (``rtfx_meta``), e.g. the passes
              the group needs.

:func:`ensure` is idempotent: a group of that name built from the same spec (its
hash is stored in the ``rtfx_spec_hash`` custom property) is returned as is; a stale
one is rebuilt and swapped in so that every group node using it keeps its links and
input values; a failure while building removes the partial group and re-raises.
"""

import hashlib
import json

import bpy

from .. import compat

HASH_KEY = "rtfx_spec_hash"
VARIANT_KEY = "rtfx_variant"
META_KEY = "rtfx_meta"
BUILDING_SUFFIX = ".rtfx-building"


class SpecError(ValueError):
    """A spec that cannot be built (unknown node type, socket or reference)."""


def spec_hash(spec, version=None):
    """A stable digest of the spec's data and of the Blender version building it
    (``version``: ``(major, minor)``, default the running one).

    The same spec makes different nodes on different versions (4.5 properties
    where 5.x has menu sockets, which an older Blender drops when it reads the
    group): a group built, or appended from a library written, by another version
    is stale and rebuilt rather than trusted."""
    version = list(bpy.app.version[:2] if version is None else version)
    text = json.dumps([spec, version], sort_keys=True, default=repr)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def find(name):
    return bpy.data.node_groups.get(name)


def is_current(tree, spec):
    return tree is not None and tree.get(HASH_KEY) == spec_hash(spec)


def ensure(spec, *, variant=None):
    """The node group for ``spec``: the existing one when current, otherwise
    built (or rebuilt in place). ``variant`` (a dict) is stored for reference."""
    existing = find(spec["name"])
    if is_current(existing, spec):
        return existing
    tree = build(spec, name=spec["name"] + BUILDING_SUFFIX)
    if variant is not None:
        tree[VARIANT_KEY] = json.dumps(variant, sort_keys=True)
    if existing is not None:
        _swap(existing, tree)
    tree.name = spec["name"]
    return tree


def build(spec, *, name=None):
    """Build ``spec`` into a new group called ``name``; on any error the partial
    group is removed and the error re-raised (as :class:`SpecError` for spec
    mistakes)."""
    kind = spec.get("kind", compat.COMPOSITOR)
    tree = compat.new_tree(name or spec["name"], kind)
    try:
        _fill(tree, spec)
    except Exception:
        bpy.data.node_groups.remove(tree)
        raise
    tree[HASH_KEY] = spec_hash(spec)
    tree[META_KEY] = json.dumps(spec.get("meta", {}), sort_keys=True)
    return tree


def meta(tree):
    """The ``meta`` dict a group was built with ({} for foreign groups)."""
    try:
        return json.loads(tree.get(META_KEY, "{}"))
    except (TypeError, ValueError):
        return {}


def _fill(tree, spec):
    for direction, key in (("INPUT", "inputs"), ("OUTPUT", "outputs")):
        for sock in spec.get(key, ()):
            compat.add_interface_socket(
                tree, sock["name"], direction, sock["kind"],
                default=sock.get("default"), min_value=sock.get("min"),
                max_value=sock.get("max"), description=sock.get("doc", ""),
                hide_value=sock.get("hide_value", False),
            )
    nodes = {
        "in": tree.nodes.new("NodeGroupInput"),
        "out": tree.nodes.new("NodeGroupOutput"),
    }
    for entry in spec.get("nodes", ()):
        key, idname, settings = entry if len(entry) == 3 else (*entry, {})
        if key in nodes:
            raise SpecError(f"{spec['name']}: node key {key!r} used twice")
        try:
            node = tree.nodes.new(idname)
        except RuntimeError as exc:
            raise SpecError(f"{spec['name']}: cannot add node {idname!r}: {exc}") from None
        node.name = key
        if "group" in settings:
            # A nested group, given as its own spec (built first, idempotently):
            # every node write costs time in proportion to the tree's size, so
            # repeated parts are groups of their own, and readable as such.
            node.node_tree = ensure(settings["group"])
        if "image" in settings:
            image = bpy.data.images.get(settings["image"])
            if image is None:
                raise SpecError(f"{spec['name']}: no image {settings['image']!r}")
            node.image = image
        node.label = settings.get("label", "")
        for prop, value in settings.get("props", {}).items():
            setattr(node, prop, value)
        for option, value in settings.get("options", {}).items():
            compat.set_option(node, option, value)
        nodes[key] = node
        for ref, value in settings.get("values", {}).items():
            _socket(nodes, f"{key}.{ref}", "inputs", spec).default_value = value
        for ref, value in settings.get("outputs", {}).items():
            _socket(nodes, f"{key}.{ref}", "outputs", spec).default_value = value
    for src, dst in spec.get("links", ()):
        tree.links.new(
            _socket(nodes, src, "outputs", spec), _socket(nodes, dst, "inputs", spec),
            verify_limits=False,
        )
    _layout(spec, nodes)


def _socket(nodes, ref, side, spec):
    key, _, name = ref.partition(".")
    if key not in nodes or not name:
        raise SpecError(f"{spec['name']}: bad socket reference {ref!r}")
    node = nodes[key]
    # The group's own input node exposes outputs, its output node inputs.
    sockets = getattr(node, side)
    name, _, kind = name.partition(":")
    try:
        if name.startswith("#"):
            return sockets[int(name[1:])]
        return compat.find_socket(sockets, name, kind=kind or None)
    except (KeyError, IndexError, ValueError):
        raise SpecError(f"{spec['name']}: no socket {ref!r}") from None


def _layout(spec, nodes):
    """Place nodes left to right by link depth so the group is readable (computed
    from the spec: asking Blender for a link's nodes is slow in big trees)."""
    incoming = {key: [] for key in nodes}
    for src, dst in spec.get("links", ()):
        incoming[dst.partition(".")[0]].append(src.partition(".")[0])
    depth = {}
    for start in nodes:
        # Iterative depth-first walk: specs can be hundreds of nodes deep.
        stack = [start]
        while stack:
            top = stack[-1]
            pending = [k for k in incoming[top] if k not in depth]
            if pending:
                stack.extend(pending)
                continue
            stack.pop()
            depth[top] = 1 + max((depth[k] for k in incoming[top]), default=-1)
    depth["out"] = max(depth.values(), default=0) + 1
    rows = {}
    for key, node in nodes.items():
        d = depth[key]
        node.location = (d * 220.0, -rows.get(d, 0) * 180.0)
        rows[d] = rows.get(d, 0) + 1


# --- swapping a rebuilt group in ----------------------------------------------------


def _all_trees():
    seen = []
    for tree in bpy.data.node_groups:
        seen.append(tree)
    for coll in (bpy.data.materials, bpy.data.worlds, bpy.data.lights, bpy.data.scenes):
        for owner in coll:
            tree = getattr(owner, "node_tree", None)
            if tree is not None:
                seen.append(tree)
    return seen


def _group_users(group):
    return [
        (tree, node)
        for tree in _all_trees()
        for node in tree.nodes
        if getattr(node, "node_tree", None) == group and node.bl_idname.endswith("Group")
    ]


def _snapshot(tree, node):
    values = {}
    for sock in node.inputs:
        if not sock.is_linked and hasattr(sock, "default_value"):
            value = sock.default_value
            values[sock.name] = tuple(value) if hasattr(value, "__len__") else value
    ins = [(link.from_socket, link.to_socket.name) for link in tree.links
           if link.to_node == node]
    outs = [(link.from_socket.name, link.to_socket) for link in tree.links
            if link.from_node == node]
    return values, ins, outs


def _restore(tree, node, snapshot):
    values, ins, outs = snapshot
    for sock in node.inputs:
        if sock.name in values and hasattr(sock, "default_value"):
            try:
                sock.default_value = values[sock.name]
            except (TypeError, ValueError):
                pass
    for from_socket, name in ins:
        if name in node.inputs:
            tree.links.new(from_socket, node.inputs[name])
    for name, to_socket in outs:
        if name in node.outputs:
            tree.links.new(node.outputs[name], to_socket)


def _swap(old, new):
    """Point every group node using ``old`` at ``new`` (keeping links and values by
    socket name), then delete ``old``."""
    users = [(tree, node, _snapshot(tree, node)) for tree, node in _group_users(old)]
    for tree, node, snap in users:
        node.node_tree = new
        _restore(tree, node, snap)
    if old.users:
        old.user_remap(new)
    bpy.data.node_groups.remove(old)
