"""The effect chain of a command line: ``--preset``, ``--effects`` and ``--set``,
shared by the ``render``, ``apply`` and ``passes`` subcommands.

Precedence: the base chain is the preset (a file, or the name of a shipped
preset) when given, else the scene's own chain (``render`` and ``passes`` on a
.blend), else empty. ``--effects a,b`` then picks which effects run and in which
order, keeping the base chain's settings for effects it has and defaults for the
others. ``--set effect.setting=value`` overrides last.
"""

import os

from ..core import pipeline
from ..core.chain import Chain


def add_arguments(parser):
    parser.add_argument("--preset", default="", metavar="FILE",
                        help="preset file (JSON) or the name of a shipped preset")
    parser.add_argument("--effects", default=None, metavar="LIST",
                        help="comma-separated effects to run, in order (e.g. glare,dof)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="EFFECT.SETTING=VALUE", help="override one setting (repeatable)")


def load_preset_chain(text):
    """The chain of the preset ``text`` (a path or a shipped preset's name)."""
    from .. import presets

    path = text
    if not os.path.isfile(path) and os.sep not in text and not text.endswith(".json"):
        path = presets.library_path(text)
    return presets.import_chain(path)


def build_chain(args, base=None):
    """The chain the arguments describe, checked once (a
    :class:`~addon.core.chain.Chain`); ValueError names the bad argument.

    base: the scene's chain, used when there is no ``--preset``."""
    chain = [] if base is None else list(base)
    if args.preset:
        try:
            chain = load_preset_chain(args.preset)
        except ValueError as exc:
            raise ValueError(f"--preset: {exc}") from None
    if args.effects is not None:
        names = pipeline.parse_effects(args.effects)
        by_name = {}
        for _, name, settings, _ in pipeline.chain_items(chain):
            by_name.setdefault(name, settings)
        chain = [(n, dict(by_name.get(n, {}))) for n in names]
    if args.overrides:
        chain = pipeline.parse_set(args.overrides, chain)
    return Chain.of(chain)
