"""``RTFX Gloss Environment``: a shader group that samples gloss-filtered mip levels
(:mod:`addon.core.gloss`, written by ``gloss-mips`` or the Image editor's "RTFX Gloss
Mips") by a Roughness input, for a World or a material, in EEVEE and Cycles.

Per shading point the level is :func:`addon.core.gloss.roughness_level` of the
roughness, clamped at Max Level, and the colour is the two nearest levels mixed
(each level an Environment Texture node). The group's structure depends on the level
images (its variant): ``images``, the level image names, level 0 first; ``height``,
level 0's rows; ``spread``, the filter's tap offset. The level formula, the Vector
input's meaning and the variant: ``docs/effects/gloss.md``, "In Blender".
"""

import math

from ..graph import Graph, socket

NAME = "RTFX Gloss Environment"
VERSION = 1

#: The talk: levels down to about 16x16 are enough; the default Max Level is the
#: last level at least this many rows high.
DEFAULT_MIN_ROWS = 8

#: Levels and level-0 height of the group built before any levels exist (a
#: 1024x512 environment's levels down to 8x4).
EMPTY_LEVELS, EMPTY_HEIGHT = 8, 512


def variant(images=(), height=0, spread=1.0, **_settings):
    return {"images": [str(n) for n in images], "height": int(height),
            "spread": float(spread)}


def default_max_level(height, count):
    """The last level (of ``count``) at least :data:`DEFAULT_MIN_ROWS` rows high."""
    level = 0
    while level + 1 < count and (height >> (level + 1)) >= DEFAULT_MIN_ROWS:
        level += 1
    return level


def spec(images=(), height=0, spread=1.0):
    if not images:
        # Empty level slots (an asset, or a group before its levels exist): the
        # operator fills them; an unfilled slot renders like a missing texture.
        images, height = ("",) * EMPTY_LEVELS, EMPTY_HEIGHT
    count = len(images)
    g = Graph("shader")
    coord = g.node("ShaderNodeTexCoord")
    geometry = g.node("ShaderNodeNewGeometry")
    view = g.vmath("SCALE", f"{geometry}.Incoming", scale=-1.0)
    fallback = g.node("ShaderNodeMix", {"Factor:VALUE": "in.World",
                                        "A:VECTOR": f"{coord}.Reflection", "B:VECTOR": view},
                      props={"data_type": "VECTOR"})
    has_vector = g.math("GREATER_THAN", g.vmath("LENGTH", "in.Vector"), 0.0)
    # vector = Vector where it is linked (non-zero), else the fallback direction
    direction = g.node("ShaderNodeMix", {"Factor:VALUE": has_vector,
                                         "A:VECTOR": f"{fallback}.Result:VECTOR",
                                         "B:VECTOR": "in.Vector"},
                       props={"data_type": "VECTOR"})
    vec = f"{direction}.Result:VECTOR"
    c = math.sqrt((spread * spread / 2.0 + 0.25) / 3.0)
    alpha = g.max(g.math("POWER", "in.Roughness", 2.0), 1e-12)
    raw = g.math("LOGARITHM", g.mul(alpha, max(height, 1) / (math.pi * c)), 2.0)
    level = g.min(g.max(0.0, raw), g.min(float(count - 1), g.max(0.0, "in.Max Level")))
    colour = None
    for n, image in enumerate(images):
        tex = g.node("ShaderNodeTexEnvironment", {"Vector": vec},
                     props={"interpolation": "Linear", "projection": "EQUIRECTANGULAR"},
                     label=f"level {n}")
        if image:
            g.nodes[-1][2]["image"] = image
        weight = g.max(0.0, g.sub(1.0, g.math("ABSOLUTE", g.sub(level, float(n)))))
        scaled = g.vmath("SCALE", f"{tex}.Color", scale=weight)
        colour = scaled if colour is None else g.vmath("ADD", colour, scaled)
    g.link(colour, "out.Color")
    g.link(level, "out.Level")
    return g.spec(
        NAME, version=VERSION,
        inputs=[
            socket("Vector", "VECTOR", default=(0.0, 0.0, 0.0), hide_value=True,
                   doc="Direction to look up; unlinked: see World"),
            socket("World", default=0.0, min=0.0, max=1.0,
                   doc="1 in a World (the unlinked Vector is the view direction), 0 in a "
                       "material (the reflection vector)"),
            socket("Roughness", default=0.3, min=0.0, max=1.0,
                   doc="Surface roughness; the lobe of roughness^2 radians chooses the level"),
            socket("Max Level", default=float(default_max_level(height, count)), min=0.0,
                   max=float(count - 1),
                   doc="Highest level used (the talk's clamp instead of a level bias)"),
        ],
        outputs=[socket("Color", "RGBA", doc="The environment, blurred for the roughness"),
                 socket("Level", doc="The mip level used (fractional: two levels mixed)")],
        meta={"images": list(images), "height": height, "spread": spread},
    )
