"""The main job, the first thing to run: build the extension, render the example
scenes once with the passes the effects need, apply each effect alone and the whole
look with the numpy core, write the pictures and a short core report, and print
where they are. About a minute and a half on 2 busy cores, most of it the Cycles
render of the example; the full speed/error report is ``python -m addon bench all``.

``python -m addon demo [-o out] [--quick] [--docs]`` writes, under the output folder:
``night_street_plain.png`` (the render), ``night_street_rtfx.png`` (the look),
``night_street_before_after.png``, one image per effect in ``effects/``,
``water_pool.png`` (the water example) and ``report/`` (report.md, report.json,
speed_vs_error.png: the numpy core against its exact references at small sizes);
the extension zip goes to dist/. ``--docs`` copies the pictures into docs/images/.
"""

import os
import shutil
import tempfile
import time

import numpy as np

from ..core import pipeline
from . import REPO

SCENE = os.path.join(REPO, "example_blends", "night_street.blend")
POOL = os.path.join(REPO, "example_blends", "water_pool.blend")
DOCS = os.path.join(REPO, "docs")

#: The look of the main image: depth of field, then glare from the render's own HDR
#: excess with four diffraction-coloured streaks.
LOOK = [
    ("dof", {"max_blur": 0.012}),
    ("glare", {"threshold": 0.8, "strength": 0.9, "streaks": 4, "streak_angle": 45.0,
               "streak_length": 0.95, "color_shift": 0.5}),
]

#: The demo's report: the numpy core against its exact references, at the bench's
#: quick sizes (seconds). The node groups against Blender's nodes and depth of field
#: against a Cycles thin lens take minutes: ``python -m addon bench all``.
REPORT_GROUP = "core"
FULL_BENCH = "python -m addon bench all -o DIR"

#: One picture per effect: (file stem, chain).
SHOWCASE = [
    ("dof", [("dof", {"max_blur": 0.012})]),
    ("dof_debug", [("dof", {"max_blur": 0.012, "debug_view": True})]),
    ("glare", [LOOK[1]]),
    ("edges", [("edges", {})]),
    ("illustration", [("illustration", {})]),
    ("camera", [("camera", {})]),
    ("projector", [("projector", {})]),
    ("heat_haze", [("heat_haze", {"offset": 0.004, "scale": 0.04, "time": 12.0})]),
]


def add_arguments(parser):
    parser.add_argument("-o", "--output", default="out", help="output folder (default: out)")
    parser.add_argument("--scene", default=SCENE, help="the .blend to render (default: the example)")
    parser.add_argument("--quick", action="store_true",
                        help="tiny render and quick benchmarks (a smoke test)")
    parser.add_argument("--samples", type=int, default=0,
                        help="Cycles samples (default: the scene's)")
    parser.add_argument("--denoise", action="store_true",
                        help="denoise the render (cleaner pictures for docs; filters then see "
                        "no render noise)")
    parser.add_argument("--no-build", action="store_true", help="skip building the zip")
    parser.add_argument("--no-bench", action="store_true", help="skip the core report")
    parser.add_argument("--docs", action="store_true",
                        help="also copy the pictures into docs/images/ (the report in docs/ "
                        f"comes from {FULL_BENCH.replace('DIR', 'docs')})")


def side_by_side(left, right, gap=4):
    """Two images of one size next to each other with a black gap between."""
    h = left.shape[0]
    spacer = np.zeros((h, gap, left.shape[2]), np.float32)
    spacer[..., 3:] = 1.0  # an opaque gap
    return np.concatenate([left, spacer, right[..., : left.shape[2]]], axis=1)


