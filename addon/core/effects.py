"""The registry of the chain's effects: which effects there are, in pipeline order.

Each entry is the :class:`~addon.core.params.Effect` its core module declares: its
setting rows (and where each goes on the node), its node group, the passes it needs
and the sockets they feed, its entry point and whether it keeps state across
frames. Everything that lists effects (the pipeline, presets, the scene chain and
its panel, the CLI) takes a :class:`Registry`; :data:`REGISTRY` is the real one, and
tests make their own from effects of their own.

Tables of settings that are not chain effects (the reduced-buffer render, the water
reflection, a water plane's simulation) are rows of the same kind, listed in
:data:`TABLES`.
"""

from . import dof, filters, glare, haze, reduced, reflection, water


class Registry:
    """An ordered, read-only set of effects, found by name."""

    def __init__(self, effects):
        self._by_name = {}
        for effect in effects:
            if effect.entry is None:
                raise ValueError(f"{effect.name}: a chain effect needs an entry point")
            if effect.name in self._by_name:
                raise ValueError(f"effect {effect.name!r} is registered twice")
            self._by_name[effect.name] = effect

    def __iter__(self):
        return iter(self._by_name.values())

    def __len__(self):
        return len(self._by_name)

    def __contains__(self, name):
        return name in self._by_name

    def names(self):
        return tuple(self._by_name)

    def effect(self, name):
        """The effect called ``name``, or a ValueError listing the known ones."""
        try:
            return self._by_name[name]
        except (KeyError, TypeError):
            raise ValueError(f"unknown effect {name!r} (known: {', '.join(self._by_name)})"
                             ) from None

    def get(self, name, default=None):
        return self._by_name.get(name, default)

    def by_group(self, group):
        """The effect whose node group is called ``group``, or None."""
        return next((e for e in self if e.group and e.group == group), None)


#: The chain's effects in their natural pipeline order: depth of field first (on the
#: sharp frame's depth), heat haze, glare on the result, then the filters.
REGISTRY = Registry((dof.EFFECT, haze.EFFECT, glare.EFFECT, *filters.EFFECTS))

#: Tables of setting rows that are not chain effects.
TABLES = (reduced.SETTINGS, reflection.SETTINGS, water.SETTINGS)


def by_group(group):
    """The effect or table (:data:`REGISTRY`, then :data:`TABLES`) whose node group
    is ``group``, or None."""
    return REGISTRY.by_group(group) or next((t for t in TABLES if t.group == group), None)
