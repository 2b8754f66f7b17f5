"""Render path: per frame of the example scene, the Cycles render time against the
time RTFX adds (reading the passes back, the numpy effect chain, writing the
result), and their ratio. Target: the post step under 10% of a 16-sample Cycles
render of the same frame.

Full run: 1920x1080, 16 samples, Cycles on the CPU (one render; each post step is
the median of 3). Quick run: 160x90, 2 samples.
"""

import os
import tempfile
import time

from .measure import timed

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENE = os.path.join(ROOT, "example_blends", "night_street.blend")

#: The chains measured: (label, chain).
CHAINS = (
    ("glare", [("glare", {})]),
    ("glare (AOV weight) + dof", [("glare", {"weight_source": "aov"}), ("dof", {})]),
)


def run(quick=False):
    import bpy

    from ..core import pipeline
    from ..passes.render import render_frame
    from ..passes.write import write_image

    if not os.path.isfile(SCENE):
        raise FileNotFoundError(f"{SCENE}: generate the example scene first")
    width, height, samples, repeats = (160, 90, 2, 1) if quick else (1920, 1080, 16, 3)
    size = f"{width}x{height}"
    bpy.ops.wm.open_mainfile(filepath=SCENE, load_ui=False)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    names = ["image", "depth", "glare_weight"]
    rows = []
    with tempfile.TemporaryDirectory(prefix="rtfx-bench-") as folder:
        started = time.perf_counter()
        passes, _, render_s = render_frame(scene, scene.frame_current, names, folder)
        read_s = time.perf_counter() - started - render_s
        rows.append(dict(effect="render", path=f"blender: Cycles {samples} samples", size=size,
                         seconds=render_s, error={},
                         note="bpy.ops.render.render with only Combined, Depth and the AOV"))
        rows.append(dict(effect="render", path="read passes", size=size, seconds=read_s,
                         error={}, note=f"{100 * read_s / render_s:.1f}% of the render: "
                         "multilayer EXR split through a compositor Image node"))
        out = os.path.join(folder, "out" + scene.render.file_extension)
        write_s = timed(lambda: write_image(passes["image"], out, scene), repeats)[0]
        for label, chain in CHAINS:
            pipeline.run(chain, passes)  # warm-up: first-call imports and allocations
            post_s = timed(lambda chain=chain: pipeline.run(chain, passes), repeats)[0]
            total = read_s + post_s + write_s
            rows.append(dict(
                effect=label, path="post (numpy)", size=size, seconds=post_s, error={},
                note=(f"post {100 * post_s / render_s:.1f}% of the render; read + post + write "
                      f"{100 * total / render_s:.1f}% (target post < 10%)"),
            ))
        rows.append(dict(effect="render", path="write result", size=size, seconds=write_s,
                         error={}, note=f"{scene.render.image_settings.file_format}, atomic"))
    return rows
