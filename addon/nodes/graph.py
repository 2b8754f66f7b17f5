"""A small writer for node-group specs (see :mod:`builder` for the format).

Spec modules describe their nodes with these calls; the result of
:meth:`Graph.spec` is plain data (dicts, lists, strings and numbers) that the
builder turns into nodes and that hashes stably. A socket argument is either a
reference string (``"in.Image"``, ``"math3.Value"``) or a number / tuple, which
becomes the input's unlinked value.

The graph of an effect's group is made with that effect (``Graph(effect=...)``): its
inputs are then asked for by row name, ``g.param("glow_size")``, so a renamed label
follows the table and a wrong name fails while the group is built; and
:func:`interface` makes the group's inputs from the same rows.
"""

from ..core.params import Param, Port

#: Options of a Scale node that resizes to absolute pixels and, when it magnifies,
#: repeats the border texel (the numpy core's clamp-to-edge upsample).
SCALE_ABSOLUTE = {"scale_type": "ABSOLUTE", "interpolation": "BILINEAR",
                  "extension_x": "EXTEND", "extension_y": "EXTEND"}


def _is_ref(value):
    return isinstance(value, str)


class Graph:
    def __init__(self, kind="compositor", *, effect=None):
        self.kind = kind
        self.effect = effect
        self.nodes = []
        self.links = []
        self.count = {}

    def param(self, name):
        """The group input of the effect's row ``name`` (a setting or a port), as a
        reference; a ValueError naming ``name`` when the group has no such socket."""
        if self.effect is None:
            raise ValueError(f"param({name!r}): this graph was made without an effect")
        return f"in.{self.effect.socket(name).label}"

    # --- generic ----------------------------------------------------------------
    def node(self, idname, inputs=None, *, props=None, options=None, label="", key=None):
        """Add a node; ``inputs`` maps socket references (``"Image"``, ``"A:RGBA"``,
        ``"#1"``) to a reference or a value. Returns the node key."""
        if key is None:
            stem = idname.replace("CompositorNode", "").replace("ShaderNode", "").lower()
            self.count[stem] = self.count.get(stem, 0) + 1
            key = f"{stem}{self.count[stem]}"
        settings = {}
        if props:
            settings["props"] = dict(props)
        if options:
            settings["options"] = dict(options)
        if label:
            settings["label"] = label
        values = {}
        for sock, src in (inputs or {}).items():
            if src is None:
                continue
            if _is_ref(src):
                self.links.append((src, f"{key}.{sock}"))
            else:
                values[sock] = list(src) if isinstance(src, tuple) else src
        if values:
            settings["values"] = values
        self.nodes.append((key, idname, settings))
        return key

    def group(self, spec, inputs=None, *, label=""):
        """A group node running the nested group ``spec``; returns its key."""
        idname = "ShaderNodeGroup" if self.kind == "shader" else "CompositorNodeGroup"
        key = self.node(idname, inputs, label=label or spec["name"].lstrip("."))
        self.nodes[-1][2]["group"] = spec
        return key

    def link(self, src, dst):
        self.links.append((src, dst))

    # --- maths ------------------------------------------------------------------
    def math(self, op, a, b=None, c=None, *, clamp=False, label=""):
        inputs = {"#0": a}
        if b is not None:
            inputs["#1"] = b
        if c is not None:
            inputs["#2"] = c
        props = {"operation": op}
        if clamp:
            props["use_clamp"] = True
        key = self.node("ShaderNodeMath", inputs, props=props, label=label)
        return f"{key}.Value"

    def add(self, a, b):
        return self.math("ADD", a, b)

    def mul(self, a, b):
        return self.math("MULTIPLY", a, b)

    def sub(self, a, b):
        return self.math("SUBTRACT", a, b)

    def div(self, a, b):
        return self.math("DIVIDE", a, b)

    def max(self, a, b):
        return self.math("MAXIMUM", a, b)

    def min(self, a, b):
        return self.math("MINIMUM", a, b)

    def sanitize(self, value, *, low=-65504.0, high=65504.0):
        """NaN to max(low, 0), -Inf to ``low``, +Inf and huge values to ``high``.

        The constant goes first: Blender's Maximum/Minimum return their first operand
        when a comparison with NaN fails, so ``max(0, NaN)`` is 0."""
        if low < 0.0:
            # max(0, x) + min(0, x) is x, and 0 for NaN.
            value = self.add(self.max(0.0, value), self.min(0.0, value))
        return self.min(high, self.max(low, value))

    def vmath(self, op, a, b=None, *, scale=None):
        """Vector Math on RGB (colours convert to vectors and back with alpha 1):
        one node for three channels. Returns the Vector (or Value, for DOT_PRODUCT)."""
        inputs = {"#0": a}
        if b is not None:
            inputs["#1"] = b
        if scale is not None:
            inputs["Scale"] = scale
        key = self.node("ShaderNodeVectorMath", inputs, props={"operation": op})
        return f"{key}.Value" if op in ("DOT_PRODUCT", "LENGTH", "DISTANCE") else f"{key}.Vector"

    def vsanitize(self, rgb, *, low=-65504.0, high=65504.0):
        """:meth:`sanitize` for the three channels at once."""
        zero = (0.0, 0.0, 0.0)
        if low < 0.0:
            rgb = self.vmath("ADD", self.vmath("MAXIMUM", zero, rgb),
                             self.vmath("MINIMUM", zero, rgb))
        return self.vmath("MINIMUM", (high,) * 3, self.vmath("MAXIMUM", (low,) * 3, rgb))

    def sum(self, refs):
        refs = list(refs)
        out = refs[0]
        for ref in refs[1:]:
            out = self.add(out, ref)
        return out

    # --- colour -----------------------------------------------------------------
    def separate(self, image):
        if self.kind == "shader":
            key = self.node("ShaderNodeSeparateColor", {"Color": image})
        else:
            key = self.node("CompositorNodeSeparateColor", {"Image": image})
        return tuple(f"{key}.{c}" for c in ("Red", "Green", "Blue", "Alpha"))[
            : 3 if self.kind == "shader" else 4
        ]

    def combine(self, r, g, b, a=1.0):
        if self.kind == "shader":
            key = self.node("ShaderNodeCombineColor", {"Red": r, "Green": g, "Blue": b})
            return f"{key}.Color"
        key = self.node("CompositorNodeCombineColor",
                        {"Red": r, "Green": g, "Blue": b, "Alpha": a})
        return f"{key}.Image"

    def mix(self, a, b, fac=1.0, *, blend="MIX", clamp=False):
        """Colour Mix (``ShaderNodeMix`` in RGBA mode, in both tree kinds)."""
        props = {"data_type": "RGBA", "blend_type": blend}
        if clamp:
            props["clamp_result"] = True
        key = self.node("ShaderNodeMix", {"Factor:VALUE": fac, "A:RGBA": a, "B:RGBA": b},
                        props=props)
        return f"{key}.Result:RGBA"

    def value(self, v, label=""):
        key = self.node("ShaderNodeValue", label=label)
        # A Value node's number is its output's default value.
        self.nodes[-1][2]["outputs"] = {"Value": v}
        return f"{key}.Value"

    # --- images (compositor) ----------------------------------------------------
    def set_alpha(self, image, alpha):
        """``image`` with its alpha replaced by ``alpha`` (Set Alpha, Replace Alpha)."""
        key = self.node("CompositorNodeSetAlpha", {"Image": image, "Alpha": alpha},
                        options={"alpha_mode": "REPLACE_ALPHA"})
        return f"{key}.Image"

    def translate(self, image, x, y, *, extension="EXTEND", interpolation="BILINEAR"):
        key = self.node(
            "CompositorNodeTranslate", {"Image": image, "X": x, "Y": y},
            options={"interpolation": interpolation, "extension_x": extension,
                     "extension_y": extension},
        )
        return f"{key}.Image"

    def scale(self, image, x=1.0, y=1.0, *, mode="RELATIVE", interpolation="BILINEAR"):
        key = self.node(
            "CompositorNodeScale", {"Image": image, "X": x, "Y": y},
            options={"scale_type": mode, "interpolation": interpolation,
                     "extension_x": "EXTEND", "extension_y": "EXTEND"},
        )
        return f"{key}.Image"

    # --- the spec ---------------------------------------------------------------
    def spec(self, name, *, version, inputs, outputs, meta=None):
        return {
            "name": name,
            "kind": self.kind,
            "version": version,
            "inputs": list(inputs),
            "outputs": list(outputs),
            "nodes": list(self.nodes),
            "links": list(self.links),
            "meta": dict(meta or {}),
        }


