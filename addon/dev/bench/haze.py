"""Heat haze: the float32 fast path against the float64 recipe (:mod:`addon.core.haze`)
on the benchmark scene of :mod:`addon.dev.bench.dof`, hazed everywhere."""

import numpy as np

from ...core import haze
from .dof import scene
from .measure import psnr, timed

SETTINGS = dict(amount=1.0, offset=0.004, scale=0.03, speed=0.05, time=12.0, blur=1.0)


def run(quick=False):
    h, w = (135, 240) if quick else (1080, 1920)
    image, _ = scene(h, w)
    t_fast, fast = timed(lambda: haze.heat_haze(image, **SETTINGS), 3 if quick else 7,
                         warmup=True)
    t_ref, ref = timed(lambda: haze.reference(image, **SETTINGS), 1)
    err = {"psnr_db": psnr(fast, ref),
           "max_abs": float(np.abs(fast.astype(np.float64) - ref).max())}
    size = f"{w}x{h}"
    return [
        {"effect": "heat haze", "path": "fast", "seconds": t_fast, "size": size, "error": err,
         "note": "blur 1 Soften pass, 3+3 sine waves, bilinear gather, float32"},
        {"effect": "heat haze", "path": "reference", "seconds": t_ref, "size": size,
         "error": {}, "note": "the same recipe in float64"},
    ]
