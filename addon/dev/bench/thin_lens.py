"""Depth of field against the truth a renderer gives: each scene of
:mod:`addon.dev.bench.truth_scenes` rendered by Cycles through a pinhole (image + Z) and
through the camera's own thin lens; the pinhole frame goes through Blender's Defocus
node, RTFX's fast and bokeh qualities (numpy core and the RTFX Z Defocus node group)
and the exact reference, each compared with the thin-lens frame (PSNR after the
``x / (1 + x)`` tone map) and timed in the same run. Needs bpy.

``python -m addon.dev.bench.thin_lens [--quick] [-o DOCS]`` also writes the comparison
page (``dof_truth.md``), its pictures and plot into DOCS; the renders are kept in
``.cache/dof_truth`` (made once, reused). ``python -m addon bench thin-lens`` gives
the rows for the main report.
"""

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time

import numpy as np

from ...core import dof
from .. import REPO as ROOT
from . import truth_scenes
from .measure import psnr, save_figure, timed, tone_map

CACHE = os.path.join(ROOT, ".cache", "dof_truth")

#: Methods in table order: (key, label).
METHODS = (
    ("none", "nothing (pinhole)"),
    ("defocus", "Blender Defocus"),
    ("fast", "RTFX fast"),
    ("bokeh", "RTFX bokeh (core)"),
    ("group", "RTFX bokeh (node group)"),
    ("reference", "exact reference"),
)

#: Blender Defocus bokeh types by blade count (it has no anamorphic ratio).
DEFOCUS_SHAPES = {3: "TRIANGLE", 4: "SQUARE", 5: "PENTAGON", 6: "HEXAGON", 7: "HEPTAGON",
                  8: "OCTAGON"}


def settings_of(lens, blur_px, width, **extra):
    """RTFX dof settings for a truth scene's camera with Max Blur ``blur_px``."""
    return dict(focal_length=lens["focal_length"], sensor_width=lens["sensor_width"],
                f_stop=lens["f_stop"], focus_distance=lens["focus_distance"],
                max_blur=blur_px / width, aperture_blades=lens["blades"],
                aperture_rotation=lens["rotation"], aperture_ratio=lens["ratio"],
                use_camera=False, **extra)


def largest_radius(depth, lens, width):
    """The scene's largest blur radius in pixels (Cycles' circle of confusion)."""
    s = settings_of(lens, width * 0.25, width)
    return float(np.abs(dof.signed_radius(depth, s, sensor_fit="HORIZONTAL")).max())


def _composite(scene, exr_path, size, folder, add_node):
    """Composite the pinhole EXR (image and Z) through the node ``add_node(tree, temp)
    -> (node, depth input name)`` makes; returns ``(pixels, seconds)``, the seconds
    including the EXR's load."""
    import bpy

    from ... import compat
    from ...passes.read import load_pixels

    temp = bpy.data.scenes.new(".rtfx-defocus")
    image = bpy.data.images.load(exr_path, check_existing=False)
    try:
        temp.camera = scene.camera
        temp.render.resolution_x, temp.render.resolution_y = size
        temp.render.resolution_percentage = 100
        compat.set_exr(temp.render.image_settings, multilayer=False)
        tree = compat.compositor_tree(temp)
        source = tree.nodes.new("CompositorNodeImage")
        source.image = image
        source.layer = bpy.context.view_layer.name
        node, depth_input = add_node(tree, temp)
        tree.links.new(compat.find_socket(source.outputs, "Combined"), node.inputs["Image"])
        tree.links.new(compat.find_socket(source.outputs, "Depth"), node.inputs[depth_input])
        tree.links.new(node.outputs["Image"], compat.output_socket(tree))
        temp.render.filepath = os.path.join(folder, "defocus.exr")
        started = time.perf_counter()
        bpy.ops.render.render(write_still=True, scene=temp.name)
        return load_pixels(temp.render.filepath), time.perf_counter() - started
    finally:
        bpy.data.scenes.remove(temp)
        bpy.data.images.remove(image)


