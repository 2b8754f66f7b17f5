"""Render path: per frame of the example scene at 640x360, 1920x1080 and 3840x2160,
every step of the frame line with its own figure, for both paths.

numpy path: the Cycles render, writing the passes EXR (uncompressed multilayer),
reading it back (numpy), the effect chain (numpy) and writing the result, and what
RTFX adds after the render (passes file + read + post + write) against the render.

node path: the same chain as node groups in Blender's compositor, fed with the
same rendered passes (Image nodes): its cost beyond a pass-through tree
(interleaved rounds, as ``bench nodes`` measures groups), saving the composite
(the Render Result in the scene's format), its difference from the numpy path's
frame, whether the groups cover that frame size, and what ``render --path auto``
estimates and picks beside what was measured.

Full run: Cycles on the CPU, 16 samples (4 at 3840x2160), one render per size; each
post step is the median of 3, the compositor's of 3 rounds. Quick run: 192x108, 2
samples. At 1920x1080 (and in the quick run) each effect alone is also measured
on both paths per megapixel, beside the figures ``render --path auto`` estimates
from.
"""

import os
import tempfile

import numpy as np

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
    import bpy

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
        # The node path saves the Render Result in the scene's format: the same call
        # on this render's result costs what it costs there.
        result = bpy.data.images["Render Result"]
        composite = os.path.join(folder, "composite" + scene.render.file_extension)
        save_s = timed(lambda: result.save_render(composite, scene=scene), repeats)[0]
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
        rows.append(dict(effect="render", path="nodes: save composite", size=size,
                         seconds=save_s, error={}, note=(
                             "the Render Result saved in the scene's format, as the node path "
                             "writes its frame (no pixels copied into a new image)")))
        numpy_after = {label: file_s + read_s + row_post + write_s
                       for label, row_post in _posts(rows, size)}
        rows += _node_rows(scene, passes, size, repeats, numpy_after, save_s)
        if (width, height) in (PER_EFFECT_SIZE, QUICK_SIZE):
            rows += _per_effect_rows(passes, size, repeats)
    return rows


#: The frame size at which each effect's cost per megapixel is measured on both
#: paths (the figures ``render --path auto`` estimates from).
PER_EFFECT_SIZE = (1920, 1080)
QUICK_SIZE = (192, 108)


def _chain_tree(chain, passes, width):
    """A ``_Rounds`` tree builder: ``chain``'s groups fed with ``passes``."""
    from ...core import pipeline
    from ...nodes.chain_tree import build

    def tree(scratch, src):
        sources = {"image": src}
        for name in pipeline.needed_passes(chain):
            if name != "image":
                sources[name] = scratch.source(name, passes[name])
        sink = scratch.tree.nodes.new("NodeReroute")
        nodes = build(scratch.tree, chain, sources, sink.inputs[0], width=width)
        return nodes[-1], nodes[-1].outputs["Image"]

    return tree


def _per_effect_rows(passes, size, repeats):
    """Each effect at its defaults, alone, on both paths, in seconds per megapixel,
    beside the figure :data:`addon.passes.render_nodes.COST_PER_MPX` holds."""
    from ...core import pipeline
    from ...core.effects import REGISTRY
    from ...nodes.chain_tree import own_groups
    from ...passes import render_nodes
    from .nodes import _Rounds

    height, width = passes["image"].shape[:2]
    mpx = width * height / 1e6
    names = list(REGISTRY.names())
    with own_groups():
        rounds = _Rounds(passes["image"])
        try:
            for name in names:
                rounds.add(name, _chain_tree([(name, {})], passes, width))
            got = rounds.run(repeats)
        finally:
            rounds.close()
    rows = []
    for name in names:
        chain = [(name, {})]
        pipeline.run(chain, passes)  # warm-up
        numpy_s = timed(lambda chain=chain: pipeline.run(chain, passes), repeats)[0]
        table = render_nodes.COST_PER_MPX[name]
        for path, seconds, held in (("numpy", numpy_s, table[0]),
                                    ("nodes", got[name][0], table[1])):
            rows.append(dict(effect=name, path=f"{path}: per megapixel", size=size,
                             seconds=seconds / mpx, error={}, note=(
                                 f"s per megapixel, the effect alone at its defaults; "
                                 f"render --path auto estimates from {held:.2f}")))
    return rows


def _posts(rows, size):
    return [(r["effect"], r["seconds"]) for r in rows
            if r["size"] == size and r["path"] == "post (numpy)"]


def _node_rows(scene, passes, size, repeats, numpy_after, write_s):
    """The node path of each chain on the rendered ``passes``: compositor cost,
    difference from the numpy path, and what it adds to the render with saving the
    composite (``write_s``), beside auto's pick."""
    from ... import compat
    from ...core import pipeline
    from ...nodes.chain_tree import not_as_nodes, own_groups
    from ...passes import render_nodes
    from .nodes import _Rounds

    height, width = passes["image"].shape[:2]
    cores = render_nodes.render_cores(scene)
    rows = []
    with own_groups():
        rounds = _Rounds(passes["image"])
        try:
            for label, chain in CHAINS:
                rounds.add(label, _chain_tree(chain, passes, width))
            got = rounds.run(repeats)
        finally:
            rounds.close()
    for label, chain in CHAINS:
        comp_s, image = got[label]
        want = pipeline.run(chain, passes)
        diff = np.abs(image[..., :3] - want[..., :3])
        peak = max(float(np.abs(want[..., :3]).max()), 1e-6)
        change = max(float(np.abs(want[..., :3] - passes["image"][..., :3]).mean()), 1e-9)
        error = {"max_rel_peak": float(diff.max()) / peak,
                 "mean_rel_change": float(diff.mean()) / change}
        cover = not_as_nodes(chain, (width, height))
        rows.append(dict(effect=label, path="nodes: compositor", size=size, seconds=comp_s,
                         error=error, note=(
                             "the chain's groups beyond a pass-through tree; against the numpy "
                             "path's frame; " + (f"not taken: {cover}" if cover else
                                                 "the groups cover this frame size"))))
        after = comp_s + write_s
        est_numpy, est_nodes = render_nodes.estimate(chain, (width, height), cores)
        measured = "nodes" if after < numpy_after[label] else "numpy"
        pick = "numpy" if cover or not compat.has_extend() else (
            "nodes" if est_nodes < est_numpy else "numpy")
        rows.append(dict(effect=label, path="nodes: after the render", size=size,
                         seconds=after, error={}, note=(
                             f"compositor {comp_s:.3f} s + write {write_s:.3f} s, against "
                             "numpy's "
                             f"{numpy_after[label]:.3f} s: {measured} the cheaper here; auto "
                             f"estimates numpy {est_numpy:.3f} s, nodes {est_nodes:.3f} s "
                             f"on {cores} cores and takes {pick}")))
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
    for width, height, samples in (QUICK_SIZE + (2,),) if quick else SIZES:
        rows += _size_rows(scene, width, height, samples, 1 if quick else 3)
    return rows
