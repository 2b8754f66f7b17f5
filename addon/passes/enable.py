"""Enable exactly the render passes an effect chain needs, and put the user's
pass settings back afterwards.

The chain's pass names (see :func:`addon.core.pipeline.needed_passes`) map onto
Blender as :data:`PASSES` says: ``image`` is the Combined pass, ``depth`` the Z
pass, ``glare_weight`` the ``rtfx_luminance`` AOV (a VALUE AOV written by a
material's shader), ``normal`` the Normal pass. Every other pass of the active
view layer (Blender's ``use_pass_*`` switches, the Cycles and EEVEE extras, other
AOVs) is switched off for the render, and the scene's other view layers are
turned off (``use``: in background mode Blender renders every enabled layer
whatever ``use_single_layer`` says), so the render computes and writes nothing
that no effect reads, and the passes file holds the one layer.
"""

import contextlib

from .. import compat
from ..core.params import GLARE_WEIGHT_AOV

AOV_NAME = GLARE_WEIGHT_AOV


class Pass:
    """How one chain pass is rendered and read back.

    switch: the view layer's ``use_pass_*`` property that turns it on ("" for an AOV
      or for the always-present Combined pass).
    socket: the pass's name on a compositor Image / Render Layers node.
    channels: how many channels the effects read (1 for scalar passes).
    aov: the AOV name, for passes written by shaders.
    components: the channel suffixes Blender gives the pass in a multilayer EXR
      (``ViewLayer.Depth.Z``).
    """

    def __init__(self, socket, *, switch="", channels=1, aov="", components="X"):
        self.socket, self.switch, self.channels, self.aov = socket, switch, channels, aov
        self.components = components


PASSES = {
    "image": Pass("Combined", switch="use_pass_combined", channels=4, components="RGBA"),
    "depth": Pass("Depth", switch="use_pass_z", components="Z"),
    "glare_weight": Pass(AOV_NAME, aov=AOV_NAME),
    "normal": Pass("Normal", switch="use_pass_normal", channels=3, components="XYZ"),
}


def check_names(names):
    """Raise ValueError for a pass name RTFX cannot render."""
    for name in names:
        if name not in PASSES:
            raise ValueError(f"pass {name!r}: not one RTFX can render (known: {', '.join(PASSES)})")


def _switches(owner):
    """Boolean pass switches of ``owner`` (a view layer or its engine settings)."""
    if owner is None:
        return []
    return [
        p.identifier
        for p in owner.bl_rna.properties
        if p.type == "BOOLEAN"
        and not p.is_readonly
        and (p.identifier.startswith("use_pass_") or p.identifier in _EXTRA_SWITCHES)
    ]


# Engine settings that add render passes without a use_pass_ prefix.
_EXTRA_SWITCHES = ("denoising_store_passes", "pass_debug_sample_count", "pass_render_time")


def _owners(view_layer):
    return [view_layer, getattr(view_layer, "cycles", None), getattr(view_layer, "eevee", None)]


@contextlib.contextmanager
def only_passes(scene, view_layer, names, *, keep_user=False):
    """Within the block, ``view_layer`` renders exactly the passes ``names`` (chain
    pass names) and the scene renders only that view layer (the others are turned
    off, ``view_layer`` on); everything is restored on exit, also after an
    exception. AOVs of the user's are removed for the render and re-created
    afterwards with their names and types, in order. ``keep_user``: the user's
    own passes and AOVs stay on beside the chain's (the scene's compositor tree
    may read them)."""
    names = list(names)
    check_names(names)
    wanted = {PASSES[n].switch for n in names if PASSES[n].switch}
    wanted.add("use_pass_combined")
    saved = [(o, s, getattr(o, s)) for o in _owners(view_layer) for s in _switches(o)]
    saved_aovs = [(a.name, a.type) for a in view_layer.aovs]
    if keep_user:
        wanted |= {s for _, s, on in saved if on}
    saved_single = scene.render.use_single_layer
    saved_use = [(layer, layer.use) for layer in scene.view_layers]
    try:
        for layer, _ in saved_use:
            layer.use = layer == view_layer
        for owner, switch, _ in saved:
            setattr(owner, switch, switch in wanted)
        if not keep_user:
            for name, _ in saved_aovs:
                compat.remove_aov(view_layer, name)
        for n in names:
            if PASSES[n].aov:
                compat.ensure_aov(view_layer, PASSES[n].aov, "VALUE")
        scene.render.use_single_layer = True
        yield view_layer
    finally:
        for layer, use in saved_use:
            layer.use = use
        scene.render.use_single_layer = saved_single
        for aov in list(view_layer.aovs):
            view_layer.aovs.remove(aov)
        for name, kind in saved_aovs:
            compat.ensure_aov(view_layer, name, kind)
        for owner, switch, value in saved:
            setattr(owner, switch, value)


def enabled_passes(view_layer):
    """The chain passes ``view_layer`` currently renders (for reports and tests)."""
    out = ["image"]
    for name, p in PASSES.items():
        if name == "image":
            continue
        if p.switch and getattr(view_layer, p.switch):
            out.append(name)
        elif p.aov and compat.find_aov(view_layer, p.aov) is not None:
            out.append(name)
    return out
