"""``apply INPUT [INPUT ...] -o OUTPUT``: apply the effect chain to existing
renders without rendering.

Inputs: multilayer EXRs (the Depth pass and the ``rtfx_luminance`` AOV are read
when the chain needs them), single-layer EXRs or any image Blender reads (colour
only: effects that need other passes refuse them). Several inputs are one image
sequence, processed in the order given, so afterimages carry across them.

Output: with one input, ``-o`` is the output file (its extension picks the
format: .exr, .png, .tif, .jpg) or an existing folder; with several, a folder,
and each output is named after its input with ``--format`` (default: the input's
extension). Colour is written with the Standard view transform (an sRGB image
read and written again is unchanged). Every input is checked before anything is
written (exit 2); outputs never overwrite an input and appear whole (temporary
name, then rename).
"""

import os
import sys

from ..cli import UsageError
from . import chain_args
from .write import FORMATS


def add_arguments(parser):
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="EXR or image files")
    parser.add_argument("-o", "--output", required=True, metavar="OUTPUT",
                        help="output file, or folder for several inputs")
    parser.add_argument("--format", default="", choices=[""] + [e[1:] for e in FORMATS],
                        help="output file type when -o is a folder")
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


def _check_inputs(inputs, needed):
    from .enable import PASSES
    from .read import available, is_exr, load_pixels, read_exr_header

    for path in inputs:
        if not os.path.isfile(path):
            raise UsageError(f"INPUT {path!r}: no such file")
        try:
            if is_exr(path):
                read_exr_header(path)
                have = available(path)
            else:
                load_pixels(path)
                have = {"image"}
        except ValueError as exc:
            raise UsageError(f"INPUT {exc}") from None
        for name in needed:
            if name not in have:
                why = "; ".join(needed[name])
                raise UsageError(
                    f"INPUT {path!r}: has no {PASSES[name].socket} pass, which the chain "
                    f"needs ({why}); use a multilayer EXR with that pass"
                )


def run(args):
    import time

    from ..core import pipeline
    from .job import new_afterimage
    from .read import read_inputs
    from .write import output_scene, remove_scene, write_image

    try:
        chain = chain_args.build_chain(args)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    needed = pipeline.needed_passes(chain)
    paths = output_paths(args.inputs, args.output, args.format)
    _check_inputs(args.inputs, needed)
    afterimage = new_afterimage(chain)
    failed = []
    for source, target in zip(args.inputs, paths, strict=True):
        scene = output_scene(target)
        try:
            passes = read_inputs(source, list(needed))
            started = time.perf_counter()
            image = pipeline.run(chain, passes, afterimage=afterimage)
            post = time.perf_counter() - started
            write_image(image, target, scene)
            print(f"{source}: post {post:.3f} s -> {target}", flush=True)
        except (ValueError, RuntimeError, OSError) as exc:
            failed.append((source, exc))
            print(f"{source}: FAILED: {exc}", file=sys.stderr)
        finally:
            remove_scene(scene)
    if failed:
        print(f"rtfx: {len(failed)} of {len(paths)} inputs failed", file=sys.stderr)
        return 1
    return 0
