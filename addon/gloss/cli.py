"""``gloss-mips INPUT -o DIR``: write the gloss-filtered mip levels of an image (an
equirectangular environment or a flat texture) as EXR files ``DIR/STEM_gloss_NN.exr``,
level 0 (the input, sanitised) first.

Every argument and the input are checked before anything is written (exit 2 naming
the bad one); existing level files are kept unless ``--overwrite`` (exit 2); each
level appears whole (temporary name, then rename); a failed write exits 1.
"""

import os
import sys

from ..cli import UsageError

#: Levels shown by --preview.
PREVIEW_LEVELS = (2, 3, 4, 5)


def add_arguments(parser):
    parser.add_argument("input", metavar="INPUT", help="image file Blender reads (EXR, HDR, PNG, ...)")
    parser.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the levels")
    parser.add_argument("--levels", type=int, default=None,
                        help="number of levels, level 0 included (default: down to 1 pixel)")
    parser.add_argument("--spread", type=float, default=1.0,
                        help="tap offset in texels of the level above, 0 to 4 "
                        "(1: the talk's up/down/left/right; 0: box mips)")
    kind = parser.add_mutually_exclusive_group()
    kind.add_argument("--environment", dest="environment", action="store_true", default=None,
                      help="equirectangular: wrap in longitude, weigh by solid angle "
                      "(default when the image is twice as wide as high)")
    kind.add_argument("--flat", dest="environment", action="store_false",
                      help="a flat texture with mirrored borders")
    parser.add_argument("--stem", default="", help="file name stem (default: the input's)")
    parser.add_argument("--overwrite", action="store_true", help="replace existing level files")
    parser.add_argument("--preview", default="", metavar="IMAGE",
                        help="also write a sheet of box mips (top) against gloss mips "
                        "(bottom), levels 2 to 5 magnified (.png, .exr, ...)")


def _check(args):
    if not os.path.isfile(args.input):
        raise UsageError(f"INPUT {args.input!r}: no such file")
    if os.path.exists(args.output) and not os.path.isdir(args.output):
        raise UsageError(f"-o {args.output!r}: not a folder")
    if args.levels is not None and args.levels < 1:
        raise UsageError(f"--levels: must be at least 1, got {args.levels}")
    if not 0.0 <= args.spread <= 4.0:
        raise UsageError(f"--spread: must be in [0, 4], got {args.spread}")
    if args.preview:
        from ..passes.write import FORMATS

        ext = os.path.splitext(args.preview)[1].lower()
        if ext not in FORMATS:
            raise UsageError(f"--preview {args.preview!r}: unknown image type {ext!r} "
                             f"(use {', '.join(FORMATS)})")
        if os.path.realpath(args.preview) == os.path.realpath(args.input):
            raise UsageError("--preview: would overwrite INPUT")


def run(args):
    from ..passes.read import load_pixels
    from . import files

    _check(args)
    try:
        pixels = load_pixels(args.input)
    except ValueError as exc:
        raise UsageError(f"INPUT {exc}") from None
    h, w = pixels.shape[:2]
    environment = files.is_equirectangular(h, w) if args.environment is None else args.environment
    if environment and w < 2:
        raise UsageError(f"INPUT {args.input!r}: {w}x{h} is too narrow for an environment")
    stem = args.stem or os.path.splitext(os.path.basename(args.input))[0]
    try:
        paths = files.build(pixels, args.output, stem, levels=args.levels, spread=args.spread,
                            environment=environment, overwrite=args.overwrite)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    except (OSError, RuntimeError) as exc:
        print(f"rtfx: gloss-mips failed: {exc}", file=sys.stderr)
        return 1
    kind = "environment" if environment else "flat"
    print(f"{args.input}: {w}x{h} {kind}, {len(paths)} levels, spread {args.spread}")
    for path in paths:
        print(f"  {path}")
    if args.preview:
        _preview(pixels, args, environment)
        print(f"  preview {args.preview}")
    return 0


def _preview(pixels, args, environment):
    from ..passes.write import output_scene, remove_scene, write_image
    from .preview import sheet

    image = sheet(pixels, PREVIEW_LEVELS, spread=args.spread, environment=environment)
    scene = output_scene(args.preview)
    try:
        write_image(image, args.preview, scene)
    finally:
        remove_scene(scene)
