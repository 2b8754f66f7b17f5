"""Speed against error as curves: each effect's quality settings swept at 1920x1080,
every point timed (median of fresh runs) and measured against one exact reference
per plot panel, with Blender's built-in nodes at their own quality settings in the
same run.

Panels (one reference each; a plot never mixes references on one axis):

- ``glare``: RTFX glare (glow + 4 streaks, the default look) at Buffer Size x Glow
  Passes against its exact reference (FFT convolution with the ideal kernels):
  PSNR of the glare alone, the reference's peak as the signal.
- ``glare, Blender <type>``: Blender's Glare node, Bloom / Fog Glow / Streaks /
  Simple Star, at Low and Medium against the same type at High (the node's own best;
  its looks are not RTFX's, so RTFX's reference does not apply to them): a panel per
  type, whose reference is that type's High.
- ``dof, max blur N px`` (N = 8, 16, 32, 64): against the exact disc scatter with the
  same camera and the same N (``dof.reference``), PSNR after the ``x / (1 + x)`` tone
  map, the numpy core's fast quality (alone, with near blur 0.5 and 1, and with the
  talk's 256-entry blur tables ``table_z`` and ``table_w`` in place of the exact
  thin-lens formula: the table's error at its cost), its bokeh quality (alone and
  with near blur 1; fewer repeats, being several times slower), the RTFX Z Defocus
  node group of the fast quality, and Blender's Defocus (Z buffer, the same camera,
  max blur N).

The bokeh quality of the node group is left out of the sweep: on this repository's
2-core machine (shared with other work) its compositor render cost about 21 s per
1920x1080 frame at max blur 8 px beyond a pass-through tree, against 1.1-1.4 s for the
fast group and 1.0-1.3 s for the numpy bokeh in the same hour, so four panels (one
warm-up render and one timed each, the build besides) would add over three minutes to
the run; :mod:`addon.dev.bench.thin_lens` times it against the Cycles truth scenes.
The points added to each panel (the blur tables, the numpy bokeh and the fast group)
cost about 75 s of the run in all, measured on the same shared machine.

Streak count and the streak pass count change the look (the star's arms and their
length), not its quality, so they are not swept against one reference; nor are the
filters (exact as specified: thickness sets the look) and the water grid (the scheme
is exact against its own dispersion relation at any size): :mod:`addon.dev.bench.filters`
and :mod:`addon.dev.bench.water` time them.

Blender points (built-in nodes and node groups) need the bpy module; without it only
the numpy core's points are measured. Each row carries ``panel`` (the plot panel),
``family`` ("rtfx" or "blender"), ``face`` ("core", "node group" or "built-in"),
``quality`` ("fast" or "bokeh" for RTFX depth of field, else ``None``) and
``setting`` (the swept values, short).
"""

import numpy as np

from ...core import dof, glare
from .dof import SETTINGS as DOF_SETTINGS
from .dof import scene
from .glare import errors as glare_errors
from .measure import max_abs, psnr, save_figure, timed

BUFFER_SIZES = (0.125, 0.1875, 0.25, 0.375, 0.5)
GLOW_PASSES = (3, 5, 8)
GLARE_TYPES = (("BLOOM", "Bloom"), ("FOG_GLOW", "Fog Glow"), ("STREAKS", "Streaks"),
               ("SIMPLE_STAR", "Simple Star"))
QUALITIES = ("LOW", "MEDIUM", "HIGH")
DEFOCUS_BLURS = (8, 16, 32, 64)


#: The numpy core's points of each depth-of-field panel: (setting, settings beyond the
#: panel's camera, slow). Slow points (the bokeh quality, several times the fast one's
#: time) are timed with fewer repeats.
DOF_CORE_POINTS = (
    ("fast", {}, False),
    ("fast + near blur 0.5", {"near_blur": 0.5}, False),
    ("fast + near blur 1", {"near_blur": 1.0}, False),
    ("fast, table_z", {"blur_lookup": "table_z"}, False),
    ("fast, table_w", {"blur_lookup": "table_w"}, False),
    ("bokeh", {"quality": "bokeh"}, True),
    ("bokeh + near blur 1", {"quality": "bokeh", "near_blur": 1.0}, True),
)


