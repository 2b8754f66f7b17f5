"""Compositor node groups beside Blender's matching built-in nodes.

Each row is a group's (or built-in node's) compositor cost beyond a pass-through
tree (Image node straight to the output): each render of a tree is paired with a
render of the pass-through just before it, and the row is the median of those
differences (a busy machine slows both of a pair alike). All trees but Defocus
(too slow to repeat) are measured in interleaved rounds, so that a slow spell
falls on a group and the built-in it is compared with alike. Outputs are uncompressed
32-bit EXR (``exr_codec = 'NONE'``: compressing different content would skew the
comparison). A socket value is nudged between runs so that no result can be
reused. The ``error`` of an RTFX row is the group's output against the numpy core
on the same input; its note gives the cost as a ratio to the built-in measured in
the same run, beside the target. Two "fixed part" rows measure what the design
costs before its effect does anything: the glare group without glow or streaks
(bright pass, buffer, upscale, composite) and the four full-size resampled taps
of the edge formula alone. A contrast row reports how much Blender's Bloom and
RTFX Glare change between a frame and its half-size render (L1 of the difference
after resampling, relative to the L1 of the glare).

Needs the bpy module (run with a Blender venv python).
"""

import statistics

import numpy as np

from ... import api, compat
from ...core import dof, filters, glare, image
from ...nodes import builder
from ...nodes import run as runner
from ...nodes.graph import Graph, socket
from ...nodes.specs import common
from ...nodes.specs import glare as glare_spec
from .filters import scene

#: Largest defocus blur of the comparison, in pixels (the headline case).
DEFOCUS_BLUR_PX = 32


