"""Reduced-resolution translucent buffer: the smoke yard's ``Smoke`` collection (a
noise-density volume and 48 overlapping sprites) rendered by Cycles on the CPU at
full size and at 1/2, 1/4 and 1/8 of each side, blended over the main render.

Time: the translucent part alone (the layer render with the rest as holdout, plus
the upsample and blend in numpy); the main render is the same for every row and is
its own row. Error: PSNR of the frame against the exact reference, the same main
render with the full-size layer at four times the samples (so the full-size row
shows the sample-noise floor), over the whole frame and over the pixels near the
occluders' silhouettes (within 3 px of a depth jump of 10%), where the buffer's
low resolution shows most. Variants: premultiplied over with the depth-aware or
the bilinear upsample, with and without the talk's alpha correction, and the talk's
own blend ``a C + (1 - a) B`` with and without it.

Full run: 640x360, 16 samples (reference 64), times the median of 3 renders. Quick:
160x90, 2 samples, one render each.
"""

import os
import tempfile

from .. import REPO as ROOT
from .measure import psnr, timed

SCENE = os.path.join(ROOT, "example_blends", "smoke_yard.blend")
COLLECTION = "Smoke"
SCALES = (0.5, 0.25, 0.125)

#: (label, settings of addon.core.reduced.SETTINGS) of each blend measured.
VARIANTS = (
    ("over, depth upsample", {}),
    ("over, depth, alpha corrected", {"alpha_correction": True}),
    ("over, bilinear", {"upsample": "bilinear"}),
    ("talk blend, bilinear", {"blend": "talk", "upsample": "bilinear"}),
    ("talk blend, corrected", {"blend": "talk", "upsample": "bilinear", "alpha_correction": True}),
)


def _blend(main, layer, settings):
    from ...core import reduced

    s = reduced.SETTINGS.settings(settings)
    return reduced.composite(main["image"], layer, blend=s["blend"],
                             alpha_correction=s["alpha_correction"], upsample_method=s["upsample"],
                             depth=main["depth"], depth_tolerance=s["depth_tolerance"])


def silhouettes(depth, *, jump=0.1, radius=3):
    """Pixels within ``radius`` of a relative depth jump above ``jump`` between
    neighbours: where a shrunk depth buffer aliases."""
    import numpy as np

    z = np.where(np.isfinite(depth) & (depth > 0), depth, 1e10).astype(np.float64)
    edge = np.zeros(z.shape, bool)
    for axis in (0, 1):
        a, b = np.swapaxes(z, 0, axis)[:-1], np.swapaxes(z, 0, axis)[1:]
        hit = np.abs(a - b) / np.minimum(a, b) > jump
        e = np.swapaxes(edge, 0, axis)
        e[:-1] |= hit
        e[1:] |= hit
    grown = edge.copy()
    for _ in range(radius):
        grown[1:] |= grown[:-1].copy()
        grown[:-1] |= grown[1:].copy()
        grown[:, 1:] |= grown[:, :-1].copy()
        grown[:, :-1] |= grown[:, 1:].copy()
    return grown


def run(quick=False):
    import bpy

    from ...core import reduced
    from ...passes.reduced import _changed, collection_objects, render_layer
    from ...passes.render import render_frame

    if not os.path.isfile(SCENE):
        raise FileNotFoundError(f"{SCENE}: run example_blends/make_smoke_yard.py first")
    width, height, samples, repeats = (160, 90, 2, 1) if quick else (640, 360, 16, 3)
    bpy.ops.wm.open_mainfile(filepath=SCENE, load_ui=False)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    frame = scene.frame_current
    objects = collection_objects(scene, COLLECTION)
    size = f"{width}x{height}"
    rows = []
    with tempfile.TemporaryDirectory(prefix="rtfx-bench-reduced-") as folder:
        scene.cycles.samples = samples
        with _changed([(o, "visible_camera", False) for o in objects]):
            main, _, main_s = render_frame(scene, frame, ["image", "depth"], folder)
        scene.cycles.samples = samples * 4
        ref_layer, ref_s = render_layer(scene, frame, objects, 1.0, folder)
        scene.cycles.samples = samples
        truth = reduced.over(ref_layer, main["image"])
        edges = silhouettes(main["depth"])
        rows.append(dict(effect="reduced buffer", path="blender: main render", size=size,
                         seconds=main_s, error={},
                         note=f"Cycles {samples} samples, the collection invisible to the camera"))
        rows.append(dict(effect="reduced buffer", path="reference", size=size, seconds=ref_s,
                         error={}, note=f"full-size layer at {samples * 4} samples"))
        for scale in (1.0, *SCALES):

            def layer(scale=scale):
                return render_layer(scene, frame, objects, scale, folder)

            render_s, (small, _) = timed(layer, repeats)
            for label, settings in VARIANTS if scale < 1 else VARIANTS[:1]:
                blend_s, out = timed(lambda s=settings, sm=small: _blend(main, sm, s), repeats)
                bh, bw = small.shape[:2]
                rows.append(dict(
                    effect="reduced buffer",
                    path="full size" if scale == 1 else f"1/{round(1 / scale)}: {label}",
                    size=size, seconds=render_s + blend_s,
                    error={"psnr_db": psnr(out, truth),
                           "silhouette_psnr_db": psnr(out[edges], truth[edges])},
                    note=f"layer {bw}x{bh}: render {render_s:.2f} s + blend {blend_s:.3f} s"))
    return rows
