"""``apply INPUT [INPUT ...] -o OUTPUT``: apply the effect chain to existing
renders without rendering.

Inputs: OpenEXR files as renderers and compositors write them (a root RGBA
beauty plus layers, Blender multilayer, single-layer RGBA + Z, multi-part and
multi-view; ``--layer``, ``--part`` and ``--view`` choose, see
:mod:`addon.passes.exr_layers`), or any image Blender reads (colour only:
effects that need other passes refuse them). The display window is the frame.
Several inputs are one image sequence, processed in the order given, so
afterimages carry across them.

Every input is checked before anything is written: a missing, truncated or
unsound file, or one that lacks a pass the chain needs, ends the run with exit
status 2 and a message naming the file. A file whose data turns out damaged
while it is read fails alone (exit status 1); the other inputs are still written.

Output: with one input, ``-o`` is the output file (its extension picks the
format: .exr, .png, .tif, .jpg) or an existing folder; with several, a folder,
and each output is named after its input with ``--format`` (default: the input's
extension). Colour is written with the Standard view transform (an sRGB image
read and written again is unchanged). With glare's ``weight_source=alpha`` the
inputs are RGBA8 luminance-in-alpha images: a PNG is read as its raw bytes (RGB
as stored, alpha straight), as :func:`addon.core.hdr_alpha.save_png` writes them. Every input is checked before anything is
written (exit 2); outputs never overwrite an input and appear whole (temporary
name, then rename).
"""

import os
import sys

from ..cli import UsageError
from . import chain_args
from .write import ALPHA_MODES, DEFAULT_ALPHA, FORMATS


def add_arguments(parser):
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="EXR or image files")
    parser.add_argument("-o", "--output", required=True, metavar="OUTPUT",
                        help="output file, or folder for several inputs")
    parser.add_argument("--format", default="", choices=[""] + [e[1:] for e in FORMATS],
                        help="output file type when -o is a folder")
    parser.add_argument("--layer", default="", metavar="NAME",
                        help="EXR layer holding the beauty (a Blender view layer, a layer "
                             "prefix or a part name); default: the first beauty")
    parser.add_argument("--part", default="", metavar="INDEX|NAME",
                        help="multi-part EXR: the part to read")
    parser.add_argument("--view", default="", metavar="NAME",
                        help="multi-view EXR: the view to read; default: left, else the "
                             "default view")
    parser.add_argument("--alpha", default=DEFAULT_ALPHA, choices=list(ALPHA_MODES),
                        help="output alpha: " + "; ".join(f"{k}: {v}" for k, v in ALPHA_MODES.items()))
    parser.add_argument("--camera-from", default="", metavar="SCENE.blend[:CAMERA]",
                        help="take the depth-of-field lens from this camera (default: the "
                        "camera record kept passes carry in their header)")
    chain_args.add_arguments(parser)


def output_paths(inputs, output, fmt=""):
    """The output path of each input; UsageError for a bad ``-o``."""
    folder = os.path.isdir(output) or len(inputs) > 1 or output.endswith(os.sep)
    if not folder:
        ext = os.path.splitext(output)[1].lower()
        if ext not in FORMATS:
            raise UsageError(f"-o {output!r}: unknown output type {ext!r} (use {', '.join(FORMATS)})")
        paths = [output]
    else:
        if os.path.isfile(output):
            raise UsageError(f"-o {output!r}: several inputs need an output folder")
        paths = []
        for path in inputs:
            stem, ext = os.path.splitext(os.path.basename(path))
            ext = f".{fmt}" if fmt else ext.lower()
            if ext not in FORMATS:
                raise UsageError(f"{path}: cannot write {ext!r} files; choose --format")
            paths.append(os.path.join(output, stem + ext))
    sources = {os.path.realpath(p) for p in inputs}
    for path in paths:
        if os.path.realpath(path) in sources:
            raise UsageError(f"-o: {path!r} would overwrite an input")
    if len(set(paths)) != len(paths):
        raise UsageError("-o: two inputs would write the same output file")
    return paths


def _coverage(chain):
    """Whether image alpha is coverage (not luminance-in-alpha glare weight)."""
    from ..core import pipeline

    return not any(n == "glare" and s.get("weight_source") == "alpha"
                   for n, s in pipeline.active(chain))


