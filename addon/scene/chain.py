"""The scene's RTFX effect chain, stored as Blender properties derived from the
parameter table.

``scene.rtfx_chain`` is an ordered collection of items; each item has an effect
type, an enabled switch and one settings group per effect type (only the group of
its own type is used, so switching the type back keeps what was set). Each settings
group is generated from that effect's :class:`~addon.core.params.Param` rows by
:mod:`addon.scene.rows` (names, labels, tooltips and ranges from the rows). Adding
a row to the table adds the property here.

:func:`chain_from_scene` and :func:`chain_to_scene` convert to and from the plain
chain the pipeline, the presets and the CLI use: ``[(effect, settings)]``.

The properties are made at register time from a registry of effects
(:data:`addon.core.effects.REGISTRY`, or one given to :func:`register`); the
functions here use the registry the chain was registered with (:func:`registry`).
"""

import bpy

from ..core import effects, pipeline
from ..util.registration import registrar
from . import rows

CHAIN = "rtfx_chain"
INDEX = "rtfx_chain_index"

#: Names PropertyGroup already uses; a parameter cannot take them.
_RESERVED = {"name", "rna_type", "effect", "enabled"}

_made = []  # the classes made at register time (settings groups, then the item)
_registered = [effects.REGISTRY]  # the registry those classes were made from


def registry():
    """The registry of effects the scene chain's properties were made from."""
    return _registered[0]


def _settings_attr(effect_name):
    return f"settings_{effect_name}"


def _settings_class(effect):
    for p in effect.params:
        if p.name in _RESERVED or p.name.startswith(("bl_", "settings_")):
            raise ValueError(f"{effect.name}.{p.name}: a name Blender properties cannot use")
    annotations = {p.name: rows.prop(p) for p in effect.params}
    return type(
        f"RTFX_PG_{effect.name}",
        (bpy.types.PropertyGroup,),
        {"__annotations__": annotations, "__doc__": effect.doc or effect.label},
    )


def _item_class(table, settings_classes):
    items = [(e.name, e.label, e.doc) for e in table]
    annotations = {
        "effect": bpy.props.EnumProperty(
            name="Effect", description="Which effect this step of the chain applies", items=items
        ),
        "enabled": bpy.props.BoolProperty(
            name="Enabled", description="Apply this effect (off: skipped)", default=True
        ),
    }
    for name, cls in settings_classes.items():
        annotations[_settings_attr(name)] = bpy.props.PointerProperty(type=cls)
    return type(
        "RTFX_PG_chain_item",
        (bpy.types.PropertyGroup,),
        {"__annotations__": annotations, "__doc__": "One effect of the RTFX chain"},
    )


# --------------------------------------------------------------------------- values


def settings_group(item):
    """The property group holding the settings of ``item``'s own effect type."""
    return getattr(item, _settings_attr(item.effect))


def item_settings(item):
    """The full settings dict of one chain item."""
    return rows.read_group(settings_group(item), registry().effect(item.effect).params)


def set_item(item, name, settings=None, enabled=True):
    """Make ``item`` effect ``name`` with ``settings`` (partial: the rest default)."""
    effect = registry().effect(name)
    full = effect.settings(settings)
    item.effect = name
    item.enabled = enabled
    item.name = effect.label
    group = settings_group(item)
    for p in effect.params:
        setattr(group, p.name, rows.to_blender(p, full[p.name]))


def chain_from_scene(scene, *, include_disabled=False):
    """The scene's chain as ``[(effect, settings)]`` of the enabled items, in order;
    with ``include_disabled`` every item as ``(effect, settings, enabled)``."""
    out = []
    for item in getattr(scene, CHAIN):
        settings = item_settings(item)
        if include_disabled:
            out.append((item.effect, settings, item.enabled))
        elif item.enabled:
            out.append((item.effect, settings))
    return out


def chain_to_scene(scene, chain):
    """Replace the scene's chain with ``chain`` (items ``(effect, settings[,
    enabled])``). The whole chain is checked first: on a ValueError the scene's
    chain is left as it was."""
    pipeline.normalise(chain, registry=registry())
    items = [(n, s, e) for _, n, s, e in pipeline.chain_items(chain)]
    collection = getattr(scene, CHAIN)
    collection.clear()
    for name, settings, enabled in items:
        set_item(collection.add(), name, settings, enabled)
    setattr(scene, INDEX, min(getattr(scene, INDEX), max(len(items) - 1, 0)))


def add_effect(scene, name, settings=None):
    """Append effect ``name`` to the scene's chain, make it active, return the item."""
    registry().effect(name).settings(settings)  # check before adding anything
    collection = getattr(scene, CHAIN)
    item = collection.add()
    set_item(item, name, settings)
    setattr(scene, INDEX, len(collection) - 1)
    return item


# --------------------------------------------------------------------------- register


def _classes():
    table = registry()
    settings_classes = {e.name: _settings_class(e) for e in table}
    _made[:] = [*settings_classes.values(), _item_class(table, settings_classes)]
    return tuple(_made)


def _properties():
    return {
        ("Scene", CHAIN): bpy.props.CollectionProperty(type=_made[-1], name="RTFX Effects"),
        ("Scene", INDEX): bpy.props.IntProperty(name="Active Effect", default=0, min=0),
    }


_register, _unregister = registrar(_classes, properties=_properties)


def register(table=None):
    """Register the chain's properties, made from ``table`` (a registry of effects;
    default :data:`addon.core.effects.REGISTRY`)."""
    _registered[0] = effects.REGISTRY if table is None else table
    _register()


def unregister():
    _unregister()
    _registered[0] = effects.REGISTRY
