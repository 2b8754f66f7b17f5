"""The table of effect parameters: the one place where each effect's settings are
named, typed, ranged and described.

Every other part of RTFX derives from it: the numpy core takes these names as
keyword arguments, the node groups take their socket names, ranges and tooltips
from it, the scene's effect chain and the preset files are validated against it,
and the CLI's ``--set effect.param=value`` is parsed with it. Pure Python data.

Each effect module of the core declares one :class:`Effect` named ``EFFECT``;
:data:`EFFECTS` collects them in pipeline order.
"""

import math
import re
from dataclasses import dataclass, field

KINDS = ("float", "int", "bool", "enum")

#: The render pass that carries the per-material glare weight: an AOV of this name,
#: written by the ``RTFX Glare Weight`` shader group (the talk's alpha as extra luminance).
GLARE_WEIGHT_AOV = "rtfx_luminance"


#: Command-line numbers: ASCII decimals only (Python's float() also takes "1_0",
#: non-ASCII digits, "inf" and "nan", none of which a setting should be given as).
_DECIMAL = re.compile(r"\s*[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\s*",
                      re.ASCII)

@dataclass(frozen=True)
class Param:
    """One setting of one effect.

    name: snake_case identifier (keyword argument, preset key, ``--set`` key).
    kind: ``"float"``, ``"int"``, ``"bool"`` or ``"enum"``.
    default: value used when the setting is not given.
    min, max: inclusive range for numbers (None: unbounded on that side).
    unit: short unit text for docs and tooltips ("fraction of frame width", "mm", ...).
    doc: one line for the tooltip.
    choices: allowed values for ``"enum"`` (for ints too, when only some are allowed).
    label: the plain name shown to artists (node socket name); derived from ``name``.
    """

    name: str
    kind: str
    default: object
    min: float | None = None
    max: float | None = None
    unit: str = ""
    doc: str = ""
    choices: tuple = ()
    label: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"{self.name}: kind must be one of {KINDS}, got {self.kind!r}")
        if not self.label:
            object.__setattr__(self, "label", self.name.replace("_", " ").title())
        self.check(self.default, effect="(default)")

    def check(self, value, *, effect=""):
        """Return ``value`` converted to this parameter's type, or raise ValueError
        naming the effect, the parameter and the allowed range."""
        where = f"{effect}.{self.name}" if effect else self.name
        if self.kind == "bool":
            if isinstance(value, bool):
                return value
            if isinstance(value, (int, float)) and value in (0, 1):
                return bool(value)
            raise ValueError(f"{where}: expected true or false, got {value!r}")
        if self.kind == "enum":
            if value not in self.choices:
                raise ValueError(f"{where}: must be one of {list(self.choices)}, got {value!r}")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{where}: expected a number, got {value!r}")
        if self.kind == "int":
            if not math.isfinite(value) or value != int(value):
                raise ValueError(f"{where}: expected a whole number, got {value!r}")
            value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"{where}: must be finite, got {value!r}")
        if self.choices and value not in self.choices:
            raise ValueError(f"{where}: must be one of {list(self.choices)}, got {value!r}")
        if (self.min is not None and value < self.min) or (
            self.max is not None and value > self.max
        ):
            raise ValueError(f"{where}: must be in [{self.min}, {self.max}], got {value!r}")
        return value

    def parse(self, text, *, effect=""):
        """Convert command-line text (``"0.6"``, ``"true"``, ``"wrap"``) and check it."""
        where = f"{effect}.{self.name}" if effect else self.name
        if self.kind == "bool":
            low = text.strip().lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError(f"{where}: expected true or false, got {text!r}")
        if self.kind == "enum":
            return self.check(text.strip(), effect=effect)
        if not _DECIMAL.fullmatch(text):
            raise ValueError(f"{where}: expected a number (plain decimal, such as 0.6 or "
                             f"1e-3), got {text!r}")
        return self.check(float(text), effect=effect)

    def describe(self):
        """Tooltip text: the doc line with unit and range."""
        bits = [self.doc.rstrip(".")]
        if self.unit:
            bits.append(f"in {self.unit}")
        if self.kind in ("float", "int") and not self.choices:
            bits.append(f"range {self.min} to {self.max}")
        if self.choices:
            bits.append("one of " + ", ".join(str(c) for c in self.choices))
        return "; ".join(b for b in bits if b)


@dataclass(frozen=True)
class Effect:
    """One effect of the chain.

    name: identifier used in chains, presets and ``--effects``.
    label: the artist-facing name ("Glare").
    params: its :class:`Param` rows, in display order.
    passes: render passes it always needs besides the image (e.g. ``("depth",)``).
    optional_passes: passes it uses when present, as ``{pass: (param, value)}``: the
      pass is needed when that parameter has that value (glare's weight source).
    strength: name of the parameter whose zero value makes the effect a no-op, or "".
    doc: one line.
    """

    name: str
    label: str
    params: tuple
    passes: tuple = ()
    optional_passes: dict = field(default_factory=dict)
    strength: str = ""
    doc: str = ""

    def param(self, name):
        for p in self.params:
            if p.name == name:
                return p
        known = ", ".join(p.name for p in self.params)
        raise ValueError(f"{self.name}: unknown setting {name!r} (known: {known})")

    def defaults(self):
        return {p.name: p.default for p in self.params}

    def settings(self, given=None):
        """Full settings: defaults overridden by ``given``, every value checked."""
        out = self.defaults()
        for key, value in (given or {}).items():
            out[key] = self.param(key).check(value, effect=self.name)
        return out

    def is_active(self, settings):
        """False when the strength parameter is zero (the effect changes nothing)."""
        return not self.strength or settings.get(self.strength, 1) != 0

    def needs(self, settings):
        """The passes this effect needs with ``settings``, as a dict pass -> reason."""
        out = {"image": f"{self.name}: the rendered colour"}
        for p in self.passes:
            out[p] = f"{self.name}: always uses the {p} pass"
        for p, (param, value) in self.optional_passes.items():
            if settings.get(param) == value:
                out[p] = f"{self.name}: {param} = {value!r}"
        return out


def modules():
    """The core modules that declare effects (``EFFECT`` or ``EFFECTS``), in
    pipeline order."""
    from . import dof, filters, glare, haze

    return (dof, haze, glare, filters)


def declared(module):
    """The :class:`Effect` objects ``module`` declares."""
    single = getattr(module, "EFFECT", None)
    return ([single] if single is not None else []) + list(getattr(module, "EFFECTS", ()))


def _collect():
    return {e.name: e for m in modules() for e in declared(m)}


def effects():
    """All effects by name, in their natural pipeline order."""
    global _EFFECTS
    if _EFFECTS is None:
        _EFFECTS = _collect()
    return _EFFECTS


_EFFECTS = None


def effect(name):
    """The :class:`Effect` called ``name``, or a ValueError listing the known ones."""
    table = effects()
    if name not in table:
        raise ValueError(f"unknown effect {name!r} (known: {', '.join(table)})")
    return table[name]