def _defocus_node(lens, blur_max):
    """Blender's Defocus node: Z buffer, the scene camera, the lens's f-stop, the bokeh
    type of its blade count and rotation."""
    def add(tree, temp):
        node = tree.nodes.new("CompositorNodeDefocus")
        node.use_zbuffer, node.f_stop, node.blur_max, node.scene = True, lens["f_stop"], \
            blur_max, temp
        node.bokeh = DEFOCUS_SHAPES.get(min(lens["blades"], 8), "CIRCLE") if (
            lens["blades"] >= 3) else "CIRCLE"
        node.angle = math.radians(lens["rotation"])
        return node, "Z"
    return add


def _group_node(settings, width, quality):
    """The RTFX Z Defocus group of ``quality`` with the scene's camera values."""
    def add(tree, temp):
        from ... import api, compat

        # Every setting that shapes the group (the near field's input, the aperture).
        group = api.ensure_node_group(
            "RTFX Z Defocus", width=width, quality=quality,
            **{k: settings[k] for k in ("max_blur", "near_blur", "aperture_blades",
                                        "aperture_rotation", "aperture_ratio") if k in settings})
        node = tree.nodes.new(compat.group_node_type(compat.COMPOSITOR))
        node.node_tree = group
        values = {p.label: settings[p.name] for p in dof.PARAMS if p.name in settings}
        values["Sensor Fit"] = dof.SENSOR_FITS.index("HORIZONTAL")
        for sock in node.inputs:
            if sock.name in values and sock.name != "Quality":
                sock.default_value = values[sock.name]
        return node, "Depth"
    return add


def _load(pin_exr, lens_exr):
    from ...passes.read import split_exr

    pin = split_exr(pin_exr, ["image", "depth"])
    truth = split_exr(lens_exr, ["image"])["image"][..., :3] if lens_exr else None
    return pin["image"][..., :3], pin["depth"], truth


def measure_scene(name, *, folder=CACHE, quick=False, repeats=3, log=print):
    """Every method on scene ``name``: ``(rows, pictures)``, pictures by method key
    (truth under ``"truth"``)."""
    import bpy

    size = dict(width=160, height=90, pinhole_samples=8, lens_samples=32) if quick else {}
    pin_exr, lens_exr = truth_scenes.render_truth(folder, name, log=log, **size)
    image, depth, truth = _load(pin_exr, lens_exr)
    scene = truth_scenes.build(name, image.shape[1], image.shape[0])
    h, w = image.shape[:2]
    lens = truth_scenes.lens(name)
    blur_px = math.ceil(largest_radius(depth, lens, w)) + 1
    passes = {"depth": depth}
    fast = settings_of(lens, blur_px, w)
    bokeh = settings_of(lens, blur_px, w, quality="bokeh", near_blur=1.0)
    pics, secs = {"truth": truth, "none": image}, {"none": 0.0}
    with tempfile.TemporaryDirectory(prefix="rtfx-truth-") as tmp:
        composites = {"defocus": _defocus_node(lens, blur_px),
                      "group": _group_node(bokeh, w, "bokeh")}
        try:  # builds the group, and warms the compositor up (untimed)
            _composite(scene, pin_exr, (w, h), tmp, composites["group"])
        except (ValueError, KeyError, TypeError, RuntimeError) as exc:
            log(f"truth {name}: node group not measured: {exc}")
            del composites["group"]
        got = {key: [] for key in composites}
        for _ in range(max(1, repeats)):  # interleaved, so that a change in load falls on both
            for key, add_node in composites.items():
                pics[key], seconds = _composite(scene, pin_exr, (w, h), tmp, add_node)
                got[key].append(seconds)
        secs.update({key: statistics.median(v) for key, v in got.items()})
    for key, s in (("fast", fast), ("bokeh", bokeh)):
        secs[key], pics[key] = timed(
            lambda s=s: dof.apply(image, passes, sensor_fit="HORIZONTAL", **s), repeats,
            warmup=True)
    secs["reference"], pics["reference"] = timed(
        lambda: dof.reference(image, passes, sensor_fit="HORIZONTAL", **fast), 1)
    rows = []
    for key, label in METHODS:
        if key not in pics:
            continue
        pics[key] = pics[key][..., :3]
        rows.append({"effect": "dof vs Cycles lens", "path": label, "size": f"{w}x{h}",
                     "seconds": secs[key], "error": {"psnr_db": psnr(pics[key], truth)},
                     "note": f"{name}; max blur {blur_px} px"
                     + (f"; includes the EXR load; median of {repeats}, interleaved with "
                        + ("the group" if key == "defocus" else "Defocus")
                        if key in ("defocus", "group") else ""),
                     "scene": name, "method": key})
    log(f"truth {name}: " + ", ".join(f"{r['method']} {r['error']['psnr_db']:.2f} dB"
                                      for r in rows))
    del bpy
    return rows, pics


