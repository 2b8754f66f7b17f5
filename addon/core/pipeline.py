"""Apply an ordered chain of effects to a set of render passes.

A *chain* is a list of items ``(effect_name, settings)`` or
``(effect_name, settings, enabled)``, in the order the effects run. ``settings`` is a
dict of the effect's parameters (see :mod:`addon.core.params`); it may be partial,
missing values take their defaults. ``enabled`` defaults to True. Effect names are
looked up in a :class:`~addon.core.effects.Registry` (``registry=``; the real
:data:`~addon.core.effects.REGISTRY` when not given).

*Passes* is a dict of arrays that share one ``(H, W)`` frame size:

- ``"image"``: ``(H, W, 3|4)`` linear scene-referred colour (always needed);
- ``"depth"``: ``(H, W)`` or ``(H, W, 1)`` camera distance in scene units (Blender's
  Z pass; about 1e10 where nothing was hit);
- ``"glare_weight"``: ``(H, W)`` or ``(H, W, 1)`` per-material glare weight (the
  ``rtfx_luminance`` AOV: the talk's "alpha as additional luminance");
- ``"normal"``: ``(H, W, 3|4)``.

Only *active* effects run: enabled, and with a strength parameter that is not zero.
Each gets the image as the previous effect left it plus only the passes its
settings need (so a pass that is not needed can never change the result), and
:func:`needed_passes` says which passes a chain needs and why, so a renderer can
write just those.
"""

import numpy as np

from . import effects
from .chain import Chain, chain_items
from .image import CEILING, check_image, sanitize

#: Passes with one value per pixel: given as (H, W) or (H, W, 1), handed on as (H, W).
SCALAR_PASSES = ("depth", "glare_weight")

def _registry(registry):
    return effects.REGISTRY if registry is None else registry


def normalise(chain, *, registry=None):
    """Validate ``chain`` and return the enabled items as ``[(name, full_settings)]``.

    Every item is checked, disabled ones included (a chain that is wrong is wrong even
    where it is switched off); disabled items are then left out, since they do nothing.
    Raises ValueError naming the item, the effect and the bad setting. A
    :class:`~addon.core.chain.Chain` is already checked.
    """
    return [(s.name, dict(s.settings)) for s in Chain.of(chain, registry=registry).enabled()]


def active(chain, *, registry=None):
    """The items of ``chain`` that change the image: enabled, strength not zero,
    as ``[(name, full_settings)]``."""
    return [(s.name, dict(s.settings)) for s in Chain.of(chain, registry=registry).active()]


def needed_passes(chain, *, registry=None):
    """The passes ``chain`` needs, as an ordered dict ``pass -> [reasons]``.

    ``"image"`` is always needed (and comes first); other passes only for active
    effects (DOF: ``depth``; glare with the per-material weight: ``glare_weight``).
    Effects that are disabled or at zero strength ask for nothing.
    """
    return Chain.of(chain, registry=registry).needed_passes()


def _read_only(arr):
    view = arr.view()
    view.flags.writeable = False
    return view


def _clean_image(image):
    """The image as float32 with nothing :func:`sanitize` would change, read-only.

    A clean frame (the usual case) is not copied: two reductions prove it clean
    (NaN fails both comparisons), at a fraction of the cost of sanitising."""
    arr = check_image(image, "passes['image']", channels=(3, 4))
    if arr.size and not (-CEILING <= arr.min() and arr.max() <= CEILING):
        return _read_only(sanitize(arr))
    return _read_only(arr)


def _check_passes(passes, needed):
    """Return ``(image, others)``: the sanitised float32 image and the other needed
    passes, all read-only, or raise ValueError naming the missing or bad pass."""
    if not isinstance(passes, dict):
        raise ValueError(f"passes: expected a dict of arrays, got {type(passes).__name__}")
    for name, reasons in needed.items():
        if passes.get(name) is None:
            given = ", ".join(sorted(k for k, v in passes.items() if v is not None)) or "none"
            why = "; ".join(reasons)
            raise ValueError(f"passes: missing the {name!r} pass ({why}); given: {given}")
    image = _clean_image(passes["image"])
    height, width = image.shape[:2]
    others = {}
    for name in needed:
        if name == "image":
            continue
        arr = check_image(passes[name], f"passes[{name!r}]", allow_2d=True)
        if name in SCALAR_PASSES:
            if arr.ndim == 3 and arr.shape[2] == 1:
                arr = arr[..., 0]
            if arr.ndim != 2:
                raise ValueError(
                    f"passes[{name!r}]: expected shape (H, W) or (H, W, 1), got {arr.shape}"
                )
        if arr.shape[:2] != (height, width):
            raise ValueError(
                f"passes[{name!r}]: size {arr.shape[0]}x{arr.shape[1]} (HxW) does not match "
                f"the image, {height}x{width}"
            )
        others[name] = _read_only(arr)
    return image, others


def _check_extra(extra, chain, registry):
    """Validate ``extra``: effect name -> keyword arguments that are not settings."""
    if extra is None:
        return {}
    if not isinstance(extra, dict):
        raise ValueError(f"extra: expected a dict effect -> keyword arguments, got {extra!r}")
    known = {s.name: s.effect for s in chain.steps}
    for name, kwargs in extra.items():
        effect = known.get(name) if isinstance(name, str) else None
        effect = effect or registry.effect(name)
        if not isinstance(kwargs, dict):
            raise ValueError(f"extra[{name!r}]: expected a dict of keyword arguments")
        clash = [k for k in kwargs if k in effect.defaults() or k == "state"]
        if clash:
            raise ValueError(
                f"extra[{name!r}]: {clash[0]!r} is a setting of the chain, not an extra argument"
            )
    return extra


