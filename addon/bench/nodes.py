"""Compositor node groups beside Blender's matching built-in nodes.

Each row is a group's (or built-in node's) compositor cost beyond a pass-through
tree (Image node straight to the output), median of several renders of the same
tree, writing uncompressed 32-bit EXR (``exr_codec = 'NONE'``: compressing
different content would skew the comparison). A socket value is nudged between
runs so that no result can be reused. The ``error`` of an RTFX row is the group's
output against the numpy core on the same input. A contrast row reports how much
Blender's Bloom and RTFX Glare change between a frame and its half-size render
(L1 of the difference after resampling, relative to the L1 of the glare).

Needs the bpy module (run with a Blender venv python).
"""

import statistics

import numpy as np

from .. import api, compat
from ..core import dof, filters, glare, image
from ..nodes import run as runner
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


def _timed(build, inputs, repeats, nudge=None):
    """Median render seconds of a tree made by ``build(scratch) -> (node, output)``,
    and its last result."""
    h, w = inputs["Image"].shape[:2]
    with runner.Scratch(w, h) as scratch:
        src = scratch.source("Image", inputs["Image"])
        node, out = build(scratch, src)
        scratch.tree.links.new(out, compat.output_socket(scratch.tree))
        times, result = [], None
        for i in range(repeats + 1):
            if nudge is not None:
                nudge(node, i)
            result, seconds = scratch.render()
            if i:  # the first render loads images and compiles: not counted
                times.append(seconds)
    return statistics.median(times), result


def _pass_through(scratch, src):
    return None, src


def _group(name, values, extra=None, output="Image", **variant):
    group = api.ensure_node_group(name, **variant)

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


def _resolution_change(height, width, repeats):
    """L1 change of the glare alone between a frame and its half-size render."""
    rows = []
    big, small = _spots(height, width), _spots(height // 2, width // 2)
    base = {}
    for label, img in (("full", big), ("half", small)):
        t, out = _timed(_group("RTFX Glare", {"Streaks": 4}, output="Glare", streaks=4),
                        {"Image": img}, 1)
        base[("rtfx", label)] = out[..., :3]
        t, out = _timed(_builtin("CompositorNodeGlare", _glare_setup("BLOOM")),
                        {"Image": img}, 1)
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


def run(quick=False):
    h, w = (108, 192) if quick else (1080, 1920)
    repeats = 2 if quick else 5
    size = f"{w}x{h}"
    img = _hdr_scene(h, w)
    depth = _depth(h, w)
    rows = []
    base, _ = _timed(_pass_through, {"Image": img}, repeats)
    rows.append(_row("pass-through", "blender: Image -> output", base, size, note="baseline"))

    def cost(seconds):
        return max(seconds - base, 0.0)

    # Glare: glow + 4 streaks, beside Bloom and Streaks at High quality.
    t, out = _timed(_group("RTFX Glare", {"Streaks": 4}, streaks=4), {"Image": img},
                    repeats, _nudge_socket("Strength", 0.5))
    ref, _ = glare.glare(img, streaks=4)
    rows.append(_row("glare", "node group", cost(t), size, _errors(out, ref),
                     "RTFX Glare, glow + 4 streaks, defaults"))
    for kind, label in (("BLOOM", "Bloom"), ("STREAKS", "Streaks")):
        t, _ = _timed(_builtin("CompositorNodeGlare", _glare_setup(kind)), {"Image": img},
                      repeats, _nudge_socket("Threshold", 1.0) if compat.IS_5X else None)
        rows.append(_row("glare", f"blender: Glare {label} High", cost(t), size))

    # Defocus with a 32 px largest blur radius.
    settings = {"focal_length": 50.0, "f_stop": 0.5, "focus_distance": 5.0,
                "max_blur": DEFOCUS_BLUR_PX / w}
    sockets = {"Focal Length": 50.0, "F-Stop": 0.5, "Focus Distance": 5.0,
               "Max Blur": DEFOCUS_BLUR_PX / w}
    t, out = _timed(_group("RTFX Z Defocus", sockets, extra={"Depth": depth},
                           width=w, max_blur=DEFOCUS_BLUR_PX / w),
                    {"Image": img}, repeats, _nudge_socket("F-Stop", 0.5))
    ref = dof.apply(img, {"depth": depth}, **settings)
    rows.append(_row("dof", "node group", cost(t), size, _errors(out, ref),
                     f"RTFX Z Defocus, largest blur {DEFOCUS_BLUR_PX} px"))
    t, _ = _timed(_builtin("CompositorNodeDefocus", _defocus_setup, extra={"Z": depth}),
                  {"Image": img}, 1 if not quick else repeats)
    rows.append(_row("dof", f"blender: Defocus max blur {DEFOCUS_BLUR_PX}", cost(t), size,
                     note="Z buffer, f/0.5"))

    # Filters; Edges beside Filter Sobel.
    for name, effect, fn in (("RTFX Edges", filters.EDGES, filters.apply_edges),
                             ("RTFX Illustration", filters.ILLUSTRATION,
                              filters.apply_illustration),
                             ("RTFX Camera", filters.CAMERA, filters.apply_camera),
                             ("RTFX Projector", filters.PROJECTOR, filters.apply_projector)):
        values = {p.label: p.default for p in effect.params}
        t, out = _timed(_group(name, values), {"Image": img}, repeats)
        ref = fn(img, {}, **{p.name: v for p, v in zip(effect.params, values.values(),
                                                       strict=True)})
        rows.append(_row(effect.name, "node group", cost(t), size, _errors(out, ref), name))
    t, _ = _timed(_builtin("CompositorNodeFilter",
                           lambda n: compat.set_option(n, "filter_type", "SOBEL")),
                  {"Image": img}, repeats)
    rows.append(_row("edges", "blender: Filter Sobel", cost(t), size))
    rows += _resolution_change(h, w, repeats)
    return rows