def timing_rows(*, folder=CACHE, repeats=7, log=print):
    """RTFX fast (without and with near blur) and bokeh (core) on the 1920x1080 frame,
    in the same run: one warm-up each, then ``repeats`` rounds of each in turn
    (interleaved, so that a change in the machine's load falls on all), medians of
    wall and of CPU seconds."""
    t = truth_scenes.TIMING
    pin_exr, _ = truth_scenes.render_truth(folder, t["name"], width=t["width"],
                                           height=t["height"], pinhole_samples=t["samples"],
                                           lens_samples=0, log=log)
    image, depth, _ = _load(pin_exr, None)
    h, w = image.shape[:2]
    lens = truth_scenes.lens(t["name"])
    blur_px = math.ceil(largest_radius(depth, lens, w)) + 1
    # The bokeh quality always spreads the near field over what lies behind it; the
    # fast path does so only with near blur, so it is timed both ways.
    runs = {key: settings_of(lens, blur_px, w, **extra) for key, extra in
            (("fast", {}), ("fast_near", {"near_blur": 1.0}),
             ("bokeh", {"quality": "bokeh", "near_blur": 1.0}))}
    walls, cpus = {key: [] for key in runs}, {key: [] for key in runs}
    for round_ in range(repeats + 1):
        for key, s in runs.items():
            wall, started = time.perf_counter(), time.process_time()
            dof.apply(image, {"depth": depth}, sensor_fit="HORIZONTAL", **s)
            if round_:  # the first round warms up
                walls[key].append(time.perf_counter() - wall)
                cpus[key].append(time.process_time() - started)
    rows = []
    secs = {key: statistics.median(v) for key, v in walls.items()}
    cpu = {key: statistics.median(v) for key, v in cpus.items()}
    for key in secs:
        note = (f"{t['name']} scene, max blur {blur_px} px; CPU {cpu[key]:.2f} s per run "
                f"(all threads); medians of {repeats}, interleaved")
        if key == "bokeh":
            note += "".join(f"; bokeh / {label} {secs['bokeh'] / secs[k]:.2f}x wall, "
                            f"{cpu['bokeh'] / cpu[k]:.2f}x CPU"
                            for k, label in (("fast", "fast"), ("fast_near", "fast + near blur")))
        label = "fast + near blur 1" if key == "fast_near" else key
        rows.append({"effect": "dof 1080p timing", "path": f"RTFX {label} (core)",
                     "size": f"{w}x{h}", "seconds": secs[key], "error": {}, "note": note,
                     "method": key})
    return rows


def run(quick=False, *, log=print, pictures=None):
    """Rows of every truth scene (and, full runs, the 1080p timing)."""
    rows = []
    for name in truth_scenes.SCENES:
        got, pics = measure_scene(name, quick=quick, log=log)
        rows.extend(got)
        if pictures is not None:
            pictures[name] = pics
    if not quick:
        rows.extend(timing_rows(log=log))
    return rows


# --- the comparison page ----------------------------------------------------------------


