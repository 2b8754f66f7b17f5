"""Shader node groups for materials: ``RTFX Glare Weight`` writes the glare weight
to the ``rtfx_luminance`` AOV (the talk's luminous textures, and reflectance x
environment weight), ``RTFX Fresnel`` mixes specular and diffuse colour with the
talk's reflectance ``r = clamp((1 - N.E)^4 * s + b, 0, 1)`` (:mod:`addon.core.fresnel`;
``docs/effects/hdr_alpha.md``, ``docs/effects/fresnel.md``).
"""

from ...core.params import GLARE_WEIGHT_AOV
from ..graph import Graph, socket

GLARE_WEIGHT = "RTFX Glare Weight"
FRESNEL = "RTFX Fresnel"
AOV_NAME = GLARE_WEIGHT_AOV
VERSION = 1

#: The talk's s, b fitted (minimax) to glass, n = 1.5 (fresnel.error_table).
FRESNEL_S, FRESNEL_B = 0.957, -0.009


def glare_weight_spec():
    g = Graph("shader")
    reflect = g.mul("in.Reflectance", "in.Environment Weight")
    weight = g.max(0.0, g.add("in.Luminous", reflect))
    g.node("ShaderNodeOutputAOV", {"Value": weight}, props={"aov_name": AOV_NAME})
    g.link("in.Shader", "out.Shader")
    g.link(weight, "out.Weight")
    return g.spec(
        GLARE_WEIGHT, version=VERSION,
        inputs=[
            socket("Shader", "SHADER", doc="The material's shader, passed through"),
            socket("Luminous", default=0.0, min=0.0, max=1000.0,
                   doc="Glare weight of luminous parts (neon, windows): a texture or value"),
            socket("Reflectance", default=0.0, min=0.0, max=1.0,
                   doc="How reflective the surface is (e.g. the Fresnel reflectance)"),
            socket("Environment Weight", default=1.0, min=0.0, max=1000.0,
                   doc="Glare weight of what the surface reflects (bright sky, lights)"),
        ],
        outputs=[socket("Shader", "SHADER"),
                 socket("Weight", doc=f"The weight written to the {AOV_NAME} AOV")],
        meta={"aov": AOV_NAME},
    )


def fresnel_reflectance(g: Graph, strength, bias, *, normal=None):
    """Add the talk's reflectance ``r = clamp((1 - N.E)^4 * s + b, 0, 1)`` to ``g``
    and return its reference; ``N.E`` is clamped to [0, 1] (a normal turned away
    from the eye is seen at grazing angle). normal: the shading normal N (a
    reference), by default the surface's own; E is the direction to the eye."""
    geo = g.node("ShaderNodeNewGeometry")
    dot = g.node("ShaderNodeVectorMath", {"#0": normal or f"{geo}.Normal", "#1": f"{geo}.Incoming"},
                 props={"operation": "DOT_PRODUCT"})
    cos = g.math("ADD", f"{dot}.Value", 0.0, clamp=True)
    grazing = g.math("POWER", g.sub(1.0, cos), 4.0)
    return g.math("MULTIPLY_ADD", grazing, strength, bias, clamp=True)


def fresnel_spec():
    g = Graph("shader")
    r = fresnel_reflectance(g, "in.Strength", "in.Bias")
    g.link(g.mix("in.Diffuse", "in.Specular", r), "out.Color")
    g.link(r, "out.Reflectance")
    return g.spec(
        FRESNEL, version=VERSION,
        inputs=[
            socket("Specular", "RGBA", default=(1.0, 1.0, 1.0, 1.0),
                   doc="Specular (reflected environment) colour S"),
            socket("Diffuse", "RGBA", default=(0.5, 0.5, 0.5, 1.0), doc="Diffuse colour D"),
            socket("Strength", default=FRESNEL_S, min=0.0, max=2.0,
                   doc="Fresnel strength s in r = (1 - N.E)^4 s + b (0.957 fits glass)"),
            socket("Bias", default=FRESNEL_B, min=-1.0, max=1.0,
                   doc="Reflectance at normal incidence b (-0.009 fits glass, 0.02 water)"),
        ],
        outputs=[socket("Color", "RGBA", doc="r * Specular + (1 - r) * Diffuse"),
                 socket("Reflectance", doc="r, in [0, 1]")],
    )
