"""Gloss-filtered mip maps against box mips and the exact reference, per level, and
the temporal test: an environment rotating by a fraction of a texel per frame seen
in a blurry reflection (:mod:`addon.core.gloss`).

Per level ``n``: the time to build that level from the one above (median), and the
relative RMS error against :func:`~addon.core.gloss.reference` (the ideal blur of
width ``sigma_n``, on the sphere), for gloss mips and for box mips (level 3 of the
environment also with the tone-mapped PSNR the report's plot uses). Box mips are
measured against the same ideal gloss blur (what a blurry surface wants) and against
the ideal blur of a box chain's own width (``box_own_rel``): they miss both.

Flicker: a procedural HDR environment (sky, a sharp horizon, small bright lights,
window stripes) is rotated by ``STEP`` texels of level 0 per frame. A static camera
sees a blurry mirror of it: the level standing for ``sigma`` bilinearly looked up at
fixed directions. The ideal frame is the exact blur of the same level-0 frame at those
directions. Flicker is the RMS over pixels and frames of the frame-to-frame change
that the ideal frames do not have, ``(M_(t+1) - M_t) - (R_(t+1) - R_t)``, relative
to the RMS of the ideal frames.
"""

import math

import numpy as np

from ...core import gloss
from .measure import psnr, save_figure, timed

#: The level whose rows carry a tone-mapped PSNR for the speed-against-error plot.
HEADLINE_LEVEL = 3

#: Rotation per frame in texels of level 0 (a fraction of a texel).
STEP = 0.3

#: Point samples per texel and axis of the rotating environment: enough that level 0
#: itself hardly changes as its hard-edged lights cross sample positions.
FLICKER_SUPERSAMPLE = 16

#: Window stripes round the horizon (light and dark pairs): 2.7 texels a pair at 128
#: columns, so level 0 of the test sizes holds them without aliasing.
STRIPES = 48

#: The procedural environment's small lights: (longitude, latitude) in degrees,
#: radiance, angular radius in degrees.
LIGHTS = ((40.0, 25.0, 400.0, 0.6), (130.0, 8.0, 60.0, 1.2), (250.0, 45.0, 2000.0, 0.4),
          (300.0, -10.0, 30.0, 2.0))


def environment(height, width, *, rotation=0.0, supersample=4):
    """The procedural HDR environment, ``(height, width, 3)``, rotated in longitude by
    ``rotation`` texels, each texel the mean of ``supersample^2`` point samples (so a
    rotation is exact, not a resampling of the image)."""
    s = supersample
    v = (np.arange(height * s) + 0.5) / (height * s)
    u = (np.arange(width * s) + 0.5) / (width * s) - rotation / width
    lat = (v - 0.5) * math.pi
    lon = u * 2.0 * math.pi
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    sky = np.where(la > 0, 0.3 + 0.7 * np.sin(la), 0.08)[..., None] * np.array([0.5, 0.7, 1.0])
    stripes = ((np.floor(lo / (2 * math.pi) * STRIPES) % 2 == 0) & (la < 0.12) & (la > 0.0))
    img = sky + stripes[..., None] * np.array([3.0, 2.4, 1.2])
    d = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], -1)
    for lon_deg, lat_deg, radiance, radius_deg in LIGHTS:
        a, b = math.radians(lon_deg), math.radians(lat_deg)
        c = np.array([math.cos(b) * math.cos(a), math.cos(b) * math.sin(a), math.sin(b)])
        inside = d @ c > math.cos(math.radians(radius_deg))
        img = img + inside[..., None] * radiance
    img = img.reshape(height, s, width, s, 3).mean(axis=(1, 3))
    return img.astype(np.float32)


def rel_rms(a, ref, *, environment=False):
    """Relative RMS difference (solid-angle weighted for environments)."""
    d2 = (np.asarray(a, np.float64) - ref) ** 2
    r2 = np.asarray(ref, np.float64) ** 2
    if environment:
        w = gloss.row_weights(d2.shape[0])[:, None, None]
        return float(math.sqrt((d2 * w).sum() / max((r2 * w).sum(), 1e-300)))
    return float(math.sqrt(d2.mean() / max(r2.mean(), 1e-300)))


def view_directions(height, width):
    """The static camera's directions: a full equirectangular view of ``height`` rows."""
    return gloss.texel_directions(height, width)


def flicker(level, *, frames=8, size=(64, 128), view=(32, 64), spread=1.0):
    """Flicker of a blurry reflection that uses mip ``level`` (see the module
    docstring): ``{"box": ..., "gloss": ..., "box_err": ..., "gloss_err": ...}``, the
    flicker and the mean relative RMS error against the ideal frames."""
    return flicker_frames(level, frames=frames, size=size, view=view, spread=spread)[0]


def flicker_frames(level, *, frames=8, size=(64, 128), view=(32, 64), spread=1.0):
    """:func:`flicker`'s figures and the frames themselves: ``(figures, {"ideal": R,
    "box": M, "gloss": M})`` with arrays ``(frames, rows, columns, 3)``."""
    h, w = size
    dirs = view_directions(*view)
    u = (np.arange(view[1]) + 0.5) / view[1]
    v = (np.arange(view[0]) + 0.5) / view[0]
    uu, vv = np.meshgrid(u, v)
    sigma = gloss.level_sigma(level, spread)
    seen = {"box": [], "gloss": []}
    ideal = []
    for t in range(frames):
        env = environment(h, w, rotation=t * STEP, supersample=FLICKER_SUPERSAMPLE)
        ideal.append(gloss.blur_at(env, dirs, sigma))
        for name, d in (("box", 0.0), ("gloss", spread)):
            mips = gloss.gloss_mips(env, level + 1, spread=d, environment=True)
            seen[name].append(gloss.lookup(mips[level], uu, vv, environment=True))
    ideal = np.array(ideal)
    norm = math.sqrt(float(np.mean(ideal ** 2)))
    out = {}
    for name, frames_seen in seen.items():
        m = np.array(frames_seen, np.float64)
        extra = np.diff(m, axis=0) - np.diff(ideal, axis=0)
        out[name] = math.sqrt(float(np.mean(extra ** 2))) / norm
        out[f"{name}_err"] = float(np.mean([rel_rms(a, b) for a, b in zip(m, ideal,
                                                                          strict=True)]))
    return out, {"ideal": ideal, **{k: np.array(v) for k, v in seen.items()}}


