"""``presets ACTION ...``: list, check, show, import and export look presets.

Actions::

    presets list [FOLDER]                  shipped presets, and the *.json in FOLDER
    presets check FILE [FILE ...]          validate; exit 2 naming the file and the
                                           path of the first problem in each bad one
    presets show FILE                      the chain, every setting, the passes it needs
    presets export SCENE.blend -o FILE     the scene's effect chain as a preset
    presets apply-to SCENE.blend FILE -o OUT.blend
                                           the preset as the scene's chain, saved as a
                                           new .blend (the input only with --overwrite)
    presets assets -o FOLDER [--overwrite] the RTFX node groups as an asset library
                                           (an existing one only with --overwrite)

FILE may also be the name of a shipped preset (``night_rain_city``). ``list``,
``check`` and ``show`` are plain Python and work without Blender; a preset is only
ever parsed as JSON data and checked against the parameter table, never run.
Files are written whole or not at all (temporary name, then rename) and an existing
file is replaced only with ``--overwrite``.
"""

import os
import sys

from ..cli import UsageError
from ..util.session import registered

ACTIONS = ("list", "check", "show", "export", "apply-to", "assets")


def add_arguments(parser):
    sub = parser.add_subparsers(dest="action", metavar="ACTION")

    p = sub.add_parser("list", help="shipped presets, and the presets in a folder")
    p.add_argument("folder", nargs="?", default="", metavar="FOLDER",
                   help="also list the *.json files in this folder")

    p = sub.add_parser("check", help="validate preset files (exit 2 if any is bad)")
    p.add_argument("files", nargs="+", metavar="FILE")

    p = sub.add_parser("show", help="print a preset's chain and the passes it needs")
    p.add_argument("file", metavar="FILE", help="preset file or shipped preset name")

    p = sub.add_parser("export", help="write a .blend scene's effect chain as a preset")
    p.add_argument("scene", metavar="SCENE.blend", help="the .blend; - for the open file")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="preset file (.json)")
    p.add_argument("--name", default="", help="the look's name (default: from FILE)")
    p.add_argument("--description", default="", help="one paragraph about the look")
    _common(p)

    p = sub.add_parser("apply-to", help="load a preset into a scene's chain, save a new .blend")
    p.add_argument("scene", metavar="SCENE.blend", help="the .blend; - for the open file")
    p.add_argument("file", metavar="FILE", help="preset file or shipped preset name")
    p.add_argument("-o", "--output", default="", metavar="OUT.blend",
                   help="the .blend to write (required unless --overwrite)")
    _common(p)

    p = sub.add_parser("assets", help="export the RTFX node groups as an asset library")
    p.add_argument("-o", "--output", required=True, metavar="FOLDER",
                   help="asset library folder (made if missing)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the RTFX library already in FOLDER")


def _common(p):
    p.add_argument("--scene-name", default="", metavar="NAME",
                   help="which scene of the file (default: its active scene)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file")


def run(args):
    action = getattr(args, "action", None)
    if action is None:
        raise UsageError("presets: choose an action: " + ", ".join(ACTIONS))
    return {
        "list": _list,
        "check": _check,
        "show": _show,
        "export": _export,
        "apply-to": _apply_to,
        "assets": _assets,
    }[action](args)


# --------------------------------------------------------------------------- files


def resolve(text):
    """The path of the preset ``text``: an existing file, else a shipped preset's
    name (no folder, no ``.json``), else ``text`` itself (reading it then fails
    with the path in the message)."""
    from . import files

    if os.path.isfile(text) or os.sep in text or text.endswith(files.SUFFIX):
        return text
    if text in files.library():
        return files.library_path(text)
    return text


def _load(text):
    from . import files

    try:
        return files.load_preset(resolve(text))
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _effects_text(preset):
    names = [i["effect"] if i["enabled"] else f"({i['effect']} off)" for i in preset["chain"]]
    return ", ".join(names) or "no effects"


def _list(args):
    from . import files

    rows = [(name, files.library_path(name)) for name in files.library()]
    if args.folder:
        if not os.path.isdir(args.folder):
            raise UsageError(f"FOLDER {args.folder!r}: no such folder")
        rows += [
            (os.path.splitext(f)[0], os.path.join(args.folder, f))
            for f in sorted(os.listdir(args.folder))
            if f.endswith(files.SUFFIX) and os.path.isfile(os.path.join(args.folder, f))
        ]
    for name, path in rows:
        try:
            preset = files.load_preset(path)
        except ValueError as exc:
            print(f"{name}: INVALID: {str(exc).removeprefix(path + ': ')} [{path}]")
            continue
        print(f"{name}: {preset['name']} ({_effects_text(preset)}) [{path}]")
    return 0


def _check(args):
    from . import files

    bad = 0
    for text in args.files:
        path = resolve(text)
        try:
            preset = files.load_preset(path)
        except ValueError as exc:
            bad += 1
            print(f"rtfx: {exc}", file=sys.stderr)
            continue
        print(f"{path}: ok: {preset['name']} ({_effects_text(preset)})")
    if bad:
        print(f"rtfx: {bad} of {len(args.files)} preset files are invalid", file=sys.stderr)
        return 2
    return 0


