"""RTFX Edges, Illustration, Camera and Projector: the image filters of
:mod:`addon.core.filters` as nodes (the recipe: ``docs/effects/filters.md``).
Offsets are fractions of the frame width, turned into pixels in the group.
"""

from ...core import filters as core
from ..graph import Graph, interface, socket
from . import common

EDGES = core.EDGES.group
ILLUSTRATION = core.ILLUSTRATION.group
CAMERA = core.CAMERA.group
PROJECTOR = core.PROJECTOR.group
VERSION = 4


def _moved(g, image, x, y):
    """``image`` translated and resampled (bilinear, border repeats) onto its own
    grid: without the Mix, later nodes would inherit the moved placement."""
    return common.onto(g, image, g.translate(image, x, y))


def _clamp01(g, channels):
    # NaN to 0 and +Inf to 1 (sanitise first, then clamp).
    return [g.min(1.0, g.max(0.0, c)) for c in channels]


def _edge_mask(g, c_img):
    """m = clamp01(dot(dh, dh) + dot(dv, dv) - Threshold) from a clamped image, with
    Vector Math (three channels per node): dh = c(x + o) - c(x - o), dv likewise."""
    o = g.mul(common.to_pixels(g, g.param("thickness"), g.param("image"), "X"), 0.5)
    neg = g.mul(o, -1.0)
    energy = []
    for (ax, ay), (bx, by) in (((neg, 0.0), (o, 0.0)), ((0.0, neg), (0.0, o))):
        # The first operand on the image's grid puts the difference there too.
        d = g.vmath("SUBTRACT", _moved(g, c_img, ax, ay), g.translate(c_img, bx, by))
        energy.append(g.vmath("DOT_PRODUCT", d, d))
    return g.math("SUBTRACT", g.add(*energy), g.param("threshold"), clamp=True)


def _finish(g, rgb, alpha, look):
    out = [g.add(c, g.mul(g.param("strength"), g.sub(lk, c)))
           for c, lk in zip(rgb, look, strict=True)]
    g.link(g.combine(*out, alpha), "out.Image")


def _spec(name, effect, g):
    return g.spec(name, version=VERSION, inputs=interface(effect),
                  outputs=[socket("Image", "RGBA", doc="The filtered image")])


def _vfinish(g, rgb, look):
    """out.rgb = rgb + Strength * (look - rgb), alpha from the (sanitised) image."""
    common.add_strength(g, g.vmath("SUBTRACT", look, rgb), rgb)


def _edges_or_illustration(name, effect, pale):
    g = Graph(effect=effect)
    rgb = g.vsanitize(g.param("image"))
    # clamp01 with the constants first: NaN (already 0) stays 0, +Inf gives 1.
    c = g.vmath("MINIMUM", (1.0, 1.0, 1.0), g.vmath("MAXIMUM", (0.0, 0.0, 0.0), rgb))
    m = _edge_mask(g, c)
    keep = g.sub(1.0, m)
    if pale:
        power = g.add(1.0, g.mul(g.param("paleness"), 2.0))
        chans = g.separate(c)[:3]
        base = g.combine(*(g.sub(1.0, g.math("POWER", g.sub(1.0, ch), power))
                           for ch in chans), 1.0)
    else:
        base = rgb
    _vfinish(g, rgb, g.vmath("SCALE", base, scale=keep))
    return _spec(name, effect, g)


def edges_spec():
    return _edges_or_illustration(EDGES, core.EDGES, pale=False)


def illustration_spec():
    return _edges_or_illustration(ILLUSTRATION, core.ILLUSTRATION, pale=True)


def camera_spec():
    g = Graph(effect=core.CAMERA)
    r, gr, b, a = common.clean_rgb(g, g.param("image"))
    clean = g.combine(r, gr, b, 1.0)
    j = common.to_pixels(g, g.param("jitter"), g.param("image"), "X")
    left = g.separate(_moved(g, clean, j, 0.0))
    right = g.separate(_moved(g, clean, g.mul(j, -1.0), 0.0))
    soft = [g.div(g.sum([left[i], ch, right[i]]), 3.0) for i, ch in enumerate((r, gr, b))]
    c = _clamp01(g, soft)
    power = g.add(1.0, g.param("contrast"))
    boost = [g.mul(2.0, g.math("POWER", ch, power)) for ch in c]
    lum = common.luminance(g, *c)
    look = [g.add(bo, g.mul(lum, g.sub(ch, bo))) for bo, ch in zip(boost, c, strict=True)]
    _finish(g, (r, gr, b), a, look)
    return _spec(CAMERA, core.CAMERA, g)


def projector_spec():
    g = Graph(effect=core.PROJECTOR)
    r, gr, b, a = common.clean_rgb(g, g.param("image"))
    clean = g.combine(r, gr, b, 1.0)
    look = []
    for i, name in enumerate(("red_offset", "green_offset", "blue_offset")):
        dx = common.to_pixels(g, g.param(name), g.param("image"), "X")
        look.append(g.separate(_moved(g, clean, dx, 0.0))[i])
    _finish(g, (r, gr, b), a, look)
    return _spec(PROJECTOR, core.PROJECTOR, g)
