"""Glare: the fast path (bright pass into a quarter-size buffer, three-level Kawase
glow, star streaks, one bilinear upsample and add) against the exact reference
(FFT convolution of the full-resolution bright pass with the ideal kernels), on the
benchmark scene of :mod:`addon.dev.bench.dof` (HDR highlights up to 20 on a textured
ground and sky).

Error is measured on the glare alone (what the effect adds): PSNR with the
reference's peak as the signal, and the largest absolute difference as a fraction
of that peak; ``psnr_tm_db`` is the composite's PSNR after the ``x / (1 + x)`` tone
map, as for depth of field. Each note also gives the fast path's mean CPU time
(process time summed over threads: numpy's BLAS may use both cores for the
luminance), which a machine shared with other work inflates less than the
wall-clock median in ``seconds``.
"""

import time

import numpy as np

from ...core import glare
from .dof import scene
from .measure import psnr as psnr_tone_mapped
from .measure import timed

#: Cases: (path, settings, note). The first is the headline case: glow + 4 streaks.
CASES = (
    ("fast", {}, "glow + 4 streaks at 0 deg (axis-aligned taps)"),
    ("fast, streaks at 30 deg", {"streak_angle": 30.0}, "glow + 4 streaks, bilinear taps"),
    ("fast, 8 streaks", {"streaks": 8, "streak_angle": 11.0, "color_shift": 1.0},
     "glow + 8 streaks, full colour shift"),
    ("fast, glow only", {"streaks": 0}, "three-level glow, no streaks"),
)


def errors(fast, ref, fast_comp, ref_comp):
    """Error metrics of a glare against its reference (see the module docstring)."""
    peak = float(ref.max()) or 1.0
    mse = float(np.mean((fast.astype(np.float64) - ref) ** 2))
    return {
        "psnr_db": 99.0 if mse <= 1e-20 else 10.0 * np.log10(peak * peak / mse),
        "max_rel": float(np.abs(fast - ref).max()) / peak,
        "psnr_tm_db": psnr_tone_mapped(fast_comp, ref_comp),
    }


def run(quick=False):
    h, w = (135, 240) if quick else (1080, 1920)
    image, _ = scene(h, w)
    size = f"{w}x{h}"
    repeats = 3 if quick else 9
    rows = []
    for path, settings, note in CASES:
        cpu = time.process_time()
        t_fast, fast_comp = timed(lambda s=settings: glare.apply(image, {}, **s), repeats)
        cpu = (time.process_time() - cpu) / repeats
        _, fast = glare.glare(image, composite=False, **settings)
        t_ref, (ref_comp, ref) = timed(lambda s=settings: glare.reference(image, **s), 1)
        rows.append({
            "effect": "glare", "path": path, "seconds": t_fast, "size": size,
            "error": errors(fast, ref, fast_comp, ref_comp),
            "note": f"{note}; CPU {cpu:.3f} s; reference {t_ref:.2f} s, "
            f"{t_ref / t_fast:.0f}x faster",
        })
        if path == "fast":
            rows.append({
                "effect": "glare", "path": "reference", "seconds": t_ref, "size": size,
                "error": {}, "note": "FFT convolution with the ideal glow and a^x line kernels",
            })
    return rows