def run(chain, passes, *, afterimage=None, extra=None, registry=None):
    """Apply the active effects of ``chain`` in order and return the new image.

    chain: a :class:`~addon.core.chain.Chain`, taken as it is, or plain items (see
      the module doc), checked first.
    passes: dict of arrays, ``"image"`` plus whatever :func:`needed_passes` lists;
      extra passes are ignored. A needed pass that is absent raises ValueError
      naming it and the effect that needs it.
    afterimage: optional state carried across the frames of an animation (a
      :class:`addon.core.glare.Afterimage`); handed as ``state=`` to the effects
      that keep state across frames (``Effect.stateful``). Use one object per shot,
      frames in order.
    extra: optional ``{effect: {keyword: value}}`` of entry-point arguments that are
      scene data rather than settings (DOF: ``sensor_fit``, ``ortho``, ``curve``
      from the camera); given to every item of that effect, checked by the effect.

    Returns a new ``(H, W, C)`` float32 array, C as the input image. The input image
    is sanitised first (NaN and -Inf to 0, huge values clamped, see
    :func:`addon.core.image.sanitize`), so the result is finite. Inputs are never
    modified (every pass, the image included, reaches the effects as a read-only
    view), and the result never shares memory with them.
    """
    registry = _registry(registry)
    chain = Chain.of(chain, registry=registry)
    steps = chain.active()
    extra = _check_extra(extra, chain, registry)
    image, others = _check_passes(passes, chain.needed_passes())
    if image.size == 0 or not steps:
        return image.copy()  # a new, writable array, as after any effect
    shape = image.shape
    for step in steps:
        effect = step.effect
        given = {p: others[p] for p in effect.needs(step.settings) if p != "image"}
        kwargs = {**step.settings, **extra.get(step.name, {})}
        if afterimage is not None and effect.stateful:
            kwargs["state"] = afterimage
        result = np.asarray(effect.entry(image, given, **kwargs), dtype=np.float32)
        if result.shape != shape:
            raise RuntimeError(
                f"{step.name}: returned shape {result.shape}, expected {shape}")
        image = result
    if not image.flags.writeable or np.may_share_memory(image, passes["image"]):
        image = image.copy()  # an effect handed its input back: never alias the caller's
    return image


def parse_effects(text, *, registry=None):
    """Parse ``--effects glare,dof`` into ``["glare", "dof"]``.

    Names are separated by commas (spaces around them are ignored); empty text means
    no effects. Raises ValueError for an unknown name (listing the known ones), an
    empty name or a name given twice.
    """
    if not isinstance(text, str):
        raise ValueError(f"--effects: expected text, got {text!r}")
    if not text.strip():
        return []
    names = [n.strip() for n in text.split(",")]
    known = _registry(registry)
    seen = set()
    for n in names:
        if not n:
            raise ValueError(f"--effects: empty effect name in {text!r}")
        if n not in known:
            raise ValueError(
                f"--effects: unknown effect {n!r} (known: {', '.join(known.names())})")
        if n in seen:
            raise ValueError(f"--effects: {n!r} is listed twice")
        seen.add(n)
    return names


def parse_set(items, chain, *, registry=None):
    """Apply ``--set effect.setting=value`` overrides to ``chain``; return a new chain.

    items: list of ``"glare.strength=0.6"`` strings; values are parsed with
    :meth:`Param.parse` (numbers, ``true``/``false``, enum names). The setting is
    changed on every item of that effect in the chain. Raises ValueError naming the
    bad item: malformed text, unknown effect, an effect not in the chain, unknown
    setting or bad value. ``chain`` itself is not modified.
    """
    registry = _registry(registry)
    out = [(name, dict(settings), enabled) for _, name, settings, enabled in chain_items(chain)]
    if isinstance(items, str):
        items = [items]
    for text in items:
        if not isinstance(text, str) or "=" not in text:
            raise ValueError(f"--set {text!r}: expected effect.setting=value")
        key, value = text.split("=", 1)
        if key.count(".") != 1:
            raise ValueError(f"--set {text!r}: expected effect.setting=value")
        effect_name, setting = (part.strip() for part in key.split("."))
        try:
            effect = registry.effect(effect_name)
            parsed = effect.param(setting).parse(value, effect=effect_name)
        except ValueError as exc:
            raise ValueError(f"--set {text!r}: {exc}") from None
        targets = [item for item in out if item[0] == effect_name]
        if not targets:
            present = ", ".join(n for n, _, _ in out) or "empty"
            raise ValueError(
                f"--set {text!r}: effect {effect_name!r} is not in the chain ({present}); "
                "add it with --effects or a preset"
            )
        for _, settings, _ in targets:
            settings[setting] = parsed
    return [(n, s) if e else (n, s, e) for n, s, e in out]


def describe_passes(chain, *, registry=None):
    """Lines of text for ``passes``: each needed pass and why."""
    return [f"{name}: {'; '.join(why)}"
            for name, why in needed_passes(chain, registry=registry).items()]


def is_identity(chain, *, registry=None):
    """True when ``chain`` has no active effect (run() only sanitises the image)."""
    return not active(chain, registry=registry)
