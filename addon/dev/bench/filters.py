"""Image filters at 1920x1080 (edges, illustration, camera, projector, and the
luminance Sobel the talk argues against), plus the Fresnel error table: the talk's
``(1 - N.E)^4 s + b`` and Schlick against exact dielectric Fresnel for water and
glass, each evaluated per pixel over a frame of N.E values.

The filters are exact as specified (there is no slower reference to measure them
against): their rows report time only, and the edge rows say in their note how
much of an equal-luminance green/magenta boundary each detector sees.
"""

import numpy as np

from ...core import filters, fresnel
from .measure import median_seconds


def scene(height, width):
    """A frame-relative test picture: colour bands (including an equal-luminance
    green/magenta pair), a soft gradient, discs and fine stripes."""
    y = (np.arange(height, dtype=np.float32) + 0.5) / height
    x = (np.arange(width, dtype=np.float32) + 0.5) / width
    yy, xx = np.meshgrid(y, x, indexing="ij")
    img = np.empty((height, width, 4), np.float32)
    img[..., 0] = 0.2 + 0.6 * xx
    img[..., 1] = 0.3 + 0.4 * yy
    img[..., 2] = 0.5 + 0.3 * np.sin(12 * xx)
    img[..., 3] = 1.0
    band = (yy > 0.4) & (yy < 0.6)
    img[band & (xx < 0.5), :3] = filters_green()
    img[band & (xx >= 0.5), :3] = (1.0, 0.0, 1.0)
    disc = np.hypot((xx * 8) % 1 - 0.5, (yy * 4.5) % 1 - 0.5) < 0.3
    img[disc & ~band, :3] = (0.05, 0.05, 0.6)
    stripes = (yy > 0.8) & (np.sin(2 * np.pi * 60 * xx) > 0)
    img[stripes, :3] = 0.9
    return img


def filters_green():
    """Green of the same Rec. 709 luminance as magenta (1, 0, 1)."""
    return (0.0, (0.2126 + 0.0722) / 0.7152, 0.0)


def _boundary_response(width):
    """Peak edge value e of the colour detector and of the luminance Sobel on a
    green/magenta step, each relative to its black/white step."""
    thickness = 2.0 / width
    out = {}
    for name, fn in (
        ("colour_edge", lambda im: filters.edge_strength(im, thickness=thickness)),
        ("luminance_sobel", filters.luminance_sobel),
    ):
        gm = np.zeros((4, width, 3), np.float32)
        gm[:, : width // 2] = filters_green()
        gm[:, width // 2 :] = (1.0, 0.0, 1.0)
        bw = np.zeros((4, width, 3), np.float32)
        bw[:, width // 2 :] = 1.0
        out[name] = float(fn(gm).max() / fn(bw).max())
    return out


def run(quick=False):
    h, w = (135, 240) if quick else (1080, 1920)
    size = f"{w}x{h}"
    repeats = 3 if quick else 7
    image = scene(h, w)
    seen = _boundary_response(w)
    rows = []
    for name, fn in (
        ("edges", filters.apply_edges),
        ("illustration", filters.apply_illustration),
        ("camera", filters.apply_camera),
        ("projector", filters.apply_projector),
    ):
        effect = next(e for e in filters.EFFECTS if e.name == name)
        t = median_seconds(lambda fn=fn: fn(image, {}), repeats)
        note = "defaults: " + ", ".join(f"{k} {v:g}" for k, v in effect.defaults().items())
        if name == "edges":
            note += (
                f"; an equal-luminance green/magenta step gives {seen['colour_edge']:.0%} "
                "of a black/white one"
            )
        rows.append(
            {
                "effect": name,
                "path": "fast",
                "seconds": t,
                "size": size,
                "error": {},
                "note": note,
            }
        )
    t = median_seconds(lambda: filters.luminance_sobel(image), repeats)
    rows.append(
        {
            "effect": "edges",
            "path": "luminance Sobel (for comparison)",
            "seconds": t,
            "size": size,
            "error": {},
            "note": "grey-scale 3x3 Sobel: an equal-luminance green/magenta step gives "
            f"{seen['luminance_sobel']:.0%} of a black/white one",
        }
    )
    rows.extend(_fresnel_rows(h, w, repeats))
    return rows


def _fresnel_rows(h, w, repeats):
    size = f"{w}x{h}"
    cos = np.linspace(0.0, 1.0, h * w).reshape(h, w)
    rows = []
    for ior in (1.33, 1.5):
        table = fresnel.errors(ior)
        f0 = fresnel.normal_reflectance(ior)
        s_fit, b_fit, _ = fresnel.fit(ior)
        s_f0, _, _ = fresnel.fit(ior, keep_f0=True)
        curves = {
            "kawase fit": lambda s=s_fit, b=b_fit: fresnel.kawase(cos, s=s, b=b),
            "kawase fit b=F0": lambda s=s_f0, b=f0: fresnel.kawase(cos, s=s, b=b),
            "kawase F0": lambda f0=f0: fresnel.kawase(cos, s=1.0 - f0, b=f0),
            "schlick": lambda ior=ior: fresnel.schlick(cos, ior=ior),
            "exact": lambda ior=ior: fresnel.exact(cos, ior=ior),
        }
        for method, fn in curves.items():
            t = median_seconds(fn, repeats)
            if method == "exact":
                error, note = {}, "unpolarised dielectric Fresnel (the reference)"
            else:
                row = table[method]
                error = {"max_abs": row["max_abs"], "mean_abs": row["mean_abs"]}
                note = f"worst at {row['worst_angle_deg']:.1f} deg"
                if method.startswith("kawase"):
                    note += f"; s {row['s']:.4f}, b {row['b']:.4f}"
            rows.append(
                {
                    "effect": f"fresnel n={ior:g}",
                    "path": method,
                    "seconds": t,
                    "size": size,
                    "error": error,
                    "note": note + "; float64 per pixel",
                }
            )
    return rows
