"""``render SCENE.blend``: render frames with only the passes the effect chain
needs, apply the chain with the numpy core and write the results.

Every argument is checked before the first frame renders (exit 2 naming the bad
one). Frames: ``--frame N``, ``--frames 1-240`` (or ``1-10,20``), default the
scene's frame range; ``--chunk I/N`` keeps piece I of N contiguous pieces (farm
machines split a range without overlap). Output: ``-o DIR`` writes
``DIR/<blend name>_####.<ext>`` in the scene's output format, otherwise the
scene's own output path; ``--skip-existing`` leaves frames already written (a
finished frame is only ever renamed into place whole, so an existing file is
complete). Afterimages need the earlier frames: existing frames before a missing
one are rendered again for the afterimage only, and ``--afterimage-preroll N``
renders the N frames before a chunk's first (from the scene's start on) the same
way, so a chunked or resumed run writes the frames an uninterrupted run would. One line per frame is printed; a failed frame makes the exit status 1
after the others finish, and the failures are listed at the end.
SCENE ``-`` (or omitted) is the file already open in Blender; ``--scene NAME``
renders another scene of the file than its active one.
"""

import os
import re
import sys

from ..cli import UsageError
from ..session import registered
from . import chain_args, frames, reduced


def add_arguments(parser):
    parser.add_argument("scene", nargs="?", default="-", metavar="SCENE.blend",
                        help="the .blend to render; - (default) for the file open in Blender")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--frames", default=None,
                       help="frames to render: 1-240, 1-10,20, -5--1 ...")
    which.add_argument("--frame", type=frames.integer, default=None, help="one frame")
    parser.add_argument("--chunk", default="", metavar="I/N", help="render piece I of N")
    parser.add_argument("-o", "--output", default="", metavar="DIR", help="output folder")
    parser.add_argument("--scene", default="", metavar="NAME", dest="scene_name",
                        help="the scene to render, for files with several (default: the "
                        "file's active scene)")
    chain_args.add_arguments(parser)
    parser.add_argument("--engine", default="", help="render engine (e.g. CYCLES)")
    parser.add_argument("--samples", type=frames.integer, default=None, help="render samples")
    size = parser.add_mutually_exclusive_group()
    size.add_argument("--resolution", default="", metavar="WxH", help="e.g. 1920x1080")
    size.add_argument("--percent", type=frames.integer, default=None,
                      help="resolution percentage")
    parser.add_argument("--skip-existing", action="store_true",
                        help="do not render frames whose output file exists")
    parser.add_argument("--afterimage-preroll", type=frames.integer, default=0, metavar="N",
                        help="render the N frames before the first one (not before the "
                        "scene's start) only to build up afterimages; for farm chunks")
    parser.add_argument("--keep-passes", action="store_true",
                        help="also keep each frame's passes as OUTPUT_DIR/passes/NAME.exr")
    reduced.add_arguments(parser)


def _resolution(text):
    m = re.fullmatch(r"\s*([0-9]+)\s*[xX]\s*([0-9]+)\s*", text, re.ASCII)
    if not m or not (4 <= int(m.group(1)) <= 65536 and 4 <= int(m.group(2)) <= 65536):
        raise UsageError(f"--resolution: expected WxH with sides 4 to 65536, got {text!r}")
    return int(m.group(1)), int(m.group(2))


def check_arguments(args):
    """Checks that need no scene; returns (frame list or None, chunk or None, size)."""
    try:
        # "" is a mistake (an unset shell variable), not "every frame": refuse it
        frame_list = frames.parse_frames(args.frames) if args.frames is not None else None
        if args.frame is not None:
            frame_list = frames.parse_frames(str(args.frame))
        chunk = frames.parse_chunk(args.chunk) if args.chunk else None
    except ValueError as exc:
        raise UsageError(f"--{exc}") from None
    size = _resolution(args.resolution) if args.resolution else None
    if args.percent is not None and not 1 <= args.percent <= 32767:
        raise UsageError(f"--percent: must be in [1, 32767], got {args.percent}")
    if args.samples is not None and not 1 <= args.samples <= 16_777_216:
        raise UsageError(f"--samples: must be at least 1, got {args.samples}")
    if not 0 <= args.afterimage_preroll <= 10_000:
        raise UsageError(f"--afterimage-preroll: must be in [0, 10000], got {args.afterimage_preroll}")
    if args.output and os.path.isfile(args.output):
        raise UsageError(f"-o {args.output!r}: is a file; give a folder")
    return frame_list, chunk, size


