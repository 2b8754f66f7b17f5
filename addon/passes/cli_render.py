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

The active view layer is rendered (``--view-layer NAME`` another, ``all`` each in
turn into its own subfolder), the other layers off. The scene's compositor tree is
not run unless ``--keep-compositor``. ``--path numpy|nodes|auto`` (default auto):
the chain applied by the numpy core to a passes file, or built as RTFX node groups
in a temporary compositor tree run within the render (no passes file); auto takes
the cheaper, and the log says which path and why (a job the node path cannot
render, such as one with afterimages, takes the numpy path and says what stands in
the way). ``--format`` replaces the scene's output
format; a multilayer EXR gets the finished frame as the layer's Combined pass.
Output folders are tested for writing before the first frame (exit 2), and what
killed runs left there and in the temporary directory is removed.
"""

import os
import re
import sys

from ..cli import UsageError
from ..util.session import registered
from . import chain_args, frames, reduced, render_nodes
from .write import FORMAT_NAMES, set_format

ALL_LAYERS = "all"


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
    parser.add_argument("--format", default="", choices=[""] + list(FORMAT_NAMES),
                        help="output file type instead of the scene's")
    parser.add_argument("--view-layer", default="", metavar="NAME",
                        help="the view layer to render (default: the active one); all: "
                        "each enabled layer in turn, each into its own subfolder")
    parser.add_argument("--keep-compositor", action="store_true",
                        help="run the scene's own compositor tree first, the effects on "
                        "its result (otherwise the effects work on the raw render)")
    parser.add_argument("--path", default=render_nodes.DEFAULT_PATH, dest="render_path",
                        choices=render_nodes.PATHS,
                        help="how the chain runs: " + "; ".join(
                            f"{k}: {v}" for k, v in render_nodes.PATH_HELP.items()))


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
    if args.format:
        set_format(scene.render.image_settings, args.format)


def view_layers(scene, name):
    """The view layers to render: the active one, the one called ``name``, or for
    ``all`` every layer the scene renders (``use`` on)."""
    import bpy

    if not name:
        return [bpy.context.view_layer if bpy.context.scene == scene else scene.view_layers[0]]
    if name == ALL_LAYERS:
        layers = [layer for layer in scene.view_layers if layer.use]
        if not layers:
            raise UsageError(f"--view-layer all: the scene {scene.name!r} renders no view layer "
                             "(every layer's Use for Rendering is off)")
        return layers
    if name not in scene.view_layers:
        known = ", ".join(repr(layer.name) for layer in scene.view_layers)
        raise UsageError(f"--view-layer: no view layer {name!r} in scene {scene.name!r} "
                         f"(has: {known}; or all)")
    return [scene.view_layers[name]]


def run(args):
    # The scene's effect chain and its water live in RTFX properties and handlers.
    with registered():
        return _run(args)


def _run(args):
    import bpy

    from .. import compat
    from . import job
    from .scene_file import missing_files, open_scene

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
    if small is not None and args.keep_compositor:
        raise UsageError("--keep-compositor: not with a reduced-resolution buffer (it is "
                         "blended into the raw render, before any compositor tree)")
    if scene.render.is_movie_format:
        raise UsageError(f"SCENE {args.scene!r}: the output is a movie; RTFX writes image "
                         "files, choose an image format in the scene's output settings")
    if frame_list is None:
        frame_list = list(range(scene.frame_start, scene.frame_end + 1, scene.frame_step))
    if chunk:
        frame_list = frames.chunk(frame_list, *chunk)
    layers = view_layers(scene, args.view_layer)
    # One layer: the usual names; several: each layer's frames in its own subfolder.
    subfolders = [job.layer_folder(layer.name) if len(layers) > 1 else "" for layer in layers]
    if len(set(subfolders)) != len(subfolders):
        raise UsageError("--view-layer all: two view layers' names give the same folder name")

    def path_of(frame, sub=""):
        return job.output_path(scene, frame, args.output, subfolder=sub)

    protected = {os.path.realpath(bpy.data.filepath)} if bpy.data.filepath else set()
    paths = [path_of(frame, sub) for sub in subfolders for frame in frame_list]
    for path in paths:
        if os.path.realpath(path) in protected or path.lower().endswith(".blend"):
            raise UsageError(f"output {path!r} would overwrite the scene file; use -o DIR")
    if not frame_list:
        print("rtfx: no frames to render (empty chunk)")
        return 0
    folders = job.output_folders(paths, keep_passes=args.keep_passes)
    try:
        job.check_writable(folders)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    for path in job.remove_leftovers(folders):
        print(f"rtfx: removed {path} (left by a run that ended)")
    for note in (job.compositor_note(scene, args.keep_compositor), job.sequencer_note(scene),
                 job.format_note(scene)):
        if note:
            print(note)
    for layer in layers:
        if not layer.use:
            print(f"rtfx: view layer {layer.name!r} has Use for Rendering off; it is rendered "
                  "all the same (--view-layer picks another)")
    for line in missing_files():
        print(f"rtfx: warning: {line}; the frames render without them", file=sys.stderr)
    from ..scene.camera import ignored_lens, lens_settings

    for line in ignored_lens(chain, lens_settings(scene)):
        print(f"rtfx: warning: {line}", file=sys.stderr)
    # Without a tree of the scene's there is nothing to keep: the raw render it is.
    keep_compositor = args.keep_compositor and compat.scene_compositor(scene) is not None
    render_path, why = render_nodes.choose(args.render_path, chain, scene,
                                           keep_compositor=keep_compositor, reduced=small,
                                           keep_passes=args.keep_passes)
    print(f"rtfx: render path {render_path}: {why}", flush=True)
    first = frame_list[0]
    preroll = [f for f in range(first - args.afterimage_preroll, first) if f >= scene.frame_start]
    failed = []
    for layer, sub in zip(layers, subfolders, strict=True):
        if len(layers) > 1:
            print(f"rtfx: view layer {layer.name!r}", flush=True)
        for result in job.frames(scene, chain, frame_list, lambda f, s=sub: path_of(f, s),
                                 preroll=preroll, view_layer=layer,
                                 keep_passes=args.keep_passes, skip_existing=args.skip_existing,
                                 keep_compositor=keep_compositor, reduced=small,
                                 render_path=render_path):
            print(result.line(), flush=True)
            if result.error:
                failed.append((layer.name, result))
    if failed:
        total = len(frame_list) * len(layers)
        print(f"rtfx: {len(failed)} of {total} frames failed:", file=sys.stderr)
        for name, result in failed:
            where = f" (view layer {name!r})" if len(layers) > 1 else ""
            print(f"  frame {result.frame}{where}: {result.error}", file=sys.stderr)
        return 1
    return 0