def plot_flicker(path, *, level=4, frames=24):
    """Write a figure of the flicker test: the luminance of the view pixel where box
    mips jump most, frame by frame, for the ideal blur, box mips and gloss mips.
    Returns the path, or "" without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return ""

    figures, seen = flicker_frames(level, frames=frames)
    lum = {k: v @ np.array([0.2126, 0.7152, 0.0722]) for k, v in seen.items()}
    # The pixel whose ideal value changes most as the environment turns (an edge or a
    # light passing by): where flicker shows.
    moving = lum["ideal"].std(axis=0)
    r, c = np.unravel_index(int(np.argmax(moving)), moving.shape)
    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=110)
    t = np.arange(frames) * STEP
    for name, style in (("ideal", "k-"), ("box", "C3.-"), ("gloss", "C0.-")):
        label = name if name == "ideal" else (
            f"{name} mips (flicker {figures[name]:.3f})")
        ax.plot(t, lum[name][:, r, c], style, label=label)
    ax.set_xlabel("rotation of the environment (texels of level 0)")
    ax.set_ylabel("luminance of one reflected pixel")
    ax.set_title(f"Blurry reflection from mip level {level} while the environment turns")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def main(argv=None):
    """``python -m addon.dev.bench.gloss -o FOLDER``: write ``gloss_flicker.png`` there."""
    import argparse
    import os

    parser = argparse.ArgumentParser(prog="python -m addon.dev.bench.gloss",
                                     description=main.__doc__)
    parser.add_argument("-o", "--output", required=True, help="folder for the figure")
    args = parser.parse_args(argv)
    path = plot_flicker(os.path.join(args.output, "gloss_flicker.png"))
    print(path or "matplotlib is not installed: no figure")
    return 0 if path else 1


if __name__ == "__main__":
    import sys

    sys.exit(main())


def level_rows(image, *, environment, repeats):
    """Per-level rows: time of building each level from the one above and error
    against the reference, gloss and box."""
    h, w = image.shape[:2]
    kind = "environment" if environment else "flat"
    ref_time, ref = timed(lambda: gloss.reference(image, environment=environment), 1)
    own_box = gloss.reference(image, spread=0.0, environment=environment)
    mips = {"gloss": gloss.gloss_mips(image, environment=environment),
            "box": gloss.box_mips(image, environment=environment)}
    rows = []
    for n in range(1, len(ref)):
        lh, lw = ref[n].shape[:2]
        for name, d in (("gloss", 1.0), ("box", 0.0)):
            above = mips[name][n - 1]
            seconds, _ = timed(lambda a=above, d=d: gloss.next_level(
                a, spread=d, environment=environment), repeats, warmup=True)
            error = {"rel_rms": rel_rms(mips[name][n], ref[n], environment=environment)}
            if n == HEADLINE_LEVEL and environment:
                error["psnr_db"] = psnr(mips[name][n], ref[n])
            if name == "box":
                error["box_own_rel"] = rel_rms(mips[name][n], own_box[n],
                                               environment=environment)
            rows.append({
                "effect": f"gloss mips ({kind})", "path": f"{name}, level {n}",
                "seconds": seconds, "size": f"{lw}x{lh} from {w}x{h}", "error": error,
                "note": f"ideal blur sigma {gloss.level_sigma(n, d):.2f} px of level 0",
            })
    rows.append({"effect": f"gloss mips ({kind})", "path": "reference", "seconds": ref_time,
                 "size": f"{w}x{h}", "error": {},
                 "note": "every level as the ideal blur it stands for"
                 + (" (von Mises-Fisher on the sphere)" if environment else " (Gaussian)")})
    return rows


def run(quick=False):
    size = (32, 64) if quick else (64, 128)
    env = environment(*size)
    repeats = 3 if quick else 7
    rows = level_rows(env, environment=True, repeats=repeats)
    rows += level_rows(env, environment=False, repeats=repeats)
    big = environment(512, 1024, supersample=1) if not quick else env
    for name, d in (("gloss", 1.0), ("box", 0.0)):
        seconds, _ = timed(lambda d=d: gloss.gloss_mips(big, spread=d, environment=True),
                           repeats, warmup=True)
        rows.append({"effect": "gloss mips (environment)", "path": f"{name}, all levels",
                     "seconds": seconds, "size": f"{big.shape[1]}x{big.shape[0]}",
                     "error": {}, "note": "the whole chain down to 1x1"})
    for level in ((2,) if quick else (3, 4)):
        f = flicker(level, frames=4 if quick else 12)
        rows.append({
            "effect": "gloss mips flicker", "path": f"level {level}", "seconds": 0.0,
            "size": "64x128 env, 64x32 view",
            "error": {"box_flicker": f["box"], "gloss_flicker": f["gloss"],
                      "box_err": f["box_err"], "gloss_err": f["gloss_err"]},
            "note": f"environment rotating {STEP} texel per frame; frame-to-frame change "
                    "beyond the ideal blur's, relative RMS",
        })
    return rows