def render_and_apply(scene, output, *, log=print):
    """Render the scene's current frame with every pass the showcase needs, write
    the plain render, the look, the before/after and one image per effect. Returns
    {name: path} of the pictures and {name: post seconds}."""
    from ..passes.render import render_frame
    from ..passes.write import set_format, write_image
    from ..scene.camera import chain_with_camera, lens_extra, own_dof_off

    look = chain_with_camera(LOOK, scene)
    showcase = [(stem, chain_with_camera(chain, scene)) for stem, chain in SHOWCASE]
    names = {}
    for chain in [look] + [c for _, c in showcase]:
        names.update(pipeline.needed_passes(chain))
    extra = {"dof": lens_extra(scene)}
    every = [item for chain in [LOOK] + [c for _, c in SHOWCASE] for item in chain]
    # RTFX blurs the pinhole frame: the camera's own depth of field stays off, so the
    # plain render is sharp and the look is not blurred twice.
    with tempfile.TemporaryDirectory(prefix="rtfx-demo-") as folder, own_dof_off(scene, every):
        passes, _, render_seconds = render_frame(scene, scene.frame_current, list(names), folder)
    log(f"demo: rendered {scene.render.resolution_x}x{scene.render.resolution_y} "
        f"with passes {', '.join(names)} in {render_seconds:.1f} s")
    set_format(scene.render.image_settings, os.path.join(output, "night_street_plain.png"))
    pictures, timings = {}, {"render": render_seconds}

    def post(stem, chain, path):
        started = time.perf_counter()
        image = pipeline.run(chain, passes, extra=extra)
        timings[stem] = time.perf_counter() - started
        pictures[stem] = write_image(image, path, scene)
        return image

    plain = post("plain", [], os.path.join(output, "night_street_plain.png"))
    final = post("look", look, os.path.join(output, "night_street_rtfx.png"))
    pictures["before_after"] = write_image(
        side_by_side(plain, final), os.path.join(output, "night_street_before_after.png"), scene
    )
    for stem, chain in showcase:
        post(stem, chain, os.path.join(output, "effects", f"{stem}.png"))
    for stem, seconds in timings.items():
        log(f"demo: {stem}: {seconds:.3f} s")
    return pictures, timings


def render_settings(scene, args):
    """Apply the job's --quick, --samples and --denoise to ``scene``."""
    if args.quick:
        scene.render.resolution_x, scene.render.resolution_y = 160, 90
        scene.render.resolution_percentage = 100
    if scene.render.engine == "CYCLES":
        if args.quick or args.samples:
            scene.cycles.samples = 2 if args.quick else args.samples
        if args.denoise:
            scene.cycles.use_denoising = True


def render_pool(output, args, *, log=print):
    """Render the water pool example at its saved frame (rings from falling balls;
    the simulation replays the frames before it) and return the PNG's path."""
    from ..passes.render import render_frame
    from ..passes.scene_file import open_scene
    from ..passes.write import set_format, write_image

    scene = open_scene(POOL)
    render_settings(scene, args)
    with tempfile.TemporaryDirectory(prefix="rtfx-demo-") as folder:
        passes, _, seconds = render_frame(scene, scene.frame_current, ["image"], folder)
    log(f"demo: water pool frame {scene.frame_current} rendered in {seconds:.1f} s")
    path = os.path.join(output, "water_pool.png")
    set_format(scene.render.image_settings, path)
    return write_image(passes["image"], path, scene)


def copy_to_docs(pictures):
    """Copy the pictures into docs/images/."""
    images = os.path.join(DOCS, "images")
    os.makedirs(images, exist_ok=True)
    for stem, path in pictures.items():
        name = os.path.basename(path) if stem in ("plain", "look", "before_after", "pool") else (
            f"effect_{os.path.basename(path)}"
        )
        shutil.copyfile(path, os.path.join(images, name))


def run(args):
    from ..util.session import registered

    # The example's water runs from RTFX's frame handlers.
    with registered():
        return _run(args)


def _run(args):
    from ..cli import UsageError
    from ..passes.scene_file import open_scene
    from . import bench

    output = os.path.abspath(args.output)
    if os.path.abspath(args.scene) == output:
        raise UsageError("demo: the output folder cannot be the scene file")
    try:
        scene = open_scene(args.scene)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    os.makedirs(output, exist_ok=True)
    started = time.perf_counter()
    zip_path = ""
    if not args.no_build:
        from .build import build

        zip_path = str(build())
        print("demo: built", zip_path)
    render_settings(scene, args)
    pictures, _ = render_and_apply(scene, output)
    pictures["pool"] = render_pool(output, args)
    report = ""
    if not args.no_bench:
        rows = bench.run_modules(bench.GROUPS[REPORT_GROUP], quick=True)
        report = bench.write_report(rows, os.path.join(output, "report"),
                                    title="RTFX core speed and error (quick sizes)")
    if args.docs:
        copy_to_docs(pictures)
    print(summary(output, pictures, report, zip_path, time.perf_counter() - started))
    return 0


def summary(output, pictures, report, zip_path, seconds):
    """Where everything went, for the last lines of the job."""
    lines = [f"demo: done in {seconds:.0f} s. Pictures in {output}:"]
    for path in sorted(pictures.values()):
        lines.append(f"  {os.path.relpath(path, output)}")
    if report:
        lines.append(f"Core report (numpy core against exact references): "
                     f"{os.path.join(report, 'report.md')}")
    if zip_path:
        lines.append(f"Extension to install in Blender: {zip_path}")
    lines.append(f"Full speed/error report (node groups, Blender's nodes; minutes): {FULL_BENCH}")
    return "\n".join(lines)