def _check_inputs(args, needed):
    """Check every input before anything is written; UsageError names the file."""
    from .enable import PASSES
    from .exr_check import ExrError, check, is_exr
    from .exr_layers import select
    from .read import DamagedImage, load_pixels

    checked, errors = {}, []
    for path in args.inputs:
        if not os.path.isfile(path):  # a FIFO would block the first read: never open one
            what = "not a regular file" if os.path.exists(path) else "no such file"
            errors.append(f"INPUT {path!r}: {what}")
            continue
        try:
            if is_exr(path):
                exr = check(path)
                select(exr, needed, layer=args.layer, part=args.part, view=args.view)
                checked[path] = exr
                continue
            load_pixels(path)
        except DamagedImage:
            pass  # readable, damaged data: this input fails alone when it is read (exit 1)
        except (ExrError, ValueError) as exc:
            errors.append(f"INPUT {exc}")
            continue
        for name in needed:
            if name != "image":
                why = "; ".join(needed[name])
                errors.append(
                    f"INPUT {path!r}: a plain image holds colour only, and the chain needs "
                    f"the {PASSES[name].socket} pass ({why}); use an OpenEXR file with it"
                )
                break
    if errors:
        more = f"\n{len(errors)} of {len(args.inputs)} inputs refused; nothing written" \
            if len(args.inputs) > 1 else ""
        raise UsageError("\n".join(errors) + more)
    if any((args.layer, args.part, args.view)) and not checked:
        raise UsageError("--layer, --part and --view choose inside OpenEXR files; no INPUT is one")
    return checked


def _read(source, exr, needed, args, coverage):
    from .read import read_exr, read_picture

    if exr is None:
        return read_picture(source, coverage=coverage), []
    passes, selection = read_exr(source, list(needed), layer=args.layer, part=args.part,
                                 view=args.view, exr=exr)
    notes = [f"{name} from {s.label}" for name, s in selection.sources.items()]
    return passes, selection.notes + notes


def _camera_from(spec):
    """The camera record of ``--camera-from`` (None when not given); exit 2 if bad."""
    if not spec:
        return None
    from ..scene.camera import record_from_blend

    try:
        return record_from_blend(spec)
    except (ValueError, OSError, RuntimeError) as exc:
        raise UsageError(str(exc)) from None


def _with_camera(chain, given, source):
    """The chain with the camera of ``--camera-from`` or of the input's header applied
    to its DOF items (Use Scene Camera on), and the camera's extra arguments; the
    chain unchanged when neither has one (saying so for each DOF item that wanted a
    camera)."""
    from ..scene.camera import (
        LENS_KEYS,
        cameraless_lens,
        chain_with_lens,
        ignored_lens,
        record_from_exr,
    )
    from .read import is_exr

    record = given or (record_from_exr(source) if is_exr(source) else None)
    if not record:
        for line in cameraless_lens(chain):
            print(f"rtfx: note: {source}: {line} (no camera record in its header; give "
                  "--camera-from SCENE.blend[:CAMERA] or set dof.use_camera=false)",
                  file=sys.stderr)
        return chain, None
    lens = {k: record[k] for k in LENS_KEYS if k in record}
    for line in ignored_lens(chain, lens):
        print(f"rtfx: warning: {source}: {line}", file=sys.stderr)
    from ..core import pipeline

    extra = ({"dof": {"sensor_fit": record["sensor_fit"], "ortho": record["ortho"]}}
             if any(n == "dof" for n, _ in pipeline.active(chain)) else None)
    return chain_with_lens(chain, lens), extra


def run(args):
    import time

    from ..core import pipeline, threads
    from .job import new_afterimage
    from .write import finish_alpha, output_scene, remove_scene, write_image

    if args.effects is None and not args.preset and not args.overrides:
        raise UsageError("no effect to apply: give --effects LIST, --preset FILE or --set "
                         "EFFECT.SETTING=VALUE (--effects \"\" converts without effects)")
    try:
        chain = chain_args.build_chain(args)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    needed = pipeline.needed_passes(chain)
    paths = output_paths(args.inputs, args.output, args.format)
    checked = _check_inputs(args, needed)
    if not pipeline.active(chain) and args.effects != "":
        print("rtfx: note: the chain has no active effect (all disabled or at zero "
              "strength): the inputs are converted unchanged", file=sys.stderr)
    coverage = _coverage(chain)
    afterimage = new_afterimage(chain)
    given = _camera_from(args.camera_from)
    failed = []
    for source, target in zip(args.inputs, paths, strict=True):
        scene = None
        try:
            scene = output_scene(target)
            passes, notes = _read(source, checked.get(source), needed, args, coverage)
            for note in notes:
                print(f"{source}: {note}", flush=True)
            lens_chain, extra = _with_camera(chain, given, source)
            started = time.perf_counter()
            image = finish_alpha(pipeline.run(lens_chain, passes, afterimage=afterimage,
                                              extra=extra), args.alpha)
            post = time.perf_counter() - started
            write_image(image, target, scene)
            print(f"{source}: post {post:.3f} s -> {target}", flush=True)
        except Exception as exc:  # one failed input must not stop the others
            failed.append((source, exc))
            print(f"{source}: FAILED: {exc}", file=sys.stderr)
        finally:
            if scene is not None:
                remove_scene(scene)
    threads.release()  # the effects' scratch buffers, kept from frame to frame
    if failed:
        print(f"rtfx: {len(failed)} of {len(paths)} inputs failed", file=sys.stderr)
        return 1
    return 0
