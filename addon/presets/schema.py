"""The preset schema: a preset is plain JSON data, checked strictly against the
parameter table, so that a file from anyone can be read without running anything.

Format (version 1)::

    {
      "rtfx_preset": 1,
      "name": "Night rain city",
      "description": "optional text",
      "chain": [
        {"effect": "glare", "enabled": true, "settings": {"strength": 0.6}},
        {"effect": "dof", "settings": {"f_stop": 2.0}}
      ]
    }

``description``, ``enabled`` (default true) and ``settings`` (default: all defaults;
may be partial) are optional; every other key is refused. Settings are checked by
type (JSON numbers for floats, integers for ints, true/false for switches, text
for choices) and range; errors name the path, e.g. ``chain[1].settings.strength``.
"""

from ..core import effects, pipeline

FORMAT_KEY = "rtfx_preset"
#: The format version written, and the newest one read.
VERSION = 1

MAX_ITEMS = 64  # effects in one chain
MAX_NAME = 100  # characters
MAX_DESCRIPTION = 4000  # characters

TOP_KEYS = (FORMAT_KEY, "name", "description", "chain")
ITEM_KEYS = ("effect", "enabled", "settings")


def _keys(obj, allowed, required, where):
    if not isinstance(obj, dict):
        raise ValueError(f"{where}: expected an object, got {_kind(obj)}")
    unknown = [k for k in obj if k not in allowed]
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(allowed)})")
    for key in required:
        if key not in obj:
            raise ValueError(f"{where}: missing key {key!r}")


def _kind(value):
    if isinstance(value, bool):
        return "true/false"
    return {
        dict: "an object",
        list: "a list",
        str: "text",
        int: "a number",
        float: "a number",
        type(None): "null",
    }.get(type(value), type(value).__name__)


def _text(value, where, limit, *, required):
    if not isinstance(value, str):
        raise ValueError(f"{where}: expected text, got {_kind(value)}")
    if len(value) > limit:
        raise ValueError(f"{where}: longer than {limit} characters")
    if any(ord(c) < 32 and c not in "\n\t" for c in value):
        raise ValueError(f"{where}: contains control characters")
    bad = next((c for c in value if 0xD800 <= ord(c) <= 0xDFFF), None)
    if bad is not None:  # from a lone \uD800-style escape: not a character, cannot be printed
        raise ValueError(f"{where}: contains a lone surrogate ({bad!r}), not text")
    if required and not value.strip():
        raise ValueError(f"{where}: must not be empty")
    return value


def _setting(param, value, where):
    """Check one setting's JSON type strictly, then its range with the table."""
    numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
    if param.kind == "bool" and not isinstance(value, bool):
        raise ValueError(f"{where}: expected true or false, got {value!r}")
    if param.kind == "float" and not numeric:
        raise ValueError(f"{where}: expected a number, got {value!r}")
    if param.kind == "int" and not (isinstance(value, int) and not isinstance(value, bool)):
        raise ValueError(f"{where}: expected a whole number, got {value!r}")
    if param.kind == "enum" and not isinstance(value, str):
        raise ValueError(f"{where}: expected text, one of {list(param.choices)}, got {value!r}")
    try:
        return param.check(value)
    except OverflowError:
        raise ValueError(f"{where}: {value!r:.40} is too large") from None
    except ValueError as exc:
        # Param names itself first ("strength: ..."); the path replaces that.
        raise ValueError(f"{where}: {str(exc).removeprefix(param.name + ': ')}") from None


def _item(obj, where, registry):
    _keys(obj, ITEM_KEYS, ("effect",), where)
    name = obj["effect"]
    if not isinstance(name, str):
        raise ValueError(f"{where}.effect: expected text, got {_kind(name)}")
    try:
        effect = registry.effect(name)
    except ValueError as exc:
        raise ValueError(f"{where}.effect: {exc}") from None
    enabled = obj.get("enabled", True)
    if not isinstance(enabled, bool):
        raise ValueError(f"{where}.enabled: expected true or false, got {enabled!r}")
    given = obj.get("settings", {})
    if not isinstance(given, dict):
        raise ValueError(f"{where}.settings: expected an object, got {_kind(given)}")
    settings = {}
    for key, value in given.items():
        known = {p.name: p for p in effect.params}
        if key not in known:
            raise ValueError(
                f"{where}.settings: unknown setting {key!r} for {name} (known: {', '.join(known)})"
            )
        settings[key] = _setting(known[key], value, f"{where}.settings.{key}")
    return {"effect": name, "enabled": enabled, "settings": settings}


def validate(data, *, registry=None):
    """Return the canonical form of preset ``data`` (a dict, as parsed from JSON), or
    raise ValueError naming the path of the first problem. Effects are those of
    ``registry`` (default :data:`addon.core.effects.REGISTRY`).

    The canonical form has every top-level key, ``enabled`` on every item and the
    settings as given (converted: ints stay ints, floats become floats)."""
    _keys(data, TOP_KEYS, (FORMAT_KEY, "name", "chain"), "preset")
    version = data[FORMAT_KEY]
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise ValueError(f"{FORMAT_KEY}: expected a format version >= 1, got {version!r}")
    if version > VERSION:
        raise ValueError(
            f"{FORMAT_KEY}: format version {version} is newer than this RTFX reads "
            f"({VERSION}); update RTFX"
        )
    name = _text(data["name"], "name", MAX_NAME, required=True)
    description = _text(data.get("description", ""), "description", MAX_DESCRIPTION, required=False)
    chain = data["chain"]
    if not isinstance(chain, list):
        raise ValueError(f"chain: expected a list, got {_kind(chain)}")
    if len(chain) > MAX_ITEMS:
        raise ValueError(f"chain: {len(chain)} effects, at most {MAX_ITEMS} allowed")
    registry = effects.REGISTRY if registry is None else registry
    items = [_item(obj, f"chain[{i}]", registry) for i, obj in enumerate(chain)]
    return {FORMAT_KEY: VERSION, "name": name, "description": description, "chain": items}


def to_chain(preset, *, include_disabled=False, registry=None):
    """The pipeline chain of a preset: ``[(effect, settings)]`` of its enabled items,
    or with ``include_disabled`` every item as ``(effect, settings, enabled)``."""
    items = validate(preset, registry=registry)["chain"]
    if include_disabled:
        return [(i["effect"], dict(i["settings"]), i["enabled"]) for i in items]
    return [(i["effect"], dict(i["settings"])) for i in items if i["enabled"]]


def from_chain(chain, *, name, description="", registry=None):
    """A preset holding ``chain`` (items ``(effect, settings[, enabled])``) with every
    setting written out in full, so the look does not move if a default changes."""
    registry = effects.REGISTRY if registry is None else registry
    pipeline.normalise(chain, registry=registry)  # every item checked, with its index
    items = [
        {"effect": effect, "enabled": enabled,
         "settings": registry.effect(effect).settings(settings)}
        for _, effect, settings, enabled in pipeline.chain_items(chain)
    ]
    return validate({FORMAT_KEY: VERSION, "name": name, "description": description,
                     "chain": items}, registry=registry)
