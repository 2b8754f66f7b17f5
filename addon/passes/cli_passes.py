"""``passes SCENE.blend [--effects ...] [--preset FILE] [--set ...]``: print which
render passes the chain needs and why, one line per pass (``pass: reason``), the
Blender pass it maps to, and, when the scene has its own compositor tree, a last
line saying that ``render`` does not run it (``compositor: ...``). SCENE may be
``-`` (or omitted) for the file open in Blender; without a scene only the
command-line chain is used."""

from ..cli import UsageError
from ..util.session import registered
from . import chain_args
from .enable import PASSES


def add_arguments(parser):
    parser.add_argument("scene", nargs="?", default="-", metavar="SCENE.blend",
                        help="the .blend whose chain to use; - for the open file")
    chain_args.add_arguments(parser)


def run(args):
    # The scene's effect chain and its water live in RTFX properties and handlers.
    with registered():
        return _run(args)


def _run(args):
    from ..core import pipeline
    from .job import compositor_note, scene_chain
    from .scene_file import open_scene

    try:
        scene = open_scene(args.scene)
        base = scene_chain(scene)
        chain = chain_args.build_chain(args, base)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    for name, reasons in pipeline.needed_passes(chain).items():
        blender = PASSES[name].socket if name in PASSES else "?"
        print(f"{name} ({blender}): {'; '.join(reasons)}")
    note = compositor_note(scene, False)
    if note:
        print(note.replace("rtfx: ", "compositor: ", 1))
    return 0
