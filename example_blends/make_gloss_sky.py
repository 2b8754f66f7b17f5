"""Write example_blends/gloss_sky.exr: the procedural HDR sky of the gloss mip
benchmark (:func:`addon.dev.bench.gloss.environment`: a sky gradient, a sharp horizon
with a band of window stripes, four small bright lights up to 2000), as a 512x256
equirectangular float EXR (run with the pip bpy module)::

    .venv/blender-5.0/bin/python example_blends/make_gloss_sky.py [--output-dir DIR]

It is the input of the gloss mips picture in docs/::

    .venv/blender-5.0/bin/python -m addon gloss-mips example_blends/gloss_sky.exr \\
        -o out/gloss --overwrite --preview docs/images/gloss_mips.png
"""

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

SIZE = (256, 512)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output-dir", default=str(Path(__file__).resolve().parent))
    args = parser.parse_args(argv)
    from addon.dev.bench.gloss import environment
    from addon.passes.write import output_scene, remove_scene, write_image

    path = os.path.join(args.output_dir, "gloss_sky.exr")
    scene = output_scene(path)
    try:
        write_image(environment(*SIZE), path, scene)
    finally:
        remove_scene(scene)
    print("wrote", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
