"""Reading and writing preset files, and the presets shipped with RTFX.

Reading never runs anything: the file is size-limited UTF-8 JSON, parsed with the
standard ``json`` module (no NaN/Infinity, no duplicate keys, no integers longer
than :data:`MAX_DIGITS` digits, which no float holds), then checked by
:func:`addon.presets.schema.validate`. Only regular files are read: a FIFO, a
device or a folder is refused without being opened for reading (a FIFO would
block until something writes to it). Writing is atomic (a temporary file beside
the target, then a rename), so a failed save never leaves half a preset.
"""

import json
import os
import stat

from ..util.atomic import write_text
from . import schema

#: Largest preset file read or written, in bytes (a full chain is a few kilobytes).
MAX_BYTES = 256 * 1024

LIBRARY = os.path.join(os.path.dirname(__file__), "library")
SUFFIX = ".json"
#: Longest integer read: 10**308 is about the largest float, so more digits can only
#: overflow.
MAX_DIGITS = 309


def _no_duplicates(pairs):
    out = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def _no_constant(name):
    raise ValueError(f"{name} is not allowed (numbers must be finite)")


def _int(text):
    if len(text.lstrip("-")) > MAX_DIGITS:
        raise ValueError(f"a number of {len(text.lstrip('-'))} digits is too large "
                         f"(at most {MAX_DIGITS})")
    return int(text)


def parse(text, *, registry=None):
    """Parse preset JSON text and validate it; ValueError on any problem."""
    if len(text.encode("utf-8")) > MAX_BYTES:
        raise ValueError(f"larger than {MAX_BYTES} bytes")
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates, parse_constant=_no_constant,
                          parse_int=_int)
    except json.JSONDecodeError as exc:
        raise ValueError(f"not valid JSON: {exc}") from None
    except RecursionError:
        raise ValueError("not a preset: nested too deeply") from None
    return schema.validate(data, registry=registry)


def dumps(preset, *, registry=None):
    """The JSON text of ``preset`` (validated first): UTF-8, indented, one final newline."""
    preset = schema.validate(preset, registry=registry)
    text = json.dumps(preset, indent=2, ensure_ascii=False, allow_nan=False) + "\n"
    if len(text.encode("utf-8")) > MAX_BYTES:
        raise ValueError(f"preset: larger than {MAX_BYTES} bytes")
    return text


def load_preset(path, *, registry=None):
    """Read and validate the preset file at ``path``.

    Returns the canonical preset dict (see :func:`addon.presets.schema.validate`).
    Raises ValueError starting with the path for a missing, unreadable, oversized,
    malformed or invalid file.
    """
    try:
        raw = _read_regular(path, MAX_BYTES + 1)
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the preset ({exc.strerror or exc})") from None
    if len(raw) > MAX_BYTES:
        raise ValueError(f"{path}: larger than {MAX_BYTES} bytes, not a preset")
    try:
        text = raw.decode("utf-8")
        return parse(text, registry=registry)
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text, not a preset") from None
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def _read_regular(path, limit):
    """Up to ``limit`` bytes of the regular file ``path``. Opened without blocking and
    checked with fstat before reading, so a FIFO or device is refused, not waited on."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = "a folder" if stat.S_ISDIR(mode) else "not a regular file"
            raise ValueError(f"{path}: {kind}, not a preset")
        with os.fdopen(fd, "rb") as f:
            fd = None
            return f.read(limit)
    finally:
        if fd is not None:
            os.close(fd)


def save_preset(path, preset, *, registry=None):
    """Validate ``preset`` and write it to ``path`` atomically (nothing is written
    when it is invalid). Returns the path."""
    text = dumps(preset, registry=registry)
    try:
        write_text(path, text)
    except OSError as exc:
        raise ValueError(f"{path}: cannot write the preset ({exc.strerror or exc})") from None
    return path


def export_chain(path, chain, *, name, description="", registry=None):
    """Write ``chain`` as a preset file with every setting in full."""
    preset = schema.from_chain(chain, name=name, description=description, registry=registry)
    return save_preset(path, preset, registry=registry)


def import_chain(path, *, include_disabled=False, registry=None):
    """Read a preset file and return its chain (see :func:`schema.to_chain`)."""
    return schema.to_chain(load_preset(path, registry=registry),
                           include_disabled=include_disabled, registry=registry)


def library():
    """The shipped presets: sorted list of names (file names without ``.json``)."""
    return sorted(f[: -len(SUFFIX)] for f in os.listdir(LIBRARY) if f.endswith(SUFFIX))


def library_path(name):
    """Path of the shipped preset ``name``; ValueError listing the names otherwise."""
    names = library()
    if name not in names:
        raise ValueError(f"unknown shipped preset {name!r} (known: {', '.join(names)})")
    return os.path.join(LIBRARY, name + SUFFIX)


def load_library(name):
    """Load the shipped preset ``name``."""
    return load_preset(library_path(name))