def _row(panel, family, setting, seconds, size, error, note="", *, face=None, quality=None):
    return {"effect": panel.split(",")[0], "path": f"{family}: {setting}", "panel": panel,
            "family": family, "setting": setting, "seconds": seconds, "size": size,
            "error": error, "note": note,
            "face": face or ("core" if family == "rtfx" else "built-in"), "quality": quality}


def _image_errors(out, ref):
    return {"psnr_db": psnr(out, ref), "max_abs": max_abs(out, ref)}


def glare_rows(image, repeats):
    size = f"{image.shape[1]}x{image.shape[0]}"
    t_ref, (ref_comp, ref) = timed(lambda: glare.reference(image), 1)
    rows = [_row("glare", "rtfx", "reference", t_ref, size, {"psnr_db": 99.0},
                 "FFT convolution with the ideal glow and a^x line kernels")]
    for b in BUFFER_SIZES:
        for n in GLOW_PASSES:
            s = {"buffer_size": b, "glow_passes": n}
            t, comp = timed(lambda s=s: glare.apply(image, {}, **s), repeats, warmup=True)
            _, only = glare.glare(image, composite=False, **s)
            rows.append(_row("glare", "rtfx", f"buffer {b:g}, {n} passes", t, size,
                             glare_errors(only, ref, comp, ref_comp)))
    return rows


def _dof_reference(image, depth, blur_px):
    settings = dict(DOF_SETTINGS, max_blur=blur_px / image.shape[1])
    return settings, timed(lambda: dof.reference(image, {"depth": depth}, **settings), 1)


def dof_rows(image, depth, repeats, blurs=DEFOCUS_BLURS, slow_repeats=None):
    """The numpy core's rows of each ``dof, max blur N px`` panel (N in ``blurs``) and
    ``{N: reference}``; the slow points (:data:`DOF_CORE_POINTS`) take ``slow_repeats``
    (default ``repeats``)."""
    size = f"{image.shape[1]}x{image.shape[0]}"
    rows, refs = [], {}
    for px in blurs:
        panel = f"dof, max blur {px} px"
        settings, (t_ref, ref) = _dof_reference(image, depth, px)
        refs[px] = ref
        rows.append(_row(panel, "rtfx", "reference", t_ref, size, {"psnr_db": 99.0},
                         "exact disc gather of the thin-lens CoC"))
        rows.append(_row(panel, "rtfx", "none (sharp)", 0.0, size, _image_errors(image, ref)))
        for label, extra, slow in DOF_CORE_POINTS:
            s = dict(settings, **extra)
            n = slow_repeats if slow and slow_repeats else repeats
            t, out = timed(lambda s=s: dof.apply(image, {"depth": depth}, **s), n,
                           warmup=True)
            note = f"median of {n}" if slow else ""
            if "blur_lookup" in extra:
                note = (f"{dof.TABLE_ENTRIES}-entry table from {dof.EFFECT.param('table_near').default:g} "
                        f"to {dof.EFFECT.param('table_far').default:g} m")
            row = _row(panel, "rtfx", label, t, size, _image_errors(out, ref), note,
                       quality=s.get("quality", "fast"))
            row["lookup"] = s.get("blur_lookup", "exact")
            rows.append(row)
    return rows, refs


# --------------------------------------------------------------------------- Blender