def apply_overrides(scene, args, size):
    """Engine, samples and resolution from the command line (this run only: the
    .blend is never saved)."""
    if args.engine:
        try:
            scene.render.engine = args.engine
        except TypeError:
            import bpy

            engines = [e.identifier for e in scene.render.bl_rna.properties["engine"].enum_items]
            engines += [getattr(c, "bl_idname", "") for c in bpy.types.RenderEngine.__subclasses__()]
            engines = [e for e in engines if e]
            known = ", ".join(sorted(set(engines)))
            raise UsageError(f"--engine: unknown engine {args.engine!r} (known: {known})") from None
    if args.samples is not None:
        engine = scene.render.engine
        if engine == "CYCLES":
            scene.cycles.samples = args.samples
        elif "EEVEE" in engine:
            scene.eevee.taa_render_samples = args.samples
    if size:
        scene.render.resolution_x, scene.render.resolution_y = size
        scene.render.resolution_percentage = 100
    if args.percent is not None:
        scene.render.resolution_percentage = args.percent


def run(args):
    # The scene's effect chain and its water live in RTFX properties and handlers.
    with registered():
        return _run(args)


def _run(args):
    import bpy

    from . import job
    from .scene_file import open_scene

    frame_list, chunk, size = check_arguments(args)
    try:
        small = reduced.spec_from_args(args)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        scene = open_scene(args.scene, args.scene_name)
        base = job.scene_chain(scene)
        chain = chain_args.build_chain(args, base)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if scene.camera is None:
        raise UsageError(f"SCENE {args.scene!r}: the scene {scene.name!r} has no camera")
    apply_overrides(scene, args, size)
    try:
        small = small or reduced.scene_spec(scene)
        if small is not None:
            reduced.collection_objects(scene, small.collection)
    except ValueError as exc:
        raise UsageError(f"--{exc}") from None
    if scene.render.is_movie_format:
        raise UsageError(f"SCENE {args.scene!r}: the output is a movie; RTFX writes image "
                         "files, choose an image format in the scene's output settings")
    if frame_list is None:
        frame_list = list(range(scene.frame_start, scene.frame_end + 1, scene.frame_step))
    if chunk:
        frame_list = frames.chunk(frame_list, *chunk)

    def path_of(frame):
        return job.output_path(scene, frame, args.output)

    protected = {os.path.realpath(bpy.data.filepath)} if bpy.data.filepath else set()
    for frame in frame_list:
        path = path_of(frame)
        if os.path.realpath(path) in protected or path.lower().endswith(".blend"):
            raise UsageError(f"output {path!r} would overwrite the scene file; use -o DIR")
    if not frame_list:
        print("rtfx: no frames to render (empty chunk)")
        return 0
    from ..camera import ignored_lens, lens_settings

    for line in ignored_lens(chain, lens_settings(scene)):
        print(f"rtfx: warning: {line}", file=sys.stderr)
    first = frame_list[0]
    preroll = [f for f in range(first - args.afterimage_preroll, first) if f >= scene.frame_start]
    failed = []
    # Another scene than the file's active one renders its own first view layer.
    view_layer = None if scene == bpy.context.scene else scene.view_layers[0]
    for result in job.frames(scene, chain, frame_list, path_of, preroll=preroll,
                             view_layer=view_layer,
                             keep_passes=args.keep_passes, skip_existing=args.skip_existing,
                             reduced=small):
        print(result.line(), flush=True)
        if result.error:
            failed.append(result)
    if failed:
        print(f"rtfx: {len(failed)} of {len(frame_list)} frames failed:", file=sys.stderr)
        for result in failed:
            print(f"  frame {result.frame}: {result.error}", file=sys.stderr)
        return 1
    return 0
