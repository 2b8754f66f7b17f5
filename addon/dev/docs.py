"""``python -m addon.dev.docs -o docs/effects``: the settings tables of the effect pages.

Each page under ``docs/effects/`` is written by hand except its settings tables: a
block between ``<!-- settings: NAME -->`` and ``<!-- end settings -->`` is replaced by
the table of effect ``NAME`` rendered from its parameter rows
(:mod:`addon.core.params`, and the setting tables of the render path's reduced
buffer, of the water reflection and of a water plane), so a renamed, added or re-ranged setting shows up in the
docs with the next run, and ``--check`` (and the test over the committed pages) says
when a page is stale. Every effect of the table must have a block on some page.
"""

import argparse
import os
import re
import sys

from ..core import effects as registry
from ..util.atomic import write_text
from . import REPO

DEFAULT_DIR = os.path.join(REPO, "docs", "effects")

BLOCK = re.compile(r"(<!-- settings: ([a-z0-9_]+) -->\n)(.*?)(<!-- end settings -->)", re.S)


def _number(value):
    if isinstance(value, float) and value == int(value) and abs(value) < 1e6:
        return f"{value:.1f}"
    if not isinstance(value, float):
        return str(value)
    # 1e10, 1e6, 2.5e-7: no "+" and no leading zeros in the exponent.
    return re.sub(r"e\+?(-?)0*(\d)", r"e\1\2", f"{value:g}")


def _value(p, value):
    if p.kind == "bool":
        return "on" if value else "off"
    if p.kind == "enum":
        return f"`{value}`"
    return _number(value)


def _range(p):
    if p.choices:
        return ", ".join(_value(p, c) for c in p.choices)
    if p.kind == "bool":
        return "on, off"
    low = "-inf" if p.min is None else _number(p.min)
    high = "inf" if p.max is None else _number(p.max)
    return f"{low} to {high}"


def _cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def tables():
    """Every table of settings by name: the chain's effects, then the settings that
    are not effects of the chain (the reduced buffer, the water reflection, the water
    plane)."""
    return {e.name: e for e in (*registry.REGISTRY, *registry.TABLES)}


def _on_node(p):
    """Where a row goes on its effect's node group, from its public fields."""
    if p.socket:
        where = f"socket (when built with `{p.socket_when}`)" if p.socket_when else "socket"
        where += "; structural" if p.variant else ""
    else:
        where = "structural" if p.variant else "not on the node"
    return where + (f"; from the camera's `{p.camera}`" if p.camera else "")


def _passes(effect):
    needed = ["the image", *(f"`{name}`" for name in effect.passes)]
    needed += [f"`{name}` when {param} = `{value}`"
               for name, (param, value) in effect.optional_passes.items()]
    return ", ".join(needed)


def table(effect):
    """The Markdown settings table of ``effect`` (an :class:`~addon.core.params.Effect`):
    one row per parameter, in the table's order, from the rows' public fields, with
    where each goes on the effect's node group when it has one."""
    group = f"node group `{effect.group}`" if effect.group else "no node group"
    columns = ["setting", "label", "type", "default", "range", "unit"]
    columns += ["on the node"] * bool(effect.group) + ["what it does"]
    # A table that is not a chain effect (no entry point) renders no passes of its own.
    passes = f"; passes: {_passes(effect)}" if effect.entry is not None else ""
    lines = [
        f"Settings of `{effect.name}` ({effect.label}; {group}{passes}), from the "
        "parameter rows (regenerate with `python -m addon.dev.docs`):",
        "",
        "| " + " | ".join(columns) + " |",
        "|" + "---|" * len(columns),
    ]
    for p in effect.params:
        cells = [f"`{p.name}`", p.label, p.kind, _value(p, p.default), _range(p), p.unit]
        cells += [_on_node(p)] * bool(effect.group) + [p.doc]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def render(text, table_of):
    """``text`` with every settings block replaced by ``table_of(name)``."""
    return BLOCK.sub(lambda m: m.group(1) + table_of(m.group(2)) + m.group(4), text)


def pages(folder):
    """The Markdown pages of ``folder``, sorted by name."""
    return sorted(os.path.join(folder, n) for n in os.listdir(folder) if n.endswith(".md"))


def generate(folder, effects=None):
    """The pages of ``folder`` as they should be: ``{path: (old text, new text)}``.

    Raises ValueError when a block names an effect the table lacks, or an effect of
    the table has no block on any page."""
    effects = tables() if effects is None else effects
    out, seen = {}, set()

    def table_of(name):
        if name not in effects:
            raise ValueError(f"{os.path.basename(path)}: settings block for unknown effect "
                             f"{name!r} (known: {', '.join(effects)})")
        seen.add(name)
        return table(effects[name])

    for path in pages(folder):
        with open(path, encoding="utf-8") as f:
            old = f.read()
        out[path] = (old, render(old, table_of))
    missing = [name for name in effects if name not in seen]
    if missing:
        raise ValueError(f"{folder}: no page has a settings block for {', '.join(missing)} "
                         f"(add '<!-- settings: NAME -->' ... '<!-- end settings -->')")
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m addon.dev.docs", description=__doc__.split("\n")[0])
    parser.add_argument("-o", "--output", default=DEFAULT_DIR,
                        help="the folder of effect pages (default: docs/effects)")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 when a page's tables are stale")
    args = parser.parse_args(argv)
    if not os.path.isdir(args.output):
        parser.error(f"{args.output}: not a folder")
    try:
        result = generate(args.output)
    except ValueError as err:
        print(f"docs: {err}", file=sys.stderr)
        return 2
    stale = [path for path, (old, new) in result.items() if old != new]
    for path in stale:
        if args.check:
            print(f"docs: {path}: settings tables are stale", file=sys.stderr)
        else:
            write_text(path, result[path][1])
            print(f"docs: wrote {path}")
    if not stale:
        print(f"docs: {len(result)} pages up to date")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