def _blender_glare_rows(image, repeats):
    from ... import compat
    from .nodes import _builtin, _nudge_socket, _Rounds

    size = f"{image.shape[1]}x{image.shape[0]}"
    rgba = np.concatenate([image, np.ones(image.shape[:2] + (1,), np.float32)], 2)
    rounds = _Rounds(rgba)
    try:
        for kind, _ in GLARE_TYPES:
            for quality in QUALITIES:
                def setup(node, kind=kind, quality=quality):
                    compat.set_option(node, "glare_type", kind)
                    compat.set_option(node, "quality", quality)
                    if "Threshold" in node.inputs:
                        node.inputs["Threshold"].default_value = 1.0
                rounds.add((kind, quality), _builtin("CompositorNodeGlare", setup),
                           _nudge_socket("Threshold", 1.0) if compat.IS_5X else None)
        got = rounds.run(repeats)
    finally:
        rounds.close()
    rows = []
    for kind, label in GLARE_TYPES:
        high = got[(kind, "HIGH")][1][..., :3] - image
        for quality in QUALITIES:
            seconds, out = got[(kind, quality)]
            only = out[..., :3] - image
            peak = float(np.abs(high).max()) or 1.0
            mse = float(np.mean((only.astype(np.float64) - high) ** 2))
            err = {"psnr_db": 99.0 if mse <= 1e-20 else 10.0 * np.log10(peak * peak / mse),
                   "max_rel": float(np.abs(only - high).max()) / peak}
            rows.append(_row(f"glare, Blender {label}", "blender", f"{label} {quality.title()}",
                             seconds, size, err, f"against Glare {label} High"))
    return rows


def _blender_defocus_rows(image, depth, refs, repeats):
    import bpy

    from .nodes import _builtin, _Rounds

    size = f"{image.shape[1]}x{image.shape[0]}"
    rgba = np.concatenate([image, np.ones(image.shape[:2] + (1,), np.float32)], 2)
    cam = bpy.data.cameras.new("rtfx sweep lens")
    cam.lens, cam.sensor_width = DOF_SETTINGS["focal_length"], DOF_SETTINGS["sensor_width"]
    cam.sensor_fit = "HORIZONTAL"
    cam.dof.focus_distance = DOF_SETTINGS["focus_distance"]
    camera = bpy.data.objects.new("rtfx sweep lens", cam)
    rows = []
    try:
        for px, ref in refs.items():
            rounds = _Rounds(rgba)
            try:
                def setup(node, px=px, scratch=None):
                    node.use_zbuffer = True
                    node.f_stop = DOF_SETTINGS["f_stop"]
                    node.blur_max = px

                def build(scratch, src, px=px):
                    scratch.scene.camera = camera
                    node, out = _builtin("CompositorNodeDefocus", lambda n: setup(n, px),
                                         extra={"Z": depth})(scratch, src)
                    node.scene = scratch.scene
                    return node, out

                rounds.add(px, build)
                rounds.base.scene.camera = camera
                got = rounds.run(repeats if px <= 16 else 1)
            finally:
                rounds.close()
            seconds, out = got[px]
            rows.append(_row(f"dof, max blur {px} px", "blender", f"Defocus max blur {px}",
                             seconds, size, {"psnr_db": psnr(out[..., :3], ref),
                                             "max_abs": max_abs(out[..., :3], ref)},
                             "Z buffer, the same camera and f-stop"))
    finally:
        bpy.data.objects.remove(camera)
        bpy.data.cameras.remove(cam)
    return rows


def _group_dof_rows(image, depth, refs, repeats):
    """The RTFX Z Defocus node group of the fast quality in each depth-of-field panel
    (``refs``: ``{N: reference}``), the same camera as the core's points: its
    compositor cost beyond a pass-through tree, all panels in one set of rounds."""
    from .nodes import _group, _nudge_socket, _Rounds

    h, w = image.shape[:2]
    rgba = np.concatenate([image, np.ones((h, w, 1), np.float32)], 2)
    rounds = _Rounds(rgba)
    try:
        for px in refs:
            s = dict(DOF_SETTINGS, max_blur=px / w)
            values = {p.label: s[p.name] for p in dof.PARAMS if p.name in s}
            rounds.add(px, _group("RTFX Z Defocus", values, extra={"Depth": depth}, width=w,
                                  max_blur=s["max_blur"]), _nudge_socket("F-Stop", s["f_stop"]))
        got = rounds.run(repeats)
    finally:
        rounds.close()
    return [_row(f"dof, max blur {px} px", "rtfx", "node group fast", got[px][0], f"{w}x{h}",
                 _image_errors(got[px][1][..., :3], ref),
                 f"RTFX Z Defocus at max blur {px} px, cost beyond a pass-through tree",
                 face="node group",
                 quality="fast")
            for px, ref in refs.items()]


