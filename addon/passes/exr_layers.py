"""Which channels of an OpenEXR file are the chain's passes (pure Python, no bpy).

Renderers name things differently. What is recognised:

- **beauty** (the ``image`` pass): R, G, B (and A when present) of one layer:
  the root channels (Arnold, Karma, V-Ray, Nuke: a root RGBA beauty plus extra
  layers), Blender's ``<view layer>.Combined``, or a layer or part named ``rgba``
  / ``beauty``. A file with one colour channel (``Y``, or a lone R, G or B, or
  any other lone channel) reads as grey, R = G = B = that channel, as Blender
  shows it; luminance/chroma files (``Y`` with ``RY``/``BY``) are refused.
- **depth**: ``<view layer>.Depth.Z`` (Blender), root ``Z`` (Blender's
  single-layer EXR, most renderers), ``depth.Z``, ``Depth.V`` and any layer
  called depth, and a ``Z`` in a part named after depth (multi-part files).
- **glare weight**: the ``rtfx_luminance`` AOV; **normal**: a ``Normal`` / ``N``
  layer with X, Y, Z.

Choices: ``layer`` (a layer name, Blender view layer name, or multi-part part
name), ``part`` (index or name) and ``view`` (multi-view files). The default is
the first beauty in the ``left`` view when there is one, else the default view.
"""

from dataclasses import dataclass, field

from ..core.params import GLARE_WEIGHT_AOV
from .exr_check import ExrError

_BEAUTY_NAMES = ("rgba", "beauty", "rgb", "combined", "color", "colour")
_DEPTH_NAMES = ("depth", "z")
_NORMAL_NAMES = ("normal", "n", "normals")
_VALUE_CHANNELS = ("Z", "V", "X", "R", "Y", "A")


@dataclass
class Source:
    """Where one pass comes from: ``channels`` of part ``part``; ``rule`` says how
    they make the pass (``rgba``, ``rgb``, ``grey`` for a lone channel,
    ``value``, ``xyz``)."""

    part: int
    channels: list
    rule: str
    label: str = ""


@dataclass
class Selection:
    sources: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    view: str = ""


@dataclass
class _Layer:
    part: int
    part_name: str
    view: str  # "" for every view
    name: str  # the layer name with the view taken out, "" for root channels
    channels: dict  # component -> file channel name

    @property
    def last(self):
        return self.name.rpartition(".")[2].lower()

    def describe(self):
        where = f"part {self.part}" + (f" {self.part_name!r}" if self.part_name else "")
        name = self.name or "root"
        return f"{name} ({','.join(sorted(self.channels))}; {where})"


def layers(exr):
    """The file's channel groups as :class:`_Layer` objects, views separated."""
    out = {}
    for part in exr.parts:
        views = exr.views if part.index == 0 and not exr.multipart else []
        for c in part.channels:
            prefix, _, comp = c.name.rpartition(".")
            view = part.view
            if views:
                head, _, last = prefix.rpartition(".")
                if last in views[1:]:
                    prefix, view = head, last
                elif prefix in views[1:]:
                    prefix, view = "", prefix
                else:
                    view = views[0]
            key = (part.index, view, prefix)
            if key not in out:
                out[key] = _Layer(part.index, part.name, view, prefix, {})
            out[key].channels[comp] = c.name
    return list(out.values())


def views_of(exr):
    found = list(exr.views)
    for part in exr.parts:
        if part.view and part.view not in found:
            found.append(part.view)
    return found


def select(exr, needed, *, layer="", part="", view=""):
    """The :class:`Selection` of the passes ``needed`` (chain pass names) in the
    checked file ``exr``; ExrError names what is missing and lists what is there."""
    path = exr.path
    views = views_of(exr)
    if view and view not in views:
        raise ExrError(f"{path}: --view {view!r}: the file has "
                       + (f"views {', '.join(views)}" if views else "no views"))
    index = _part_index(exr, part) if part != "" else None
    default = exr.parts[index].view if index is not None else ""
    chosen_view = view or default or ("left" if "left" in views else (views[0] if views else ""))
    groups = [g for g in layers(exr) if not g.view or not chosen_view or g.view == chosen_view]
    if index is not None:
        groups = [g for g in groups if g.part == index]
    selection = Selection(view=chosen_view)
    if chosen_view and len(views) > 1:
        selection.notes.append(f"view {chosen_view!r} of {', '.join(views)}")
    beauty = _beauty(exr, groups, layer)
    names = list(needed)
    if "image" in names or not names:
        selection.sources["image"] = _image_source(exr, beauty, groups, layer, selection)
    context = beauty or (groups[0] if groups else None)
    finders = {"depth": _depth, "glare_weight": _aov, "normal": _normal}
    for name in names:
        if name == "image":
            continue
        source = finders[name](groups, context, layer)
        if source is None:
            raise ExrError(f"{path}: no {_WHAT[name]} found, which the chain needs "
                           f"(looked for {_LOOKED[name]}; the file has: {_found(groups)})")
        selection.sources[name] = source
    return selection


_WHAT = {"depth": "depth pass", "glare_weight": f"{GLARE_WEIGHT_AOV} AOV",
         "normal": "normal pass", "image": "colour channels"}
_LOOKED = {
    "depth": "<layer>.Depth.Z, Z, depth.Z, Depth.V, a layer or part named depth",
    "glare_weight": f"<layer>.{GLARE_WEIGHT_AOV}.X or {GLARE_WEIGHT_AOV}.V",
    "normal": "<layer>.Normal.X/Y/Z or N.X/Y/Z",
}


