"""The ``RTFX Water`` shader group: normal map from the simulated normals and the
talk's Fresnel approximation, ``colour = r * S + (1 - r) * D`` with
``r = clamp((1 - N.E)^4 * s + b, 0, 1)`` (S a sharp Glossy BSDF, D a Diffuse BSDF,
both with the rippled normal; r built as the ``RTFX Fresnel`` group's,
:func:`.shader.fresnel_reflectance`, with the rippled normal). Why the mix:
``docs/effects/water.md``, ``docs/effects/fresnel.md``.
"""

from ..graph import Graph, socket
from .shader import fresnel_reflectance

NAME = "RTFX Water"
VERSION = 2


def spec(**variant):
    """The group's spec (it has no variants)."""
    g = Graph("shader")
    ripples = g.node("ShaderNodeNormalMap",
                     {"Color": "in.Normal Color", "Strength": "in.Normal Strength"},
                     props={"space": "OBJECT"})
    normal = f"{ripples}.Normal"
    r = fresnel_reflectance(g, "in.Fresnel Strength", "in.Fresnel Bias", normal=normal)
    tint = g.vmath("SCALE", "in.Reflection Color", scale="in.Specular")
    base = g.node("ShaderNodeBsdfDiffuse", {"Color": "in.Base Color", "Normal": normal})
    reflection = g.node("ShaderNodeBsdfGlossy",
                        {"Color": tint, "Roughness": "in.Roughness", "Normal": normal})
    mix = g.node("ShaderNodeMixShader", {"#0": r, "#1": f"{base}.BSDF",
                                         "#2": f"{reflection}.BSDF"})
    g.link(f"{mix}.Shader", "out.Shader")
    g.link(r, "out.Fresnel")
    g.link(normal, "out.Normal")
    return g.spec(
        NAME, version=VERSION,
        inputs=[
            socket("Normal Color", "RGBA", default=(0.5, 0.5, 1.0, 1.0),
                   doc="Encoded normal (0.5 + 0.5 n, plane object space) from the water's "
                       "normal image"),
            socket("Normal Strength", default=1.0, min=0.0, max=10.0,
                   doc="How much the ripples tilt the surface (0: flat mirror)"),
            socket("Base Color", "RGBA", default=(0.01, 0.03, 0.04, 1.0),
                   doc="D: colour of the water seen from straight above"),
            socket("Reflection Color", "RGBA", default=(1.0, 1.0, 1.0, 1.0),
                   doc="S: tint of what the water reflects"),
            socket("Specular", default=1.0, min=0.0, max=10.0,
                   doc="Scale of the reflection and its highlights"),
            socket("Fresnel Strength", default=1.0, min=0.0, max=1.0,
                   doc="s in r = (1 - N.E)^4 s + b: how much grazing angles add reflection"),
            socket("Fresnel Bias", default=0.02, min=0.0, max=1.0,
                   doc="b: reflectance when looking straight down (water: about 0.02)"),
            socket("Roughness", default=0.02, min=0.0, max=1.0,
                   doc="Roughness of the reflection (0: perfect mirror)"),
        ],
        outputs=[
            socket("Shader", "SHADER"),
            socket("Fresnel", doc="r, the reflection weight"),
            socket("Normal", "VECTOR", doc="The rippled normal"),
        ],
    )
