"""RTFX Water Reflection: the offset reflection of :mod:`addon.core.reflection` as
compositor nodes. Image Coordinates give each pixel's (u, v); the lookup moves by
the normal pass along the camera's flattened right and forward axes, mirrored at
the Horizon row, through a Map UV node; the talk's Fresnel term comes from the
normal and the per-pixel eye direction built from the camera inputs (filled by the
Water Reflection operator from the scene camera). ``docs/effects/water_reflection.md``.
"""

from ...core import reflection as core
from ..graph import Graph, fed_by_passes, interface, socket
from . import common

NAME = core.SETTINGS.group
VERSION = 2

def spec(**variant):
    g = Graph(effect=core.SETTINGS)
    coords = g.node("CompositorNodeImageCoordinates", {"Image": g.param("image")})
    uv = f"{coords}.Normalized"
    # A zero normal (no surface) reads as flat water, as in the core: the tiny upward
    # bias changes no real normal.
    n = g.vmath("NORMALIZE", g.vmath("ADD", g.param("normal"), (0.0, 0.0, 1e-9)))
    right = g.vmath("NORMALIZE", g.vmath("MULTIPLY", g.param("right"), (1.0, 1.0, 0.0)))
    forward = g.vmath("CROSS_PRODUCT", (0.0, 0.0, 1.0), right)
    width = common.to_pixels(g, 1.0, g.param("image"), "X")
    height = common.to_pixels(g, 1.0, g.param("image"), "Y")
    aspect = g.div(width, height)
    du = g.mul(g.param("strength"), g.vmath("DOT_PRODUCT", n, right))
    dv = g.mul(g.mul(g.param("strength"), aspect), g.vmath("DOT_PRODUCT", n, forward))
    # (u + du, 2 Horizon - v + dv, 1): Map UV reads the third component as the
    # lookup's alpha (as in a UV pass)
    mirrored = g.vmath("ADD", g.vmath("MULTIPLY", uv, (1.0, -1.0, 0.0)), (0.0, 0.0, 1.0))
    shift = g.vmath("ADD", g.vmath("SCALE", (1.0, 0.0, 0.0), scale=du),
                    g.vmath("SCALE", (0.0, 1.0, 0.0),
                            scale=g.add(dv, g.mul(g.param("horizon"), 2.0))))
    # Clamped to the edge texels' centres, as the core's clamp-to-edge lookup (Map UV
    # reads zero outside the image).
    half = g.vmath("ADD", g.vmath("SCALE", (1.0, 0.0, 0.0), scale=g.div(0.5, width)),
                   g.vmath("SCALE", (0.0, 1.0, 0.0), scale=g.div(0.5, height)))
    lookup = g.vmath("MAXIMUM", half, g.vmath("MINIMUM", g.vmath("SUBTRACT", (1.0, 1.0, 1.0), half),
                                             g.vmath("ADD", mirrored, shift)))
    mapped = g.node("CompositorNodeMapUV", {"Image": g.param("reflection"), "UV": lookup},
                    options={"map_uv_filter": "BILINEAR"})
    # eye = -normalize(Right (2u - 1) TanX + Up (2v - 1) TanY - Back)
    centred = g.vmath("SUBTRACT", g.vmath("SCALE", uv, scale=2.0), (1.0, 1.0, 0.0))
    su = g.mul(g.vmath("DOT_PRODUCT", centred, (1.0, 0.0, 0.0)), g.param("tan_x"))
    sv = g.mul(g.vmath("DOT_PRODUCT", centred, (0.0, 1.0, 0.0)), g.param("tan_y"))
    across = g.vmath("ADD", g.vmath("SCALE", g.param("right"), scale=su),
                     g.vmath("SCALE", g.param("up"), scale=sv))
    ray = g.vmath("SUBTRACT", across, g.param("back"))
    facing = g.math("MULTIPLY", g.vmath("DOT_PRODUCT", n, g.vmath("NORMALIZE", ray)), -1.0,
                    clamp=True)
    r = g.math("MULTIPLY_ADD", g.math("POWER", g.sub(1.0, facing), 4.0),
               g.param("fresnel_strength"), g.param("fresnel_bias"), clamp=True)
    weight = g.mul(r, g.math("ADD", g.sanitize(g.param("mask")), 0.0, clamp=True))
    rgb = g.vsanitize(g.param("image"))
    refl = g.vsanitize(f"{mapped}.Image")
    out = g.vmath("ADD", rgb, g.vmath("SCALE", g.vmath("SUBTRACT", refl, rgb), scale=weight))
    alpha = g.separate(g.param("image"))[3]
    g.link(g.set_alpha(out, alpha), "out.Image")
    return g.spec(NAME, version=VERSION, inputs=interface(core.SETTINGS),
                  outputs=[socket("Image", "RGBA", doc="The water with its offset reflection")],
                  meta={"passes": fed_by_passes(core.SETTINGS)})