def _found(groups):
    return "; ".join(g.describe() for g in groups) or "no channels in this view"


def _part_index(exr, part):
    text = str(part)
    for p in exr.parts:
        if p.name and p.name == text:
            return p.index
    if text.isascii() and text.isdigit() and int(text) < len(exr.parts):
        return int(text)
    names = ", ".join(f"{p.index} {p.name!r}" if p.name else str(p.index) for p in exr.parts)
    raise ExrError(f"{exr.path}: --part {text!r}: the file has parts {names}")


def _has_rgb(g):
    return all(c in g.channels for c in "RGB")


def _beauty(exr, groups, layer):
    if layer:
        exact = [g for g in groups if _has_rgb(g) and (
            g.name in (layer, f"{layer}.Combined") or (g.part_name == layer and not g.name))]
        if exact:
            return exact[0]
        near = [g for g in groups if g.name == layer or (g.part_name == layer and not g.name)]
        if near:
            return near[0]  # a layer without R, G, B: a lone channel read by the rule
        raise ExrError(f"{exr.path}: --layer {layer!r}: not in the file "
                       f"(it has: {_found(groups)})")
    rgb = [g for g in groups if _has_rgb(g)]

    def rank(g):
        if g.name == "" and not _depth_like(g.part_name):
            return 0 if g.part_name.lower() in ("", *_BEAUTY_NAMES) or \
                g.part_name.lower().startswith(_BEAUTY_NAMES) else 2
        if g.last == "combined":
            return 1 + 2 * (g.name.split(".")[0] == "Composite")
        if g.last in _BEAUTY_NAMES:
            return 2
        return 4

    if rgb:
        return min(rgb, key=lambda g: (rank(g), g.part))
    return None


def _depth_like(name):
    """``depth``, ``Depth``, ``Z``, ``zdepth``, ``VRayZDepth``, ``depth_left`` ..."""
    low = name.lower()
    return low in _DEPTH_NAMES or "depth" in low


def _image_source(exr, beauty, groups, layer, selection):
    path = exr.path
    if beauty is not None and _has_rgb(beauty):
        comps = [beauty.channels[c] for c in "RGB"]
        if "A" in beauty.channels:
            return Source(beauty.part, comps + [beauty.channels["A"]], "rgba", beauty.describe())
        return Source(beauty.part, comps, "rgb", beauty.describe())
    pool = [beauty] if beauty is not None else [g for g in groups if not g.name] or groups
    for g in pool:
        if "Y" in g.channels and ("RY" in g.channels or "BY" in g.channels):
            raise ExrError(f"{path}: luminance/chroma channels (Y, RY, BY) are not read; "
                           "convert the file to RGB first")
        lone = [c for c in g.channels if c != "A"]
        if "Y" in lone or len(lone) == 1:
            name = g.channels["Y" if "Y" in lone else lone[0]]
            selection.notes.append(f"single channel {name!r} read as grey (R = G = B = "
                                   f"{name}), as Blender shows it")
            return Source(g.part, [name] + _alpha(g), "grey", g.describe())
    raise ExrError(f"{path}: no colour channels (R, G, B or Y)"
                   + (f" in layer {layer!r}" if layer else "") + f"; the file has: {_found(groups)}")


def _alpha(g):
    return [g.channels["A"]] if "A" in g.channels else []


def _view_layer(g):
    """Blender's view layer of a ``<view layer>.<pass>`` group ("" otherwise)."""
    return g.name.rpartition(".")[0] if g is not None and "." in g.name else ""


def _value_channel(g):
    for c in _VALUE_CHANNELS:
        if c in g.channels:
            return g.channels[c]
    return next(iter(g.channels.values())) if len(g.channels) == 1 else None


def _pick(groups, context, layer, match):
    """The best group ``match`` accepts: same view layer, then same part, then any."""
    vl = layer or _view_layer(context)
    found = [g for g in groups if match(g)]
    if not found:
        return None

    def rank(g):
        same_layer = 0 if vl and _view_layer(g) == vl else 1
        same_part = 0 if context is not None and g.part == context.part else 1
        return (same_layer, same_part, g.part)

    return min(found, key=rank)


def _depth(groups, context, layer):
    def match(g):
        if g.name == "" and "Z" in g.channels:
            return True
        if g.name == "" and _depth_like(g.part_name) and _value_channel(g):
            return True
        return _depth_like(g.last) and _value_channel(g) is not None

    g = _pick(groups, context, layer, match)
    if g is None:
        return None
    name = g.channels["Z"] if "Z" in g.channels else _value_channel(g)
    return Source(g.part, [name], "value", g.describe())


def _aov(groups, context, layer):
    g = _pick(groups, context, layer,
              lambda g: g.name.rpartition(".")[2] == GLARE_WEIGHT_AOV and _value_channel(g))
    return None if g is None else Source(g.part, [_value_channel(g)], "value", g.describe())


def _normal(groups, context, layer):
    def xyz(g):
        for comps in ("XYZ", "RGB", "xyz"):
            if all(c in g.channels for c in comps):
                return [g.channels[c] for c in comps]
        return None

    g = _pick(groups, context, layer, lambda g: g.last in _NORMAL_NAMES and xyz(g))
    return None if g is None else Source(g.part, xyz(g), "xyz", g.describe())
