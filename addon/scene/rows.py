"""Blender properties made from parameter rows, and values read back from them.

One :class:`~addon.core.params.Param` row gives one bpy property (:func:`prop`): its
name in the UI is the row's label, its tooltip ``Param.describe()``, numbers keep
the row's hard range and soft maximum, and rows with a few allowed values are
menus. :func:`read_group` reads a property group made this way back into checked
settings. The scene chain, the reduced buffer's settings and the water object's
settings are all made here, so a row means the same property wherever it appears.
"""

import math

import bpy
import numpy as np

_ACRONYMS = {"aov": "AOV", "rgb": "RGB", "rgba": "RGBA", "hdr": "HDR"}


def _choice_label(choice):
    text = str(choice)
    return _ACRONYMS.get(text.lower(), text.replace("_", " ").capitalize())


def prop(param, **extra):
    """The bpy property for one parameter row (``extra``: more keyword arguments for
    it, such as ``update``)."""
    common = {"name": param.label, "description": param.describe(), **extra}
    if param.choices:
        # Ints with a few allowed values (streak directions) are menus too.
        items = [(str(c), _choice_label(c), param.doc) for c in param.choices]
        return bpy.props.EnumProperty(items=items, default=str(param.default), **common)
    if param.kind == "bool":
        return bpy.props.BoolProperty(default=param.default, **common)
    bounds = {k: v for k, v in (("min", param.min), ("max", param.max),
                                ("soft_max", param.soft_max)) if v is not None}
    if param.kind == "int":
        return bpy.props.IntProperty(default=param.default, **bounds, **common)
    return bpy.props.FloatProperty(
        default=param.default, precision=precision(param), **bounds, **common
    )


def precision(param):
    """Decimals shown: three, plus one per decade the range stays under 1, so small
    fractions of the frame (0.0015) are not displayed as 0.002."""
    bounds = [abs(v) for v in (param.min, param.max) if v is not None]
    top = max(bounds) if len(bounds) == 2 else 1.0
    if top == 0.0 or top >= 1.0:
        return 3
    return min(6, 3 + math.ceil(-math.log10(top)))


def from_blender(param, value):
    """The checked setting of ``param`` that the stored property ``value`` stands for."""
    if param.choices:
        value = value if param.kind == "enum" else int(value)
    elif param.kind == "float":
        # Blender stores floats in single precision: give back the shortest decimal
        # that the stored value stands for (0.6, not 0.6000000238).
        value = float(str(np.float32(value)))
    elif param.kind == "int":
        value = int(value)
    else:
        value = bool(value)
    return param.check(value)


def to_blender(param, value):
    """``value`` as the property of ``param`` stores it (menus store text)."""
    return str(value) if param.choices else value


def read_group(group, rows):
    """The checked settings of parameter ``rows`` stored in the property ``group``."""
    return {p.name: from_blender(p, getattr(group, p.name)) for p in rows}
