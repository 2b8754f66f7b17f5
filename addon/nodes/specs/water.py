"""The ``RTFX Water`` shader group: normal map from the simulated normals and the
talk's Fresnel approximation, ``colour = r * S + (1 - r) * D`` with
``r = clamp((1 - N.E)^4 * s + b, 0, 1)`` (S a sharp Glossy BSDF, D a Diffuse BSDF,
both with the rippled normal; ``1 - N.E`` is Layer Weight's Facing output). Why the
mix: ``docs/effects/water.md``, ``docs/effects/fresnel.md``.
"""

NAME = "RTFX Water"

SPEC = {
    "name": NAME,
    "kind": "shader",
    "version": 1,
    "inputs": [
        {"name": "Normal Color", "kind": "RGBA", "default": (0.5, 0.5, 1.0, 1.0),
         "doc": "Encoded normal (0.5 + 0.5 n, plane object space) from the water's normal image"},
        {"name": "Normal Strength", "kind": "VALUE", "default": 1.0, "min": 0.0, "max": 10.0,
         "doc": "How much the ripples tilt the surface (0: flat mirror)"},
        {"name": "Base Color", "kind": "RGBA", "default": (0.01, 0.03, 0.04, 1.0),
         "doc": "D: colour of the water seen from straight above"},
        {"name": "Reflection Color", "kind": "RGBA", "default": (1.0, 1.0, 1.0, 1.0),
         "doc": "S: tint of what the water reflects"},
        {"name": "Specular", "kind": "VALUE", "default": 1.0, "min": 0.0, "max": 10.0,
         "doc": "Scale of the reflection and its highlights"},
        {"name": "Fresnel Strength", "kind": "VALUE", "default": 1.0, "min": 0.0, "max": 1.0,
         "doc": "s in r = (1 - N.E)^4 s + b: how much grazing angles add reflection"},
        {"name": "Fresnel Bias", "kind": "VALUE", "default": 0.02, "min": 0.0, "max": 1.0,
         "doc": "b: reflectance when looking straight down (water: about 0.02)"},
        {"name": "Roughness", "kind": "VALUE", "default": 0.02, "min": 0.0, "max": 1.0,
         "doc": "Roughness of the reflection (0: perfect mirror)"},
    ],
    "outputs": [
        {"name": "Shader", "kind": "SHADER"},
        {"name": "Fresnel", "kind": "VALUE", "doc": "r, the reflection weight"},
        {"name": "Normal", "kind": "VECTOR", "doc": "The rippled normal"},
    ],
    "nodes": [
        ("normal_map", "ShaderNodeNormalMap", {"props": {"space": "OBJECT"}}),
        ("facing", "ShaderNodeLayerWeight", {"values": {"Blend": 0.5}, "label": "1 - N.E"}),
        ("pow4", "ShaderNodeMath", {"props": {"operation": "POWER"}, "values": {"#1": 4.0}}),
        ("fresnel", "ShaderNodeMath",
         {"props": {"operation": "MULTIPLY_ADD", "use_clamp": True}, "label": "r = x s + b"}),
        ("specular", "ShaderNodeVectorMath", {"props": {"operation": "SCALE"}}),
        ("base", "ShaderNodeBsdfDiffuse", {}),
        ("reflection", "ShaderNodeBsdfGlossy", {}),
        ("mix", "ShaderNodeMixShader", {}),
    ],
    "links": [
        ("in.Normal Color", "normal_map.Color"),
        ("in.Normal Strength", "normal_map.Strength"),
        ("normal_map.Normal", "facing.Normal"),
        ("facing.Facing", "pow4.#0"),
        ("pow4.Value", "fresnel.#0"),
        ("in.Fresnel Strength", "fresnel.#1"),
        ("in.Fresnel Bias", "fresnel.#2"),
        ("in.Reflection Color", "specular.Vector"),
        ("in.Specular", "specular.Scale"),
        ("in.Base Color", "base.Color"),
        ("normal_map.Normal", "base.Normal"),
        ("specular.Vector", "reflection.Color"),
        ("in.Roughness", "reflection.Roughness"),
        ("normal_map.Normal", "reflection.Normal"),
        ("fresnel.Value", "mix.#0"),
        ("base.BSDF", "mix.#1"),
        ("reflection.BSDF", "mix.#2"),
        ("mix.Shader", "out.Shader"),
        ("fresnel.Value", "out.Fresnel"),
        ("normal_map.Normal", "out.Normal"),
    ],
}


def spec(**variant):
    """The group's spec (it has no variants)."""
    return SPEC