def _panel(image, scale):
    """Tone-mapped, display-encoded (sRGB-ish 1/2.2), ``scale``-times smaller."""
    x = tone_map(image)
    if scale > 1:
        h, w = (x.shape[0] // scale) * scale, (x.shape[1] // scale) * scale
        x = x[:h, :w].reshape(h // scale, scale, w // scale, scale, 3).mean(axis=(1, 3))
    return np.clip(x, 0, 1) ** (1 / 2.2)


def _error_panel(image, truth, scale):
    """Absolute tone-mapped error, x4, as grey."""
    e = np.abs(tone_map(image) - tone_map(truth)).mean(axis=2, keepdims=True) * 4.0
    e = np.repeat(np.clip(e, 0, 1), 3, axis=2)
    if scale > 1:
        h, w = (e.shape[0] // scale) * scale, (e.shape[1] // scale) * scale
        e = e[:h, :w].reshape(h // scale, scale, w // scale, scale, 3).mean(axis=(1, 3))
    return e


def scene_picture(pics, path, scale=2):
    """Truth, Defocus, RTFX bokeh over their error maps (row 1: pictures, row 2: the
    pinhole and the errors of Defocus and of bokeh), as an 8-bit PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ...util.atomic import atomic_path

    truth = pics["truth"]
    top = [_panel(pics[k], scale) for k in ("truth", "defocus", "bokeh")]
    bottom = [_panel(pics["none"], scale), _error_panel(pics["defocus"], truth, scale),
              _error_panel(pics["bokeh"], truth, scale)]
    gap = np.ones((top[0].shape[0], 4, 3))
    rows = [np.concatenate([p for q in row for p in (q, gap)][:-1], axis=1)
            for row in (top, bottom)]
    # Arrays hold row 0 at the bottom (Blender's order): the top panels go last.
    grid = np.concatenate([rows[1], np.ones((4, rows[0].shape[1], 3)), rows[0]], axis=0)
    with atomic_path(path, suffix=".png") as tmp:
        plt.imsave(tmp, grid[::-1], format="png")
    return path


def plot(rows, path):
    """Seconds (log) against PSNR, a colour per method and a marker per scene."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(dict.fromkeys(r["scene"] for r in rows if "scene" in r))
    markers = "osD^vP*X"
    fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=110)
    for i, (key, label) in enumerate(METHODS):
        for j, name in enumerate(scenes):
            got = [r for r in rows if r.get("scene") == name and r["method"] == key]
            if not got:
                continue
            x = max(got[0]["seconds"], 1e-3)
            ax.scatter([x], [got[0]["error"]["psnr_db"]], color=f"C{i}", marker=markers[j % 8],
                       label=label if j == 0 else None)
    for j, name in enumerate(scenes):
        ax.scatter([], [], color="grey", marker=markers[j % 8], label=name)
    ax.set_xscale("log")
    ax.set_xlabel("seconds per 640x360 frame (log; nothing drawn at 1 ms)")
    ax.set_ylabel("PSNR against the Cycles thin lens (dB)")
    ax.set_title("Depth of field against Cycles' thin lens")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return save_figure(fig, path)


def page(rows, timing, machine):
    """The Markdown of docs/dof_truth.md."""
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    cell = {(r["scene"], r["method"]): r for r in rows}
    head = "| scene | " + " | ".join(label for _, label in METHODS) + " |"
    lines = [head, "|---" * (len(METHODS) + 1) + "|"]
    for name in scenes:
        bits = []
        for key, _ in METHODS:
            r = cell.get((name, key))
            bits.append("-" if r is None else
                        f"{r['error']['psnr_db']:.2f} dB, {r['seconds']:.3g} s")
        lines.append(f"| {name} | " + " | ".join(bits) + " |")
    docs = "\n".join(f"- **{n}**: {truth_scenes.SCENES[n]['doc']}; "
                     f"{_camera_line(truth_scenes.lens(n))}" for n in scenes)
    pics = "\n\n".join(f"### {n}\n\n![{n}: truth, Defocus, RTFX bokeh; pinhole, Defocus "
                       f"error, bokeh error](images/dof_truth_{n}.png)" for n in scenes)
    t = "\n".join(f"| {r['path']} | {r['size']} | {r['seconds']:.3f} s | {r['note']} |"
                  for r in timing)
    return DOC_TEMPLATE.format(machine=machine, scenes=docs, table="\n".join(lines),
                               pictures=pics, timing=t, targets=targets(rows, timing))


def targets(rows, timing):
    """The targets as Markdown lines: bokeh (core, node group) at least Defocus + 2 dB
    on every scene, the group at 1/30 of Defocus's time or less, the core's bokeh at
    1920x1080 within 4x of the fast path."""
    cell = {(r["scene"], r["method"]): r for r in rows}
    out = []
    for name in dict.fromkeys(r["scene"] for r in rows):
        d = cell.get((name, "defocus"))
        bits = []
        for key in ("bokeh", "group"):
            r = cell.get((name, key))
            if r is None or d is None:
                bits.append(f"{key}: not measured")
                continue
            gain = r["error"]["psnr_db"] - d["error"]["psnr_db"]
            bits.append(f"{key} {gain:+.2f} dB ({'met' if gain >= 2.0 else 'missed'})")
            if key == "group":
                ratio = r["seconds"] / d["seconds"]
                bits.append(f"group time 1/{1 / ratio:.0f} of Defocus "
                            f"({'met' if ratio <= 1 / 30 else 'missed'})")
        out.append(f"- {name}: against Defocus, " + ", ".join(bits))
    speed = {r["method"]: r for r in timing}
    if {"fast", "fast_near", "bokeh"} <= set(speed):
        plain, like = (speed["bokeh"]["seconds"] / speed[k]["seconds"]
                       for k in ("fast", "fast_near"))
        out.append(f"- 1920x1080: bokeh {like:.1f}x the wall time of the fast path with the "
                   f"same near-field spread (near blur 1; {'met' if like <= 4 else 'missed'}: "
                   f"within 4x), {plain:.1f}x the fast path without it "
                   f"({'met' if plain <= 4 else 'missed'}); the bokeh quality always spreads "
                   "the near field")
    return "\n".join(out)


def _camera_line(lens):
    bits = [f"{lens['focal_length']:.0f} mm f/{lens['f_stop']:g}, focus "
            f"{lens['focus_distance']:g} m"]
    if lens["blades"]:
        bits.append(f"{lens['blades']} blades rotated {lens['rotation']:g} degrees")
    if lens["ratio"] != 1:
        bits.append(f"anamorphic ratio {lens['ratio']:g}")
    return ", ".join(bits)


DOC_TEMPLATE = """# Depth of field against Cycles' thin lens

Each scene is rendered by Cycles twice with the same samples and seed: through a
pinhole (image and Z, what every method below gets) and through the camera's own
thin lens (the truth). PSNR is measured after the ``x / (1 + x)`` tone map; the
core's seconds are medians of 3 runs after a warm-up; Defocus and the node group are
medians of 3 runs interleaved with each other after a warm-up (their times include
loading the pinhole EXR into the compositor); the reference runs once. Made by `python -m addon.dev.bench.thin_lens -o docs`
(renders cached in `.cache/dof_truth`). Measured on {machine}, a machine whose 2
cores were shared with other work: timings are noisy.

{scenes}

## Results (PSNR against the thin lens, seconds)

{table}

![speed against error](images/dof_truth_speed_error.png)

## Targets

{targets}

## 1920x1080 timing (core, same run)

| path | size | seconds | note |
|---|---|---|---|
{timing}

## Pictures

Top: truth, Blender Defocus, RTFX bokeh (core). Bottom: the pinhole frame, the
errors of Defocus and of RTFX bokeh (tone-mapped absolute difference x4). Half size.

{pictures}
"""


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m addon.dev.bench.thin_lens",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="160x90 renders, few samples")
    parser.add_argument("-o", "--output", default="", help="docs folder for the page")
    args = parser.parse_args(argv)
    from ...util.atomic import write_text
    from . import machine

    pictures = {}
    rows = run(args.quick, pictures=pictures)
    scene_rows = [r for r in rows if "scene" in r]
    timing = [r for r in rows if "scene" not in r]
    for r in rows:
        print(f"{r['effect']:22s} {r['path']:26s} {r['size']:10s} {r['seconds']:9.4f} s "
              f"{r['error'].get('psnr_db', float('nan')):6.2f} dB  {r['note']}")
    if args.output:
        images = os.path.join(args.output, "images")
        os.makedirs(images, exist_ok=True)
        for name, pics in pictures.items():
            scene_picture(pics, os.path.join(images, f"dof_truth_{name}.png"))
        plot(scene_rows, os.path.join(images, "dof_truth_speed_error.png"))
        write_text(os.path.join(args.output, "dof_truth.md"),
                   page(scene_rows, timing, machine()))
        write_text(os.path.join(args.output, "dof_truth.json"),
                   json.dumps({"machine": machine(), "rows": rows}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
