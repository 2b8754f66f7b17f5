"""Render path: per frame of the example scene at 640x360, 1920x1080 and 3840x2160,
every step of the frame line with its own figure: the Cycles render, writing the
passes EXR (uncompressed multilayer), reading it back (numpy), the effect chain
(numpy) and writing the result, and what RTFX adds after the render (passes file
+ read + post + write) against the render.

Full run: Cycles on the CPU, 16 samples (4 at 3840x2160), one render per size; each
post step is the median of 3. Quick run: 160x90, 2 samples.
"""

import os
import tempfile

from .. import REPO as ROOT
from .measure import timed

SCENE = os.path.join(ROOT, "example_blends", "night_street.blend")

#: The chains measured: (label, chain).
CHAINS = (
    ("glare", [("glare", {})]),
    ("glare (AOV weight) + dof", [("glare", {"weight_source": "aov"}), ("dof", {})]),
)

#: (width, height, samples) of the full run.
SIZES = ((640, 360, 16), (1920, 1080, 16), (3840, 2160, 4))


def _size_rows(scene, width, height, samples, repeats):
    from ...core import pipeline
    from ...passes.read import split_exr
    from ...passes.render import render_frame
    from ...passes.write import write_image

    scene.cycles.samples = samples
    scene.render.resolution_x, scene.render.resolution_y = width, height
    size = f"{width}x{height}"
    names = ["image", "depth", "glare_weight"]
    rows = []
    with tempfile.TemporaryDirectory(prefix="rtfx-bench-") as folder:
        times = {}
        passes, exr, render_s = render_frame(scene, scene.frame_current, names, folder,
                                             times=times)
        read_s = timed(lambda: split_exr(exr, names), repeats)[0]
        file_s = times["passes_file"]
        out = os.path.join(folder, "out" + scene.render.file_extension)
        write_s = timed(lambda: write_image(passes["image"], out, scene), repeats)[0]
        rows.append(dict(effect="render", path=f"blender: Cycles {samples} samples", size=size,
                         seconds=render_s, error={},
                         note="bpy.ops.render.render with only Combined, Depth and the AOV"))
        rows.append(dict(effect="render", path="passes file", size=size, seconds=file_s,
                         error={}, note=f"{100 * file_s / render_s:.1f}% of the render: "
                         f"uncompressed multilayer EXR, {os.path.getsize(exr) / 2**20:.0f} MiB"))
        rows.append(dict(effect="render", path="read passes", size=size, seconds=read_s,
                         error={}, note=f"{100 * read_s / render_s:.1f}% of the render: "
                         "numpy reader of the uncompressed EXR"))
        for label, chain in CHAINS:
            pipeline.run(chain, passes)  # warm-up: first-call imports and allocations
            post_s = timed(lambda chain=chain: pipeline.run(chain, passes), repeats)[0]
            after = file_s + read_s + post_s + write_s
            rows.append(dict(
                effect=label, path="post (numpy)", size=size, seconds=post_s, error={},
                note=(f"post {100 * post_s / render_s:.1f}% of the render; after the render "
                      f"(passes file + read + post + write) {after:.3f} s, "
                      f"{100 * after / render_s:.1f}% of it"),
            ))
        rows.append(dict(effect="render", path="write result", size=size, seconds=write_s,
                         error={}, note=f"{scene.render.image_settings.file_format}, atomic"))
    return rows


def run(quick=False):
    import bpy

    if not os.path.isfile(SCENE):
        raise FileNotFoundError(f"{SCENE}: generate the example scene first")
    bpy.ops.wm.open_mainfile(filepath=SCENE, load_ui=False)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.render.resolution_percentage = 100
    rows = []
    for width, height, samples in ((160, 90, 2),) if quick else SIZES:
        rows += _size_rows(scene, width, height, samples, 1 if quick else 3)
    return rows
