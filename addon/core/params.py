"""The table of effect parameters: the one place where each effect's settings are
named, typed, ranged and described.

Every other part of RTFX derives from it: the numpy core takes these names as
keyword arguments, the node groups take their socket names, ranges and tooltips
from it, the scene's effect chain and the preset files are validated against it,
and the CLI's ``--set effect.param=value`` is parsed with it. Pure Python data.

Each row also says where it goes on the node group: a socket (named by its label), a
structural choice that selects which variant of the group is built, both, or
neither (a setting of the render path only); and, for lens settings, the field of
the scene camera that fills it. Each effect module of the core declares its
:class:`Effect` (rows, node group, passes, entry point);
:data:`addon.core.effects.REGISTRY` lists them in pipeline order.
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
    socket: the effect's node group has an input socket for it, named ``label``.
    variant: its value selects the structure of the node group (which variant is
      built: streak branches, glow passes, blur levels); with ``socket`` off it is
      not on the node at all once the group is built.
    socket_when: the variant key that must be true for the socket to be built
      ("" : always).
    camera: the scene camera field that fills it when the effect takes the lens
      from the camera ("lens", "dof.aperture_fstop", ...; "" : none).
    A row with neither ``socket`` nor ``variant`` is a setting of the render path
    only (glare's afterimage, depth of field's Use Scene Camera).
    soft_max: the top of a slider's drag range where it is below ``max`` (None: ``max``).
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
    socket: bool = True
    variant: bool = False
    socket_when: str = ""
    camera: str = ""
    soft_max: float | None = None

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

    def describe(self, *, low=None, high=None, extra=""):
        """Tooltip text, the one convention of every tooltip made from a row: the doc
        line, its unit, its range (``low``/``high`` where a node group narrows it) or
        choices, and ``extra``, separated by semicolons."""
        bits = [self.doc.rstrip(".")]
        if self.unit:
            bits.append(f"in {self.unit}")
        if self.kind in ("float", "int") and not self.choices:
            lo = self.min if low is None else low
            hi = self.max if high is None else high
            bits.append(f"range {lo:g} to {hi:g}" if low is not None or high is not None
                        else f"range {lo} to {hi}")
        if self.choices:
            bits.append("one of " + ", ".join(str(c) for c in self.choices))
        if extra:
            bits.append(extra)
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
    group: the name of its node group ("RTFX Glare"), or "" when it has none.
    ports: the group's inputs that are not settings (:class:`Port`: the image, the
      passes that feed it, camera facts), each placed before the settings or after
      the setting it names.
    entry: the core function that applies it, ``entry(image, passes, **settings)``
      returning the new image (a chain effect has one; a table of settings that is
      not a chain effect, such as the reduced-buffer render's, has none).
    stateful: it keeps state across the frames of a shot: ``entry`` takes
      ``state=`` (glare's afterimage).
    notes: optional ``notes(settings, width=, height=)`` giving lines of text about
      the settings at a render size (the chain panel shows them), or None.
    """

    name: str
    label: str
    params: tuple
    passes: tuple = ()
    optional_passes: dict = field(default_factory=dict)
    strength: str = ""
    doc: str = ""
    group: str = ""
    ports: tuple = ()
    entry: object = field(default=None, compare=False, repr=False)
    stateful: bool = False
    notes: object = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        names = [p.name for p in self.params]
        dup = next((n for n in names if names.count(n) > 1), None)
        if dup:
            raise ValueError(f"{self.name}: setting {dup!r} is listed twice")
        for port in self.ports:
            if port.after and port.after not in names:
                raise ValueError(f"{self.name}: port {port.label!r} follows unknown setting "
                                 f"{port.after!r}")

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

    def sockets(self, variant=None):
        """The rows that are inputs of the node group, in interface order: the ports
        placed first, then each socket setting followed by the ports placed after it.
        With ``variant`` (the built group's structure), a setting whose socket is
        built only for some variants (``socket_when``) is left out where it is not."""
        if not self.group:
            return ()
        out = [p for p in self.ports if not p.after]
        for param in self.params:
            if param.socket and (variant is None or not param.socket_when
                                 or variant.get(param.socket_when)):
                out.append(param)
            out += [p for p in self.ports if p.after == param.name]
        return tuple(out)

    def socket(self, name):
        """The input row (setting or port) called ``name``, for a node spec; a
        ValueError naming it when the group has no such socket."""
        for row in self.sockets():
            if row.name == name:
                return row
        known = ", ".join(r.name for r in self.sockets())
        raise ValueError(f"{self.group or self.name}: {name!r} is not a socket of the group "
                         f"(sockets: {known})")

    def variant_settings(self):
        """Names of the settings that select the group's structure."""
        return tuple(p.name for p in self.params if p.variant)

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


@dataclass(frozen=True)
class Port:
    """An input of an effect's node group that is not one of its settings: the
    image, a render pass, or a fact of the scene camera.

    name: snake_case identifier (``"depth"``, ``"sensor_fit"``).
    label: the socket name (``"Depth"``).
    kind: the socket type: ``"RGBA"``, ``"VALUE"``, ``"INT"``, ``"BOOLEAN"``, ``"VECTOR"``.
    default, min, max: the socket's default value and range (None: not set).
    doc: the socket's tooltip.
    feed: the render pass that feeds it (``"depth"``, ``"glare_weight"``,
      ``"normal"``), or "".
    camera: the camera fact that fills it (``"sensor_fit"``, ``"ortho"``), or "".
    after: the setting whose socket it follows; "" puts it before the settings.
    """

    name: str
    label: str
    kind: str = "VALUE"
    default: object = None
    min: float | None = None
    max: float | None = None
    doc: str = ""
    feed: str = ""
    camera: str = ""
    after: str = ""

