"""``RTFX Heat Haze``: the recipe of :mod:`addon.core.haze` as compositor nodes
(step by step in ``docs/effects/haze.md``). Sockets: Image, Mask (where the air
shimmers: an object index or cryptomatte matte, 1 everywhere by default), then the
effect's parameters.
"""

import math

from ...core import haze as core
from ..graph import Graph, interface, socket
from . import common

NAME = core.EFFECT.group
VERSION = 1


def _noise(g, x, y, phase_t, angles, phases):
    """(1/3) sum_k sin(x a_k + y b_k + 2 pi Speed r_k Time + ph_k), a_k, b_k divided by
    Scale: the core's :func:`~addon.core.haze.noise`."""
    terms = []
    for th, wl, rate, ph in core._waves(angles, phases):
        a = g.div(2.0 * math.pi * math.cos(th) / wl, g.param("scale"))
        b = g.div(2.0 * math.pi * math.sin(th) / wl, g.param("scale"))
        arg = g.math("MULTIPLY_ADD", x, a, g.math("MULTIPLY_ADD", y, b,
                                                   g.math("MULTIPLY_ADD", phase_t, rate, ph)))
        terms.append(g.math("SINE", arg))
    return g.div(g.sum(terms), 3.0)


def spec():
    g = Graph(effect=core.EFFECT)
    r, gr, b, a = common.clean_rgb(g, g.param("image"))
    clean = g.combine(r, gr, b, 1.0)
    blurred = clean
    for i in range(core.MAX_BLUR):
        fac = g.math("SUBTRACT", g.param("blur"), float(i), clamp=True)
        key = g.node("CompositorNodeFilter", {"Image": blurred, "Factor": fac},
                     options={"filter_type": "SOFTEN"})
        blurred = f"{key}.Image"
    coords = g.node("CompositorNodeImageCoordinates", {"Image": clean})
    u, v = g.separate(g.vmath("ADD", f"{coords}.Normalized", (0.0, 0.0, 0.0)))[:2]
    width = common.to_pixels(g, 1.0, clean, "X")
    height = common.to_pixels(g, 1.0, clean, "Y")
    aspect = g.div(height, width)
    y = g.mul(v, aspect)  # frame widths
    phase_t = g.mul(g.mul(g.param("speed"), g.param("time")), 2.0 * math.pi)
    nx = _noise(g, u, y, phase_t, core.ANGLES_X, core.PHASES_X)
    ny = _noise(g, u, y, phase_t, core.ANGLES_Y, core.PHASES_Y)
    # In texture coordinates: du = Offset n_x, dv = Offset n_y W / H; clamped to the
    # texel centres (border texels repeat, on every version).
    du = g.mul(g.param("offset"), nx)
    dv = g.div(g.mul(g.param("offset"), ny), aspect)
    half_u, half_v = g.div(0.5, width), g.div(0.5, height)
    su = g.min(g.sub(1.0, half_u), g.max(half_u, g.add(u, du)))
    sv = g.min(g.sub(1.0, half_v), g.max(half_v, g.add(v, dv)))
    uv = g.combine(su, sv, 1.0, 1.0)
    key = g.node("CompositorNodeMapUV", {"Image": blurred, "UV": uv})
    hazy = common.onto(g, clean, f"{key}.Image")
    mask = g.min(1.0, g.max(0.0, g.param("mask")))
    fac = g.mul(g.param("amount"), mask)
    delta = g.vmath("SUBTRACT", hazy, clean)
    out = g.node("ShaderNodeVectorMath", {"#0": delta, "#1": fac, "#2": clean},
                 props={"operation": "MULTIPLY_ADD"})
    g.link(g.set_alpha(f"{out}.Vector", g.sanitize(a)), "out.Image")
    return g.spec(NAME, version=VERSION, inputs=interface(core.EFFECT),
                  outputs=[socket("Image", "RGBA", doc="The frame with heat haze")])