def socket(name, kind="VALUE", *, default=None, min=None, max=None, doc="", hide_value=False):
    """One interface socket entry of a spec."""
    out = {"name": name, "kind": kind}
    for k, v in (("default", default), ("min", min), ("max", max)):
        if v is not None:
            out[k] = v
    if doc:
        out["doc"] = doc
    if hide_value:
        out["hide_value"] = True
    return out


def param_socket(param: Param, *, default=None, low=None, high=None, doc=None):
    """An interface input made from a parameter-table row: its label, range, default
    and tooltip (:meth:`Param.describe`). Booleans and enums become int/bool sockets.
    ``default``, ``low``, ``high`` and ``doc`` replace the row's where a variant of the
    group narrows the range (the tooltip then says so)."""
    kind = {"float": "VALUE", "int": "INT", "bool": "BOOLEAN"}.get(param.kind, "INT")
    value = param.default if default is None else default
    if param.kind == "bool":
        value = bool(value)
    lo = param.min
    hi = param.max
    if param.choices and param.kind == "int":
        lo, hi = min(param.choices), max(param.choices)
    lo, hi = (lo if low is None else low), (hi if high is None else high)
    return socket(param.label, kind, default=value, min=lo, max=hi,
                  doc=param.describe() if doc is None else doc)


def port_socket(port: Port):
    """An interface input made from a :class:`~addon.core.params.Port` row."""
    return socket(port.label, port.kind, default=port.default, min=port.min, max=port.max,
                  doc=port.doc)


def interface(effect, variant=None, **instead):
    """The inputs of ``effect``'s group built for ``variant``: one socket per row of
    ``effect.sockets(variant)``, in order; ``instead`` maps a row name to the socket
    entry to use for it (a range that depends on the variant)."""
    unknown = set(instead) - {r.name for r in effect.sockets(variant)}
    if unknown:
        raise ValueError(f"{effect.group}: no socket row {sorted(unknown)[0]!r}")
    return [instead[r.name] if r.name in instead else
            param_socket(r) if isinstance(r, Param) else port_socket(r)
            for r in effect.sockets(variant)]


def fed_by_passes(effect):
    """``{pass: socket label}``: the group inputs that render passes feed."""
    return {p.feed: p.label for p in effect.ports if p.feed}
