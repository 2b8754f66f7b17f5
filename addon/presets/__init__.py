"""Presets: data-only JSON files holding an effect chain (a "look"), validated
against the parameter table, that round-trip between the scene, the CLI and files.
Pure Python: no bpy here, so the CLI and the tests use it as it is."""

from .files import (
    MAX_BYTES,
    dumps,
    export_chain,
    import_chain,
    library,
    library_path,
    load_library,
    load_preset,
    parse,
    save_preset,
)
from .schema import VERSION, from_chain, to_chain, validate

__all__ = [
    "MAX_BYTES",
    "VERSION",
    "dumps",
    "export_chain",
    "from_chain",
    "import_chain",
    "library",
    "library_path",
    "load_library",
    "load_preset",
    "parse",
    "save_preset",
    "to_chain",
    "validate",
]
