"""One spec per node group. ``SPECS`` maps each group name to a function that takes
the group's variant (the settings that change its structure, as keyword arguments)
and returns the spec data; ``VARIANTS`` maps it to the function that derives that
variant from effect settings (unknown settings are ignored)."""

from . import dof, filters, glare, gloss, haze, hdr_alpha, shader, water, water_reflection


def _no_variant(**settings):
    return {}


SPECS = {
    glare.NAME: glare.spec,
    dof.NAME: dof.spec,
    filters.EDGES: lambda **variant: filters.edges_spec(),
    filters.ILLUSTRATION: lambda **variant: filters.illustration_spec(),
    filters.CAMERA: lambda **variant: filters.camera_spec(),
    filters.PROJECTOR: lambda **variant: filters.projector_spec(),
    hdr_alpha.ENCODE: lambda **variant: hdr_alpha.encode_spec(),
    hdr_alpha.DECODE: lambda **variant: hdr_alpha.decode_spec(),
    shader.GLARE_WEIGHT: lambda **variant: shader.glare_weight_spec(),
    shader.FRESNEL: lambda **variant: shader.fresnel_spec(),
    water.NAME: water.spec,
    gloss.NAME: gloss.spec,
    haze.NAME: lambda **variant: haze.spec(),
    water_reflection.NAME: water_reflection.spec,
}

#: Groups for materials (shader trees) rather than the compositor.
SHADER_GROUPS = (shader.GLARE_WEIGHT, shader.FRESNEL, water.NAME, gloss.NAME)


VARIANTS = {name: _no_variant for name in SPECS}
VARIANTS.update({glare.NAME: glare.variant, dof.NAME: dof.variant})
VARIANTS[gloss.NAME] = gloss.variant