def _has_bpy():
    try:
        import bpy  # noqa: F401
    except ImportError:
        return False
    return True


def run(quick=False):
    h, w = (135, 240) if quick else (1080, 1920)
    repeats = 2 if quick else 5
    image, depth = scene(h, w)
    blurs = (2, 4) if quick else DEFOCUS_BLURS
    rows = glare_rows(image, repeats)
    dof_part, refs = dof_rows(image, depth, repeats, blurs, slow_repeats=1 if quick else 2)
    rows += dof_part
    if _has_bpy():
        rows += _blender_glare_rows(image, repeats)
        rows += _group_dof_rows(image, depth, refs, repeats if quick else 3)
        rows += _blender_defocus_rows(image, depth, refs, 1 if quick else 3)
    return rows


# --------------------------------------------------------------------------- report


def pareto(points):
    """Indices of the points (seconds, psnr) that no other point beats on both."""
    front = []
    for i, (t, e) in enumerate(points):
        if not any((t2 <= t and e2 >= e) and (t2 < t or e2 > e)
                   for j, (t2, e2) in enumerate(points) if j != i):
            front.append(i)
    return sorted(front, key=lambda i: points[i][0])


def _panels(rows):
    panels = {}
    for r in rows:
        if "panel" in r and r["seconds"] == r["seconds"]:
            panels.setdefault(r["panel"], []).append(r)
    return panels


#: Plot style of each kind of point, by (family, face, quality): (legend, marker, colour).
#: Colour tells the face apart (numpy core, node group, Blender's node), the marker the
#: quality (circle and triangle fast, diamond bokeh; a plus the fast quality through
#: the talk's blur table).
STYLES = {
    ("rtfx", "core", None): ("RTFX", "o", "C0"),
    ("rtfx", "core", "fast"): ("RTFX fast (numpy)", "o", "C0"),
    ("rtfx", "core", "fast, table"): ("RTFX fast, blur table (numpy)", "P", "C0"),
    ("rtfx", "core", "bokeh"): ("RTFX bokeh (numpy)", "D", "C1"),
    ("rtfx", "node group", "fast"): ("RTFX fast (node group)", "^", "C2"),
    ("rtfx", "node group", "bokeh"): ("RTFX bokeh (node group)", "d", "C4"),
    ("blender", "built-in", None): ("Blender built-in", "s", "C3"),
}


def style(row):
    """``(legend, marker, colour)`` of a sweep row (:data:`STYLES`)."""
    rtfx = row["family"] == "rtfx"
    face = row.get("face") or ("core" if rtfx else "built-in")
    quality = row.get("quality")
    if row.get("lookup", "exact") != "exact":
        quality += ", table"
    fallback = ("rtfx", "core", None) if rtfx else ("blender", "built-in", None)
    return STYLES.get((row["family"], face, quality), STYLES[fallback])


def _seconds_label(value, _pos):
    return f"{value:.2g}"


