"""One spec per node group. ``SPECS`` maps each group name to a function that takes
the group's variant (the settings that change its structure, as keyword arguments)
and returns the spec data; ``VARIANTS`` maps it to the function that derives that
variant from effect settings (unknown settings are ignored)."""

from ...core import dof as dof_core
from . import (
    dof,
    dof_bokeh,
    filters,
    glare,
    gloss,
    haze,
    hdr_alpha,
    shader,
    water,
    water_reflection,
)


def _no_variant(**settings):
    return {}


def _defocus_variant(**settings):
    """RTFX Z Defocus's structure: the fast quality's blur levels, or the bokeh
    quality's layers (the aperture shape is structural there)."""
    quality = dof_core.EFFECT.param("quality").check(settings.get("quality", "fast"))
    if quality == "bokeh":
        mb = settings.get("max_blur")
        keys = ("near_blur", "width", "aperture_blades", "aperture_rotation", "aperture_ratio")
        return dof_bokeh.variant(
            max_blur=dof_core.EFFECT.param("max_blur").default if mb is None else mb,
            **{k: settings[k] for k in keys if k in settings})
    return dof.variant(**settings)


def _defocus_spec(*, quality="fast", **variant):
    return (dof_bokeh.spec if quality == "bokeh" else dof.spec)(**variant)


SPECS = {
    glare.NAME: glare.spec,
    dof.NAME: _defocus_spec,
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
VARIANTS.update({glare.NAME: glare.variant, dof.NAME: _defocus_variant})
VARIANTS[gloss.NAME] = gloss.variant
