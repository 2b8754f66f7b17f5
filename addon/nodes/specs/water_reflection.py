"""RTFX Water Reflection: the offset reflection of :mod:`addon.core.reflection` as
compositor nodes. Image Coordinates give each pixel's (u, v); the lookup moves by
the normal pass along the camera's flattened right and forward axes, mirrored at
the Horizon row, through a Map UV node; the talk's Fresnel term comes from the
normal and the per-pixel eye direction built from the camera inputs (filled by the
Water Reflection operator from the scene camera). ``docs/effects/water_reflection.md``.
"""

from ...core import reflection as core
from ..graph import Graph, param_socket, socket
from . import common

NAME = "RTFX Water Reflection"
VERSION = 2

CAMERA_SOCKETS = (
    ("Camera Right", "right", (1.0, 0.0, 0.0), "The camera's local x axis in world space"),
    ("Camera Up", "up", (0.0, 0.0, 1.0), "The camera's local y axis in world space"),
    ("Camera Back", "back", (0.0, -1.0, 0.0),
     "The camera's local z axis in world space (it looks the other way)"),
)
TAN_SOCKETS = (
    ("Tan Half Width", "tan_x", 0.5, "Tangent of half the horizontal field of view"),
    ("Tan Half Height", "tan_y", 0.28125, "Tangent of half the vertical field of view"),
)


def _sockets():
    by = {p.name: p for p in core.SETTINGS.params}
    inputs = [
        socket("Image", "RGBA", default=(0.0, 0.0, 0.0, 1.0), doc="The frame (the water's own colour)"),
        socket("Reflection", "RGBA", default=(0.0, 0.0, 0.0, 1.0),
               doc="The mirror camera's render (Horizon 0.5), or the frame itself"),
        socket("Normal", "VECTOR", default=(0.0, 0.0, 1.0), doc="World normals (Normal pass)"),
        socket("Mask", default=1.0, min=0.0, max=1.0,
               doc="Water coverage: an object index or cryptomatte matte"),
    ]
    inputs += [param_socket(by[n]) for n in ("strength", "fresnel_strength", "fresnel_bias",
                                            "horizon")]
    inputs += [socket(label, "VECTOR", default=d, doc=doc) for label, _, d, doc in CAMERA_SOCKETS]
    inputs += [socket(label, default=d, min=0.0, max=100.0, doc=doc)
               for label, _, d, doc in TAN_SOCKETS]
    return inputs


def spec(**variant):
    g = Graph()
    uv = f"{g.node('CompositorNodeImageCoordinates', {'Image': 'in.Image'})}.Normalized"
    # A zero normal (no surface) reads as flat water, as in the core: the tiny upward
    # bias changes no real normal.
    n = g.vmath("NORMALIZE", g.vmath("ADD", "in.Normal", (0.0, 0.0, 1e-9)))
    right = g.vmath("NORMALIZE", g.vmath("MULTIPLY", "in.Camera Right", (1.0, 1.0, 0.0)))
    forward = g.vmath("CROSS_PRODUCT", (0.0, 0.0, 1.0), right)
    width = common.to_pixels(g, 1.0, "in.Image", "X")
    height = common.to_pixels(g, 1.0, "in.Image", "Y")
    aspect = g.div(width, height)
    du = g.mul("in.Strength", g.vmath("DOT_PRODUCT", n, right))
    dv = g.mul(g.mul("in.Strength", aspect), g.vmath("DOT_PRODUCT", n, forward))
    # (u + du, 2 Horizon - v + dv, 1): Map UV reads the third component as the
    # lookup's alpha (as in a UV pass)
    mirrored = g.vmath("ADD", g.vmath("MULTIPLY", uv, (1.0, -1.0, 0.0)), (0.0, 0.0, 1.0))
    shift = g.vmath("ADD", g.vmath("SCALE", (1.0, 0.0, 0.0), scale=du),
                    g.vmath("SCALE", (0.0, 1.0, 0.0), scale=g.add(dv, g.mul("in.Horizon", 2.0))))
    # Clamped to the edge texels' centres, as the core's clamp-to-edge lookup (Map UV
    # reads zero outside the image).
    half = g.vmath("ADD", g.vmath("SCALE", (1.0, 0.0, 0.0), scale=g.div(0.5, width)),
                   g.vmath("SCALE", (0.0, 1.0, 0.0), scale=g.div(0.5, height)))
    lookup = g.vmath("MAXIMUM", half, g.vmath("MINIMUM", g.vmath("SUBTRACT", (1.0, 1.0, 1.0), half),
                                             g.vmath("ADD", mirrored, shift)))
    mapped = g.node("CompositorNodeMapUV", {"Image": "in.Reflection", "UV": lookup},
                    options={"map_uv_filter": "BILINEAR"})
    # eye = -normalize(Right (2u - 1) TanX + Up (2v - 1) TanY - Back)
    centred = g.vmath("SUBTRACT", g.vmath("SCALE", uv, scale=2.0), (1.0, 1.0, 0.0))
    su = g.mul(g.vmath("DOT_PRODUCT", centred, (1.0, 0.0, 0.0)), "in.Tan Half Width")
    sv = g.mul(g.vmath("DOT_PRODUCT", centred, (0.0, 1.0, 0.0)), "in.Tan Half Height")
    across = g.vmath("ADD", g.vmath("SCALE", "in.Camera Right", scale=su),
                     g.vmath("SCALE", "in.Camera Up", scale=sv))
    ray = g.vmath("SUBTRACT", across, "in.Camera Back")
    facing = g.math("MULTIPLY", g.vmath("DOT_PRODUCT", n, g.vmath("NORMALIZE", ray)), -1.0,
                    clamp=True)
    r = g.math("MULTIPLY_ADD", g.math("POWER", g.sub(1.0, facing), 4.0), "in.Fresnel Strength",
               "in.Fresnel Bias", clamp=True)
    weight = g.mul(r, g.math("ADD", g.sanitize("in.Mask"), 0.0, clamp=True))
    rgb = g.vsanitize("in.Image")
    refl = g.vsanitize(f"{mapped}.Image")
    out = g.vmath("ADD", rgb, g.vmath("SCALE", g.vmath("SUBTRACT", refl, rgb), scale=weight))
    alpha = g.separate("in.Image")[3]
    g.link(g.set_alpha(out, alpha), "out.Image")
    return g.spec(NAME, version=VERSION, inputs=_sockets(),
                  outputs=[socket("Image", "RGBA", doc="The water with its offset reflection")],
                  meta={"passes": {"normal": "Normal"}})