def plot(rows, folder):
    """One PNG per effect (``sweep_glare.png``, ``sweep_dof.png``), a panel per
    reference, the Pareto front of each panel drawn; returns the paths written."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib import ticker
    except ImportError:
        return []
    import os


    panels = _panels(rows)
    written = []
    for effect in sorted({p.split(",")[0] for p in panels}):
        names = [p for p in panels if p.split(",")[0] == effect]
        cols = min(3, len(names))
        rows_n = -(-len(names) // cols)
        fig, axes = plt.subplots(rows_n, cols, figsize=(5.0 * cols, 4.0 * rows_n), dpi=100,
                                 squeeze=False)
        for ax in axes.flat[len(names):]:
            ax.set_visible(False)
        for ax, name in zip(list(axes.flat)[: len(names)], names, strict=True):
            # The references (PSNR 99: each is its own panel's) are named in the title.
            refs = [r for r in panels[name] if r["error"]["psnr_db"] >= 99.0]
            mine = [r for r in panels[name] if r["seconds"] > 0 and r not in refs]
            pts = [(r["seconds"], min(r["error"]["psnr_db"], 99.0)) for r in mine]
            kinds = [style(r) for r in mine]
            for kind in dict.fromkeys(kinds):
                sel = [i for i, k in enumerate(kinds) if k == kind]
                ax.scatter([pts[i][0] for i in sel], [pts[i][1] for i in sel],
                           marker=kind[1], color=kind[2], label=kind[0], zorder=3)
            front = pareto(pts)
            ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], "k--", lw=1,
                    label="Pareto front", zorder=2)
            # The front's points are named, and the blur tables (which table, off it).
            named = set(front) | {i for i, r in enumerate(mine)
                                  if r.get("lookup", "exact") != "exact"}
            for i in sorted(named):
                ax.annotate(mine[i]["setting"], pts[i], fontsize=7, xytext=(3, 3),
                            textcoords="offset points")
            ax.set_xscale("log")
            # Labelled ticks at 1, 2 and 5 of each decade (every step of it where the
            # panel spans less than a decade), short, and turned so that they never
            # run into each other; the other minor ticks stay unlabelled.
            span = max(p[0] for p in pts) / min(p[0] for p in pts) if pts else 10.0
            subs = (1.0, 2.0, 5.0) if span >= 10.0 else tuple(range(1, 10))
            ax.xaxis.set_major_locator(ticker.LogLocator(base=10.0, subs=subs))
            ax.xaxis.set_major_formatter(ticker.FuncFormatter(_seconds_label))
            ax.xaxis.set_minor_formatter(ticker.NullFormatter())
            ax.tick_params(axis="x", which="both", labelsize=7, labelrotation=30)
            ax.set_xlabel(f"seconds per {mine[0]['size'] if mine else ''} frame (log)")
            ref = "the node's own High" if "Blender" in name else "the exact reference"
            ax.set_ylabel(f"PSNR (dB) against {ref}")
            took = ", ".join(f"{r['seconds']:.2g} s" for r in refs)
            ax.set_title(f"{name} (reference: {took})" if took else name, fontsize=9)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
        written.append(save_figure(fig, os.path.join(folder, f"sweep_{effect}.png")))
    return written


BUDGETS = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)


def budget_table(rows):
    """Markdown: for each panel and frame budget, the most accurate measured setting
    that fits, whichever it is (RTFX fast or bokeh, numpy core or node group, or
    Blender's node): a point of the panel's Pareto front, listed where it improves on
    the smaller budget's."""
    lines = ["| panel | budget per 1080p frame | best setting within it | seconds | PSNR dB |",
             "|---|---|---|---|---|"]
    for name, mine in _panels(rows).items():
        mine = [r for r in mine if r["seconds"] > 0 and r["setting"] != "reference"]
        last = None
        for budget in BUDGETS:
            fits = [r for r in mine if r["seconds"] <= budget]
            if not fits:
                continue
            best = max(fits, key=lambda r: (r["error"]["psnr_db"], -r["seconds"]))
            if best is last:
                continue
            last = best
            who = "RTFX" if best["family"] == "rtfx" else "Blender"
            lines.append(f"| {name} | {budget * 1e3:.0f} ms | {who} {best['setting']} | "
                         f"{best['seconds']:.3f} | {best['error']['psnr_db']:.1f} |")
    return "\n".join(lines)