def _depth(height, width):
    """A depth ramp from 1 m (left) to 40 m (right), with 1e10 background at the top."""
    x = (np.arange(width, dtype=np.float32) + 0.5) / width
    depth = np.broadcast_to(1.0 + 39.0 * x, (height, width)).copy()
    depth[: height // 8] = 1e10
    return depth


def _hdr_scene(height, width):
    img = scene(height, width)
    # Highlights at the same fractions of the frame, and of the same relative size,
    # at every size (sides of 1/108 of the frame height).
    rng = np.random.default_rng(7)
    ys = (rng.random(24) * height).astype(int)
    xs = (rng.random(24) * width).astype(int)
    side = max(1, round(height / 108))
    for y, x in zip(ys, xs, strict=True):
        img[y: y + side, x: x + side, :3] = 30.0
    return img


class _Rounds:
    """Trees of one frame size measured in rounds: a round renders every tree once,
    each right after a render of the pass-through tree, and a tree's cost is the
    median of its differences. Interleaved, a slow spell of the machine falls on
    every tree of a comparison alike."""

    def __init__(self, image):
        self.image = image
        self.base = self._scratch()
        tree = self.base.tree
        tree.links.new(self.base.source("Image", image), compat.output_socket(tree))
        self.base_times, self.trees = [], {}

    def _scratch(self):
        h, w = self.image.shape[:2]
        return runner.Scratch(w, h)

    def add(self, key, build, nudge=None):
        """Measure the tree made by ``build(scratch, src) -> (node, output)``; ``nudge(node,
        i)`` changes a socket before render ``i`` so that no result can be reused."""
        scratch = self._scratch()
        node, out = build(scratch, scratch.source("Image", self.image))
        scratch.tree.links.new(out, compat.output_socket(scratch.tree))
        self.trees[key] = (scratch, node, nudge)

    def run(self, repeats):
        """``{key: (median cost in seconds, last result)}``; the first round, which loads
        images and compiles, is not counted."""
        costs = {key: [] for key in self.trees}
        results = {}
        for i in range(repeats + 1):
            for key, (scratch, node, nudge) in self.trees.items():
                if nudge is not None:
                    nudge(node, i)
                before = self.base.render()[1]
                results[key], seconds = scratch.render()
                if i:
                    self.base_times.append(before)
                    costs[key].append(seconds - before)
        return {key: (max(statistics.median(c), 0.0), results[key]) for key, c in costs.items()}

    def close(self):
        for scratch, _, _ in self.trees.values():
            scratch.close()
        self.base.close()


def _group(name, values, extra=None, output="Image", **variant):
    return _tree(api.ensure_node_group(name, **variant), values, extra, output)


def _tree(group, values, extra=None, output="Image"):
    def build(scratch, src):
        node = scratch.tree.nodes.new(compat.group_node_type(compat.COMPOSITOR))
        node.node_tree = group
        scratch.tree.links.new(src, node.inputs["Image"])
        for key, array in (extra or {}).items():
            scratch.tree.links.new(scratch.source(key, array), node.inputs[key])
        for key, value in values.items():
            node.inputs[key].default_value = value
        return node, compat.find_socket(node.outputs, output)

    return build


def _builtin(idname, setup, extra=None):
    def build(scratch, src):
        node = scratch.tree.nodes.new(idname)
        setup(node)
        scratch.tree.links.new(src, node.inputs["Image"])
        for key, array in (extra or {}).items():
            scratch.tree.links.new(scratch.source(key, array), node.inputs[key])
        return node, node.outputs["Image"]

    return build


def _nudge_socket(name, base):
    def nudge(node, i):
        if node is not None:
            node.inputs[name].default_value = base * (1.0 + 1e-4 * i)
    return nudge


def _glare_setup(kind):
    def setup(node):
        compat.set_option(node, "glare_type", kind)
        compat.set_option(node, "quality", "HIGH")
        if "Threshold" in node.inputs:
            node.inputs["Threshold"].default_value = 1.0
    return setup


def _defocus_setup(node):
    node.use_zbuffer = True
    node.blur_max = DEFOCUS_BLUR_PX
    node.f_stop = 0.5


def _errors(out, ref):
    diff = np.abs(out[..., :3] - ref[..., :3])
    peak = max(float(np.abs(ref[..., :3]).max()), 1e-6)
    mse = float((diff.astype(np.float64) ** 2).mean())
    psnr = 10.0 * np.log10(peak * peak / mse) if mse > 0 else float("inf")
    return {"max_abs": float(diff.max()), "mean_abs": float(diff.mean()), "psnr_db": psnr}


def _row(effect, path, seconds, size, error=None, note=""):
    return {"effect": effect, "path": path, "seconds": seconds, "size": size,
            "error": error or {}, "note": note}


def _spots(height, width):
    """Dim gradient with 24 bright squares at fixed fractions of the frame, sides
    1/54 of its height: the same picture at any size (up to pixel rounding)."""
    img = np.full((height, width, 4), 0.1, np.float32)
    img[..., 3] = 1.0
    img[..., 0] += 0.3 * (np.arange(width, dtype=np.float32) / width)[None, :]
    rng = np.random.default_rng(3)
    side = max(1, round(height / 54))
    for fy, fx in rng.random((24, 2)):
        y, x = int(fy * (height - side)), int(fx * (width - side))
        img[y: y + side, x: x + side, :3] = 30.0
    return img


def _render(build, image):
    """One result of a tree made by ``build`` (not timed)."""
    h, w = image.shape[:2]
    with runner.Scratch(w, h) as scratch:
        node, out = build(scratch, scratch.source("Image", image))
        scratch.tree.links.new(out, compat.output_socket(scratch.tree))
        return scratch.render()[0]


def _resolution_change(height, width):
    """L1 change of the glare alone between a frame and its half-size render."""
    rows = []
    big, small = _spots(height, width), _spots(height // 2, width // 2)
    base = {}
    for label, img in (("full", big), ("half", small)):
        out = _render(_group("RTFX Glare", {"Streaks": 4}, output="Glare", streaks=4), img)
        base[("rtfx", label)] = out[..., :3]
        out = _render(_builtin("CompositorNodeGlare", _glare_setup("BLOOM")), img)
        base[("bloom", label)] = out[..., :3] - img[..., :3]
    for key, name in (("rtfx", "RTFX Glare"), ("bloom", "blender: Glare Bloom High")):
        full = base[(key, "full")]
        half = image.resample(base[(key, "half")], height, width)
        change = float(np.abs(full - half).sum() / max(np.abs(full).sum(), 1e-9))
        rows.append(_row("glare resolution change", name, 0.0, f"{width}x{height}",
                         {"l1_change": change},
                         f"L1 of glare({width}x{height}) - resampled glare("
                         f"{width // 2}x{height // 2}), relative to the glare's L1"))
    return rows


def _edge_taps_spec(offset_px):
    """The edge formula's four samples alone: the frame translated by +-offset along
    x and y (bilinear), summed on the frame's grid."""
    g = Graph()
    o = g.mul("in.Offset", 1.0)
    neg = g.mul(o, -1.0)
    acc = None
    for x, y in ((o, 0.0), (neg, 0.0), (0.0, o), (0.0, neg)):
        tap = g.translate("in.Image", x, y)
        acc = common.onto(g, "in.Image", tap) if acc is None else g.vmath("ADD", acc, tap)
    g.link(acc, "out.Image")
    return g.spec("RTFX bench edge taps", version=1,
                  inputs=[socket("Image", "RGBA"), socket("Offset", default=offset_px)],
                  outputs=[socket("Image", "RGBA")])


def _ratio(a, b):
    """``a / b`` as text; b at or below the noise of a run gives no ratio."""
    return f"{a / b:.2f}x" if b > 1e-3 else "n/a (below the noise of a run)"


def _filter_values(effect):
    return {p.label: p.default for p in effect.params}


FILTER_GROUPS = (("RTFX Edges", filters.EDGES, filters.apply_edges),
                 ("RTFX Illustration", filters.ILLUSTRATION, filters.apply_illustration),
                 ("RTFX Camera", filters.CAMERA, filters.apply_camera),
                 ("RTFX Projector", filters.PROJECTOR, filters.apply_projector))


def _add_trees(rounds, width, depth):
    """Every measured tree but Defocus (too slow to repeat), in one set of rounds."""
    strength = _nudge_socket("Strength", 0.5)
    rounds.add("glare", _group("RTFX Glare", {"Streaks": 4}, streaks=4), strength)
    rounds.add("glare fixed", _tree(builder.ensure(glare_spec.fixed_part_spec()), {}), strength)
    for kind in ("BLOOM", "STREAKS"):
        rounds.add(kind, _builtin("CompositorNodeGlare", _glare_setup(kind)),
                   _nudge_socket("Threshold", 1.0) if compat.IS_5X else None)
    rounds.add("dof", _group("RTFX Z Defocus", _dof_sockets(width), extra={"Depth": depth},
                             width=width, max_blur=DEFOCUS_BLUR_PX / width),
               _nudge_socket("F-Stop", 0.5))
    for name, effect, _ in FILTER_GROUPS:
        rounds.add(name, _group(name, _filter_values(effect)))
    offset = filters.THICKNESS.default * width / 2.0
    rounds.add("edge taps", _tree(builder.ensure(_edge_taps_spec(offset)), {}),
               _nudge_socket("Offset", offset))
    rounds.add("SOBEL", _builtin("CompositorNodeFilter",
                                 lambda n: compat.set_option(n, "filter_type", "SOBEL")))
    return offset


def _dof_settings(width):
    return {"focal_length": 50.0, "f_stop": 0.5, "focus_distance": 5.0,
            "max_blur": DEFOCUS_BLUR_PX / width}


def _dof_sockets(width):
    return {"Focal Length": 50.0, "F-Stop": 0.5, "Focus Distance": 5.0,
            "Max Blur": DEFOCUS_BLUR_PX / width}


def _measure(img, depth, repeats, quick):
    h, w = img.shape[:2]
    size = f"{w}x{h}"
    rounds = _Rounds(img)
    try:
        offset = _add_trees(rounds, w, depth)
        got = rounds.run(repeats)
        base = statistics.median(rounds.base_times)
    finally:
        rounds.close()
    slow = _Rounds(img)
    try:
        slow.add("DEFOCUS", _builtin("CompositorNodeDefocus", _defocus_setup,
                                     extra={"Z": depth}))
        got.update(slow.run(repeats if quick else 1))
    finally:
        slow.close()
    cost = {key: value[0] for key, value in got.items()}
    bloom, streaks = cost["BLOOM"], cost["STREAKS"]
    rows = [_row("pass-through", "blender: Image -> output", base, size,
                 note="baseline: the other rows are costs beyond it")]
    ref, _ = glare.glare(img, streaks=4)
    rows.append(_row("glare", "node group", cost["glare"], size, _errors(got["glare"][1], ref),
                     f"RTFX Glare, glow + 4 streaks, defaults: {_ratio(cost['glare'], bloom)} "
                     f"Bloom High (target <= 0.25x), {_ratio(cost['glare'], streaks)} Streaks "
                     "High (target <= 0.1x)"))
    rows.append(_row("glare", "fixed part", cost["glare fixed"], size, note=(
        "RTFX Glare without glow or streaks (bright pass, buffer, upscale, composite): "
        f"{_ratio(cost['glare fixed'], bloom)} Bloom High, "
        f"{_ratio(cost['glare fixed'], streaks)} Streaks High")))
    rows.append(_row("glare", "blender: Glare Bloom High", bloom, size))
    rows.append(_row("glare", "blender: Glare Streaks High", streaks, size))

    ref = dof.apply(img, {"depth": depth}, **_dof_settings(w))
    t_dof, t_def = cost["dof"], cost["DEFOCUS"]
    share = f"1/{t_def / t_dof:.0f}" if t_dof > 1e-3 else "n/a"
    rows.append(_row("dof", "node group", t_dof, size, _errors(got["dof"][1], ref),
                     f"RTFX Z Defocus, largest blur {DEFOCUS_BLUR_PX} px: {share} of Defocus "
                     "(target <= 1/30)"))
    rows.append(_row("dof", f"blender: Defocus max blur {DEFOCUS_BLUR_PX}", t_def, size,
                     note="Z buffer, f/0.5"))

    sobel = cost["SOBEL"]
    for name, effect, fn in FILTER_GROUPS:
        values = _filter_values(effect)
        ref = fn(img, {}, **{p.name: v for p, v in zip(effect.params, values.values(),
                                                       strict=True)})
        note = name if effect is not filters.EDGES else (
            f"{name}: {_ratio(cost[name], sobel)} Filter Sobel (target <= 3x)")
        rows.append(_row(effect.name, "node group", cost[name], size,
                         _errors(got[name][1], ref), note))
    rows.append(_row("edges", "fixed part", cost["edge taps"], size, note=(
        f"the edge formula's four samples alone (Translate +-{offset:.1f} px, bilinear, "
        f"summed): {_ratio(cost['edge taps'], sobel)} Filter Sobel")))
    rows.append(_row("edges", "blender: Filter Sobel", sobel, size))
    return rows


def run(quick=False):
    h, w = (108, 192) if quick else (1080, 1920)
    repeats = 2 if quick else 7
    rows = _measure(_hdr_scene(h, w), _depth(h, w), repeats, quick)
    return rows + _resolution_change(h, w)
