"""A validated effect chain: the steps, each an effect and its full, checked settings.

A chain enters as plain items ``(effect_name, settings)`` or ``(effect_name,
settings, enabled)`` (from a preset, the scene, the CLI's ``--effects``/``--set``,
the render operator); :meth:`Chain.of` checks it once against a registry of effects
and freezes it. The pipeline, the render job and the camera take a :class:`Chain`
as it is, without checking it again; a change (the scene camera's lens at a frame)
makes a new chain, checking only the steps it changes.

Iterating a chain gives its items as plain ``(name, settings, enabled)`` tuples, so
code that reads plain chains reads it too.
"""

from dataclasses import dataclass
from types import MappingProxyType

from . import effects
from .params import Effect


def chain_items(chain):
    """Yield ``(index, name, settings, enabled)`` for each item of ``chain``, checking
    the item's shape (not its settings; see :meth:`Chain.of`). ``settings`` None
    counts as ``{}``, a missing ``enabled`` as True."""
    if isinstance(chain, Chain):
        for i, step in enumerate(chain.steps):
            yield i, step.name, dict(step.settings), step.enabled
        return
    if isinstance(chain, (str, bytes, dict)) or not hasattr(chain, "__iter__"):
        raise ValueError(f"chain: expected a list of (effect, settings) items, got {chain!r}")
    for i, item in enumerate(chain):
        if isinstance(item, (str, bytes, dict)) or not isinstance(item, (tuple, list)):
            raise ValueError(f"chain[{i}]: expected (effect, settings[, enabled]), got {item!r}")
        if len(item) not in (2, 3):
            raise ValueError(
                f"chain[{i}]: expected (effect, settings[, enabled]), got {len(item)} values"
            )
        name, settings = item[0], item[1]
        enabled = item[2] if len(item) == 3 else True
        if not isinstance(name, str):
            raise ValueError(f"chain[{i}]: effect name must be text, got {name!r}")
        if settings is None:
            settings = {}
        if not isinstance(settings, dict):
            raise ValueError(f"chain[{i}] ({name}): settings must be a dict, got {settings!r}")
        if not isinstance(enabled, bool):
            raise ValueError(f"chain[{i}] ({name}): enabled must be true or false, got {enabled!r}")
        yield i, name, settings, enabled


@dataclass(frozen=True)
class Step:
    """One step of a chain: an effect, its full checked settings (read-only) and
    whether it is switched on."""

    effect: Effect
    settings: MappingProxyType
    enabled: bool = True

    @property
    def name(self):
        return self.effect.name

    @property
    def active(self):
        """It changes the image: switched on, and its strength is not zero."""
        return self.enabled and self.effect.is_active(self.settings)


def _step(effect, settings, enabled):
    return Step(effect, MappingProxyType(effect.settings(settings)), enabled)


@dataclass(frozen=True)
class Chain:
    """The steps of a checked chain, in the order they run (disabled ones kept: a
    chain is written back to presets and the scene as it was given)."""

    steps: tuple = ()

    @classmethod
    def of(cls, chain, *, registry=None):
        """``chain`` checked and frozen (a :class:`Chain` is returned as it is).

        Every item is checked, disabled ones included (a chain that is wrong is
        wrong even where it is switched off). Raises ValueError naming the item, the
        effect and the bad setting."""
        if isinstance(chain, Chain):
            return chain
        registry = effects.REGISTRY if registry is None else registry
        steps = []
        for i, name, settings, enabled in chain_items(chain):
            try:
                steps.append(_step(registry.effect(name), settings, enabled))
            except ValueError as exc:
                raise ValueError(f"chain[{i}]: {exc}") from None
        return cls(tuple(steps))

    def __iter__(self):
        for step in self.steps:
            yield step.name, dict(step.settings), step.enabled

    def __len__(self):
        return len(self.steps)

    def enabled(self):
        """The steps that are switched on."""
        return tuple(s for s in self.steps if s.enabled)

    def active(self):
        """The steps that change the image: switched on, strength not zero."""
        return tuple(s for s in self.steps if s.active)

    def uses(self, name):
        """True when an active step applies effect ``name``."""
        return any(s.name == name for s in self.active())

    def needed_passes(self):
        """The passes the chain needs, as an ordered dict ``pass -> [reasons]``:
        ``"image"`` always (first), the others only for active steps."""
        out = {"image": []}
        for step in self.active():
            for pass_name, reason in step.effect.needs(step.settings).items():
                out.setdefault(pass_name, []).append(reason)
        if not out["image"]:
            out["image"].append("the rendered colour is always read")
        return out

    def updated(self, change):
        """A new chain where ``change(name, settings)`` gives each step's new
        settings (the same mapping: unchanged); only changed steps are checked."""
        steps = []
        for step in self.steps:
            new = change(step.name, step.settings)
            steps.append(step if new is step.settings else
                         _step(step.effect, dict(new), step.enabled))
        return Chain(tuple(steps))