def _value_text(value):
    """A setting as it is written in the JSON file."""
    import json

    return json.dumps(value, ensure_ascii=False)


def _show(args):
    from ..core import pipeline
    from ..core.effects import REGISTRY
    from . import schema

    preset = _load(args.file)
    print(f"name: {preset['name']}")
    if preset["description"]:
        print(f"description: {preset['description']}")
    print(f"chain: {len(preset['chain'])} effects")
    for i, item in enumerate(preset["chain"]):
        effect = REGISTRY.effect(item["effect"])
        state = "" if item["enabled"] else " (disabled)"
        print(f"  {i}. {item['effect']}: {effect.label}{state}")
        for p in effect.params:
            given = p.name in item["settings"]
            value = item["settings"][p.name] if given else p.default
            unit = f" {p.unit}" if p.unit else ""
            mark = "" if given else "  (default)"
            print(f"       {p.name} = {_value_text(value)}{unit}{mark}")
    print("passes:")
    for name, reasons in pipeline.needed_passes(schema.to_chain(preset)).items():
        print(f"  {name}: {'; '.join(reasons)}")
    return 0


# --------------------------------------------------------------------------- Blender


def _output(path, args, *, suffix):
    """Check an output path: its extension, and no existing file without --overwrite."""
    if not path.lower().endswith(suffix):
        raise UsageError(f"-o {path!r}: expected a {suffix} file")
    if os.path.isdir(path):
        raise UsageError(f"-o {path!r}: is a folder")
    if os.path.exists(path) and not args.overwrite:
        raise UsageError(f"-o {path!r}: exists; add --overwrite to replace it")
    return path


def _open(args):
    """Open SCENE (RTFX must be registered, see :mod:`addon.util.session`); returns the scene."""
    from ..passes.scene_file import open_scene

    try:
        return open_scene(args.scene, args.scene_name, option="--scene-name")
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _default_name(path):
    # As the panel's export does: the file name without its extension.
    return os.path.splitext(os.path.basename(path))[0]


def _export(args):
    from . import files, schema

    out = _output(args.output, args, suffix=files.SUFFIX)
    name = args.name or _default_name(out)
    _check_scene(args.scene)

    from ..scene import chain

    with registered():
        scene = _open(args)
        try:
            items = chain.chain_from_scene(scene, include_disabled=True)
        except ValueError as exc:
            raise UsageError(f"SCENE {args.scene!r}: scene {scene.name!r}: {exc}") from None
        if not items:
            raise UsageError(
                f"SCENE {args.scene!r}: scene {scene.name!r} has no RTFX effects to export"
            )
        try:
            preset = schema.from_chain(items, name=name, description=args.description)
            files.save_preset(out, preset)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    print(f"{scene.name}: {len(items)} effects ({_effects_text(preset)}) -> {out}")
    return 0


def _check_scene(path):
    from ..passes.scene_file import check_blend

    try:
        check_blend(path)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _blend_output(args):
    _check_scene(args.scene)
    if not args.output:
        if not args.overwrite or args.scene == "-":
            raise UsageError("-o OUT.blend is required (or --overwrite to replace SCENE itself)")
        return args.scene
    if args.scene != "-" and os.path.realpath(args.output) == os.path.realpath(args.scene):
        if not args.overwrite:
            raise UsageError(f"-o {args.output!r} is SCENE itself; add --overwrite to replace it")
        return args.output
    return _output(args.output, args, suffix=".blend")


def _apply_to(args):
    from ..core import pipeline
    from . import schema

    out = _blend_output(args)
    preset = _load(args.file)  # checked before Blender opens anything
    items = schema.to_chain(preset, include_disabled=True)

    from ..passes.scene_file import save_copy
    from ..scene import chain

    with registered():
        scene = _open(args)
        try:
            chain.chain_to_scene(scene, items)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        try:
            save_copy(out)
        except (RuntimeError, OSError) as exc:
            print(f"rtfx: {out}: cannot save the scene ({exc})", file=sys.stderr)
            return 1
    passes = ", ".join(pipeline.needed_passes(schema.to_chain(preset)))
    print(f"{scene.name}: chain from {preset['name']!r} ({_effects_text(preset)}; "
          f"passes: {passes}) -> {out}")
    return 0


def _assets(args):
    from ..nodes import assets

    existing = os.path.join(args.output, assets.LIBRARY_FILE)
    if os.path.lexists(existing) and not args.overwrite:
        raise UsageError(f"-o {args.output!r}: already holds an RTFX asset library "
                         f"({assets.LIBRARY_FILE}); add --overwrite to replace it")
    try:
        result = assets.export_library(args.output)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    for name in result["groups"]:
        print(f"{name}: asset in catalog {assets.CATALOG_PATH!r}")
    print(f"library: {result['blend']}")
    print(f"catalogs: {result['catalogs']}")
    return 0
