"""Depth of field: the fast path (blend of Kawase blur levels) against the exact
disc scatter, on a synthetic scene with a depth ramp, an in-focus foreground, HDR
highlights and Blender's 1e10 background.

Error is PSNR after the ``x / (1 + x)`` tone map (HDR highlights would otherwise
dominate) and the largest absolute difference of tone-mapped values.
"""

import time

import numpy as np

from ...core import dof
from .measure import max_abs, psnr, timed

#: Camera of the benchmark scene: a fast lens focused at 5 m, blur capped at 1/60 of
#: the frame width (32 px radius at 1920 wide).
SETTINGS = {
    "focal_length": 50.0,
    "sensor_width": 36.0,
    "f_stop": 1.0,
    "focus_distance": 5.0,
    "max_blur": 1.0 / 60.0,
}


def scene(height, width):
    """``(image, depth)`` of the synthetic scene, defined in frame-relative coordinates so
    that every resolution renders the same picture: a ground plane whose depth runs from
    1.5 m (bottom) to 60 m (horizon), sky at Blender's 1e10 above it, a pattern of stripes
    and dots with HDR highlights (up to 20), and an in-focus board at 5 m."""
    y = (np.arange(height, dtype=np.float32) + 0.5) / max(height, 1)
    x = (np.arange(width, dtype=np.float32) + 0.5) / max(width, 1)
    yy, xx = np.meshgrid(y, x, indexing="ij")
    horizon = 0.3
    below = np.clip((yy - horizon) / (1.0 - horizon), 1e-6, 1.0)
    depth = np.where(yy > horizon, np.minimum(1.5 / below, 60.0), 1e10).astype(np.float32)
    board = (np.abs(xx - 0.3) < 0.08) & (np.abs(yy - 0.55) < 0.2)
    depth[board] = 5.0
    stripes = 0.5 + 0.5 * np.sin(2 * np.pi * (xx * 24.0 + yy * 7.0))
    checks = ((np.floor(xx * 40.0) + np.floor(yy * 40.0 * height / max(width, 1))) % 2)
    base = np.stack([0.2 + 0.6 * stripes, 0.1 + 0.5 * checks, 0.3 + 0.3 * (1 - stripes)], -1)
    sky = np.stack([0.3 + 0.4 * yy, 0.5 + 0.3 * yy, 0.9 + 0 * yy], -1)
    image = np.where((yy > horizon)[..., None], base, sky).astype(np.float32)
    dots = (np.hypot((xx * 12.0) % 1.0 - 0.5, (yy * 12.0 * height / max(width, 1)) % 1.0 - 0.5)
            < 0.08)
    image[dots] = np.float32([20.0, 16.0, 10.0])
    image[board] = np.where(checks[board, None] > 0, 0.9, 0.05).astype(np.float32)
    return image, depth


def run(quick=False):
    h, w = (135, 240) if quick else (1080, 1920)
    image, depth = scene(h, w)
    passes = {"depth": depth}
    size = f"{w}x{h}"
    t_fast, fast = timed(lambda: dof.apply(image, passes, **SETTINGS), 3 if quick else 7)
    t_ref, ref = timed(lambda: dof.reference(image, passes, **SETTINGS), 1)
    t_near, _ = timed(lambda: dof.apply(image, passes, near_blur=1.0, **SETTINGS), 3)
    limit = SETTINGS["max_blur"] * w
    levels = dof.levels_needed(limit)
    err = {"psnr_db": psnr(fast, ref), "max_abs": max_abs(fast, ref)}
    none = {"psnr_db": psnr(image, ref), "max_abs": max_abs(image, ref)}
    camera = f"50 mm f/1 focus 5 m, max blur {limit:.0f} px radius"
    lens = dict(focal_length_mm=50.0, sensor_width_mm=36.0, image_width=w, image_height=h,
                f_stop=SETTINGS["f_stop"], focus_distance_m=SETTINGS["focus_distance"])
    tables = []
    for kind, label in (("w", "w-linear (the talk's)"), ("z", "z-linear (1/z)")):
        t0 = time.perf_counter()
        e = dof.table_error(kind, near_m=0.5, far_m=1000.0, **lens)
        tables.append({"effect": "dof", "path": f"256-entry table, {label}",
                       "seconds": time.perf_counter() - t0, "size": size,
                       "error": {"max_px": e["max_px"], "far_max_px": e["far_max_px"]},
                       "note": "CoC diameter error against the exact thin lens, 0.5-1000 m"})
    return [
        {"effect": "dof", "path": "fast", "seconds": t_fast, "size": size, "error": err,
         "note": f"{levels} levels; {camera}; {t_ref / t_fast:.0f}x faster than reference"},
        {"effect": "dof", "path": "fast + near blur", "seconds": t_near, "size": size,
         "error": {}, "note": "near-field spread on (beyond the talk)"},
        {"effect": "dof", "path": "reference", "seconds": t_ref, "size": size, "error": {},
         "note": "disc scatter-as-gather of the exact CoC"},
        {"effect": "dof", "path": "none (sharp frame)", "seconds": 0.0, "size": size,
         "error": none, "note": "doing nothing, for scale"},
        *tables,
    ]
