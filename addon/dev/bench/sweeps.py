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
- ``dof, max blur N px`` (N = 8, 16, 32, 64): RTFX fast, fast + near blur and
  Blender's Defocus (Z buffer, the same camera, max blur N) against the exact disc
  gather with the same camera and the same N: PSNR after the ``x / (1 + x)`` tone map.

Streak count and the streak pass count change the look (the star's arms and their
length), not its quality, so they are not swept against one reference; nor are the
filters (exact as specified: thickness sets the look) and the water grid (the scheme
is exact against its own dispersion relation at any size): :mod:`addon.dev.bench.filters`
and :mod:`addon.dev.bench.water` time them.

Blender points need the bpy module; without it only the RTFX points are measured.
Each row carries ``panel`` (the plot panel), ``family`` ("rtfx" or "blender") and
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


def _row(panel, family, setting, seconds, size, error, note=""):
    return {"effect": panel.split(",")[0], "path": f"{family}: {setting}", "panel": panel,
            "family": family, "setting": setting, "seconds": seconds, "size": size,
            "error": error, "note": note}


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


def dof_rows(image, depth, repeats, blurs=DEFOCUS_BLURS):
    size = f"{image.shape[1]}x{image.shape[0]}"
    rows, refs = [], {}
    for px in blurs:
        panel = f"dof, max blur {px} px"
        settings, (t_ref, ref) = _dof_reference(image, depth, px)
        refs[px] = ref
        rows.append(_row(panel, "rtfx", "reference", t_ref, size, {"psnr_db": 99.0},
                         "exact disc gather of the thin-lens CoC"))
        rows.append(_row(panel, "rtfx", "none (sharp)", 0.0, size,
                         {"psnr_db": psnr(image, ref), "max_abs": max_abs(image, ref)}))
        for label, extra in (("fast", {}), ("fast + near blur 0.5", {"near_blur": 0.5}),
                             ("fast + near blur 1", {"near_blur": 1.0})):
            s = dict(settings, **extra)
            t, out = timed(lambda s=s: dof.apply(image, {"depth": depth}, **s), repeats,
                           warmup=True)
            rows.append(_row(panel, "rtfx", label, t, size,
                             {"psnr_db": psnr(out, ref), "max_abs": max_abs(out, ref)}))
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
    dof_part, refs = dof_rows(image, depth, repeats, blurs)
    rows += dof_part
    if _has_bpy():
        rows += _blender_glare_rows(image, repeats)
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


def plot(rows, folder):
    """One PNG per effect (``sweep_glare.png``, ``sweep_dof.png``), a panel per
    reference, the Pareto front of each panel drawn; returns the paths written."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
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
            for family, marker, colour in (("rtfx", "o", "C0"), ("blender", "s", "C3")):
                sel = [i for i, r in enumerate(mine) if r["family"] == family]
                if sel:
                    ax.scatter([pts[i][0] for i in sel], [pts[i][1] for i in sel],
                               marker=marker, color=colour, label="RTFX" if family == "rtfx"
                               else "Blender built-in", zorder=3)
            front = pareto(pts)
            ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], "k--", lw=1,
                    label="Pareto front", zorder=2)
            for i in front:
                ax.annotate(mine[i]["setting"], pts[i], fontsize=7, xytext=(3, 3),
                            textcoords="offset points")
            ax.set_xscale("log")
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
    that fits (RTFX or Blender), from the Pareto front."""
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
