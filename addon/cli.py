"""Command line: ``python -m addon SUBCOMMAND ...`` from a checkout with the pip bpy
module, or inside Blender::

    blender -b shot.blend --python-expr "import sys, bl_ext.user_default.rtfx.cli as c; sys.exit(c.main())" -- render ...

Each subcommand lives in its own module with ``add_arguments(parser)`` and
``run(args) -> int``. Exit status: 0 success, 1 a failed frame or job, 2 bad arguments.
"""

import argparse
import importlib
import sys

from .version import VERSION

# subcommand -> (module relative to this package, one-line help)
SUBCOMMANDS = {
    "build": ("dev.build", "build and validate the extension zip in dist/"),
    "demo": ("dev.demo", "render the example scene with effects and write the report under out/"),
    "render": ("passes.cli_render", "render a .blend with only the needed passes and apply effects"),
    "apply": ("passes.cli_apply", "apply effects to existing renders (EXR or plain images)"),
    "passes": ("passes.cli_passes", "print which render passes an effect chain needs and why"),
    "bench": ("dev.bench", "print speed and error figures"),
    "presets": ("presets.cli_presets", "list, check, show, import and export look presets"),
    "gloss-mips": ("gloss.cli", "write the gloss-filtered mip levels of an environment as EXRs"),
}


class UsageError(Exception):
    """Bad arguments: the CLI prints the message and exits with status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def _argv_after_blender_separator(argv):
    # Inside Blender, our arguments follow "--"; with python -m they are sys.argv[1:].
    if argv is not None:
        return list(argv)
    if "--" in sys.argv:
        return sys.argv[sys.argv.index("--") + 1 :]
    return sys.argv[1:]


#: Options whose value may start with "-" (negative frames: ``--frames -5--1``),
#: which argparse would otherwise take for an option of its own.
DASH_VALUES = ("--frames", "--frame")


def _join_dash_values(argv):
    out, i = [], 0
    while i < len(argv):
        if argv[i] in DASH_VALUES and i + 1 < len(argv) and argv[i + 1].startswith("-") \
                and argv[i + 1][1:2].isdigit():
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
            continue
        out.append(argv[i])
        i += 1
    return out


def _command_of(argv):
    """The subcommand named in ``argv`` (its first word not starting with "-")."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(only=None):
    """The parser. With ``only`` (a subcommand name) just that subcommand's module is
    imported, so a subcommand that needs no Blender (``presets check``, ``bench
    core``) runs on plain Python; the others are listed by their help line
    (``only=""`` imports none: enough for ``--help`` and ``--version``)."""
    parser = _Parser(prog="rtfx", description=__doc__.split("\n\n")[0])
    parser.add_argument("--version", action="version", version=f"rtfx {VERSION}")
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND", parser_class=_Parser)
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if only is not None and name != only:
            continue
        try:
            module = importlib.import_module(f"{__package__}.{module_name}")
        except ModuleNotFoundError as exc:
            if module_name.startswith("dev.") and exc.name == f"{__package__}.dev":
                raise UsageError(f"{name!r} is a developer tool: run it from a checkout of "
                                 "RTFX (the installed extension leaves it out)") from exc
            raise
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv=None):
    """Run the CLI with ``argv`` (default: the command line) and return its exit status."""
    argv = _join_dash_values(_argv_after_blender_separator(argv))
    try:
        command = _command_of(argv)
        args = build_parser(command or "").parse_args(argv)
        if not getattr(args, "_run", None):
            raise UsageError("choose a subcommand: " + ", ".join(SUBCOMMANDS))
        return int(args._run(args) or 0)
    except UsageError as exc:
        print(f"rtfx: error: {exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help and --version
        return int(exc.code or 0)
