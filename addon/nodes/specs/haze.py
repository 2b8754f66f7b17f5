"""``RTFX Heat Haze``: the recipe of :mod:`addon.core.haze` as compositor nodes
(step by step in ``docs/effects/haze.md``). Sockets: Image, Mask (where the air
shimmers: an object index or cryptomatte matte, 1 everywhere by default), then the
effect's parameters.
"""

import math

from ...core import haze as core
from ..graph import Graph, param_socket, socket
from . import common

NAME = "RTFX Heat Haze"
VERSION = 1


def _noise(g, x, y, phase_t, angles, phases):
    """(1/3) sum_k sin(x a_k + y b_k + 2 pi Speed r_k Time + ph_k), a_k, b_k divided by
    Scale: the core's :func:`~addon.core.haze.noise`."""
    terms = []
    for th, wl, rate, ph in core._waves(angles, phases):
        a = g.div(2.0 * math.pi * math.cos(th) / wl, "in.Scale")
        b = g.div(2.0 * math.pi * math.sin(th) / wl, "in.Scale")
        arg = g.math("MULTIPLY_ADD", x, a, g.math("MULTIPLY_ADD", y, b,
                                                   g.math("MULTIPLY_ADD", phase_t, rate, ph)))
        terms.append(g.math("SINE", arg))
    return g.div(g.sum(terms), 3.0)


def spec():
    g = Graph()
    r, gr, b, a = common.clean_rgb(g, "in.Image")
    clean = g.combine(r, gr, b, 1.0)
    blurred = clean
    for i in range(core.MAX_BLUR):
        fac = g.math("SUBTRACT", "in.Blur", float(i), clamp=True)
        key = g.node("CompositorNodeFilter", {"Image": blurred, "Factor": fac},
                     options={"filter_type": "SOFTEN"})
        blurred = f"{key}.Image"
    coords = g.node("CompositorNodeImageCoordinates", {"Image": clean})
    u, v = g.separate(g.vmath("ADD", f"{coords}.Normalized", (0.0, 0.0, 0.0)))[:2]
    width = common.to_pixels(g, 1.0, clean, "X")
    height = common.to_pixels(g, 1.0, clean, "Y")
    aspect = g.div(height, width)
    y = g.mul(v, aspect)  # frame widths
    phase_t = g.mul(g.mul("in.Speed", "in.Time"), 2.0 * math.pi)
    nx = _noise(g, u, y, phase_t, core.ANGLES_X, core.PHASES_X)
    ny = _noise(g, u, y, phase_t, core.ANGLES_Y, core.PHASES_Y)
    # In texture coordinates: du = Offset n_x, dv = Offset n_y W / H; clamped to the
    # texel centres (border texels repeat, on every version).
    du = g.mul("in.Offset", nx)
    dv = g.div(g.mul("in.Offset", ny), aspect)
    half_u, half_v = g.div(0.5, width), g.div(0.5, height)
    su = g.min(g.sub(1.0, half_u), g.max(half_u, g.add(u, du)))
    sv = g.min(g.sub(1.0, half_v), g.max(half_v, g.add(v, dv)))
    uv = g.combine(su, sv, 1.0, 1.0)
    key = g.node("CompositorNodeMapUV", {"Image": blurred, "UV": uv})
    hazy = common.onto(g, clean, f"{key}.Image")
    mask = g.min(1.0, g.max(0.0, "in.Mask"))
    fac = g.mul("in.Amount", mask)
    delta = g.vmath("SUBTRACT", hazy, clean)
    out = g.node("ShaderNodeVectorMath", {"#0": delta, "#1": fac, "#2": clean},
                 props={"operation": "MULTIPLY_ADD"})
    g.link(g.set_alpha(f"{out}.Vector", g.sanitize(a)), "out.Image")
    inputs = [socket("Image", "RGBA", default=(0.0, 0.0, 0.0, 1.0), doc="Linear colour"),
              socket("Mask", default=1.0, min=0.0, max=1.0,
                     doc="Where the air shimmers (an object index or cryptomatte matte)")]
    inputs += [param_socket(p) for p in core.PARAMS]
    return g.spec(NAME, version=VERSION, inputs=inputs,
                  outputs=[socket("Image", "RGBA", doc="The frame with heat haze")])
