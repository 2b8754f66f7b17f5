"""RTFX Z Defocus: the fast path of :mod:`addon.core.dof` as nodes.

Structure that depends on settings (the variant): ``levels``, the number of blur
levels built (the core's :func:`levels_needed` of the largest blur radius in
pixels, which depends on the render width: :func:`variant` takes it), and
``near`` (whether the near-field spread is built at all). The camera inputs are
plain sockets (an operator fills them from the scene camera and can drive them).
Sensor fit is Blender's AUTO (the larger image side).
"""

from ...core import dof as core
from ..graph import Graph, param_socket, socket
from . import common

NAME = "RTFX Z Defocus"
VERSION = 8
SOCKETS = ("focal_length", "sensor_width", "f_stop", "focus_distance", "max_blur",
           "near_blur", "debug_view")
#: Render width assumed when no width is given to :func:`variant`.
DEFAULT_WIDTH = 1920


def variant(*, max_blur=None, near_blur=0.0, width=DEFAULT_WIDTH, levels=None, **_):
    if levels is None:
        mb = core.EFFECT.param("max_blur").default if max_blur is None else max_blur
        levels = core.levels_needed(mb * width)
    return {"levels": max(1, int(levels)), "near": bool(near_blur)}


def _radius(g):
    """Signed blur radius in pixels (near negative), clamped to Max Blur * W."""
    f = g.max(1e-3, "in.Focal Length")
    zf = g.max(g.mul("in.Focus Distance", 1000.0), g.mul(f, core.MIN_FOCUS_FACTOR))
    inv_zf = g.div(1.0, zf)
    denom = g.sub(1.0, g.mul(f, inv_zf))
    span = common.to_pixels(g, 1.0, "in.Image", "Greater")
    ppm = g.div(span, g.max(1e-3, "in.Sensor Width"))
    aperture = g.div(f, g.max(1e-3, "in.F-Stop"))
    scale = g.mul(g.div(g.mul(aperture, f), denom), ppm)
    # NaN and +Inf depth are background; z <= f (z = 0, -Inf) counts as z = f.
    z = g.max(f, g.min(1e20, g.mul("in.Depth", 1000.0)))
    c = g.sub(g.mul(scale, inv_zf), g.div(scale, z))
    limit = g.mul("in.Max Blur", common.to_pixels(g, 1.0, "in.Image", "X"))
    r = g.math("MINIMUM", limit, g.max(g.mul(limit, -1.0), g.mul(c, 0.5)))
    return r, limit


def _passes(g, image, passes):
    for k in passes:
        image = common.kawase_pass(g, image, k + 0.5)
    return image


def _up(g, image, grid):
    """``image`` bilinearly scaled onto the grid of ``grid``."""
    return common.upscale_onto(g, grid, image)


def _pyramid(g, image, octaves):
    out = [image]
    for _ in range(octaves):
        out.append(common.resize(g, out[-1], common.size_of(g, out[-1], 0.5, even=True)))
    return out


def _levels(g, scaled, n):
    cache = {}
    for i in range(1, n + 1):
        octave, passes = core.level_spec(i)
        below = i - 1 if i > 1 and core.level_spec(i - 1)[0] == octave else 0
        start = cache[below] if below else scaled[octave]
        done = core.level_spec(below)[1] if below else ()
        cache[i] = _passes(g, start, passes[len(done):])
    return cache


def _blurred_at(g, image, level):
    octave, passes = core.level_spec(level)
    pyr = _pyramid(g, image, octave)
    arr = _passes(g, pyr[-1], passes)
    for grid in reversed(pyr[:-1]):
        arr = _up(g, arr, grid)
    return arr


def spec(*, levels=3, near=False):
    g = Graph()
    alpha = g.sanitize(g.separate("in.Image")[3])
    key = g.node("CompositorNodeSetAlpha", {"Image": g.vsanitize("in.Image"), "Alpha": alpha},
                 options={"alpha_mode": "REPLACE_ALPHA"})
    sharp = f"{key}.Image"
    signed, limit = _radius(g)
    radius = g.math("ABSOLUTE", signed)
    top = core.level_spec(levels)[0]
    scaled = _pyramid(g, sharp, top)
    rmap = _pyramid(g, g.combine(radius, radius, radius, 1.0), top)
    lv = _levels(g, scaled, levels)
    blend, octave = lv[levels], top
    for j in range(levels - 1, 0, -1):
        while octave > core.level_spec(j)[0]:
            octave -= 1
            blend = _up(g, blend, scaled[octave])
        lo, hi = core.level_radius(j), core.level_radius(j + 1)
        r_o = g.separate(rmap[octave])[0]
        t = g.math("MULTIPLY_ADD", r_o, 1.0 / (hi - lo), -lo / (hi - lo), clamp=True)
        blend = g.mix(lv[j], blend, t)
    up = _up(g, blend, sharp)
    floor = core.SHARP_FLOOR
    t0 = g.math("MINIMUM", 1.0 - floor, g.mul(radius, (1.0 - floor) / core.level_radius(1)))
    out = g.mix(sharp, up, t0)
    if near:
        near_r = g.max(0.0, g.mul(signed, -1.0))
        m = g.math("MULTIPLY", near_r, 1.0 / core.level_radius(1), clamp=True)
        mask = g.separate(_blurred_at(g, g.combine(m, m, m, 1.0), levels))[0]
        colour = _blurred_at(g, common.scale_colour(g, sharp, g.combine(m, m, m, m)), levels)
        inv = g.div(1.0, g.max(1e-6, mask))
        colour = common.scale_colour(g, colour, g.combine(inv, inv, inv, inv))
        spread = g.math("MULTIPLY", g.sub(mask, m), 2.0, clamp=True)
        out = g.mix(out, colour, g.mul(spread, "in.Near Blur"))
    # Debug view: purple where the blur is in front of the focus plane, green behind.
    # mix(out, tint, 0.5 * clamp(r / limit, 0, 1) * Debug View), with the constant
    # part folded into single values.
    half = g.mul("in.Debug View", 0.5)
    fac = g.min(half, g.mul(radius, g.div(half, g.max(1e-6, limit))))
    is_near = g.math("LESS_THAN", signed, 0.0)
    tint = g.combine(is_near, g.sub(1.0, is_near), is_near, 1.0)
    out = g.mix(out, tint, fac)
    g.link(out, "out.Image")
    params = {p.name: p for p in core.PARAMS}
    inputs = [socket("Image", "RGBA", default=(0.0, 0.0, 0.0, 1.0), doc="Linear colour"),
              socket("Depth", "VALUE", default=1e10, min=0.0, doc="Blender's Z pass, metres")]
    for name in SOCKETS:
        if name == "near_blur" and not near:
            continue
        inputs.append(param_socket(params[name]))
    return g.spec(
        NAME, version=VERSION, inputs=inputs,
        outputs=[socket("Image", "RGBA", doc="The image with depth of field")],
        meta={"passes": {"depth": "Depth"}, "variant": {"levels": levels, "near": near}},
    )
