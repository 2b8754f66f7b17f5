"""Water heightfield: step and normal-map throughput in Mcells/s at 512x512 and
1024x1024, and the simulation's error against its exact reference, the analytic
dispersion relation (a single Fourier mode's amplitude over many steps)."""

import time

import numpy as np

from ...core import water
from .measure import median_seconds


def _rained(size, steps=20):
    w = water.Water(size, size, k=0.25, half_life=30.0, seed=1)
    for _ in range(steps):
        w.rain(4.0, size=size / 64, amount=1.0).step()
    return w


def _reference_step(w):
    """One step with np.roll neighbours (the obviously-right form)."""
    scale = np.float32((2.0 - 4.0 * w.k) / w.k)
    t = water._neighbour_sum_reference(w.h, w.edge, scale)
    new = t * np.float32(w.damping * w.k) - w.h_prev * np.float32(w.damping)
    w.h_prev, w.h = w.h, new


def _mode_error(size, steps, k=0.25, half_life=30.0):
    """Error of a simulated standing mode against the dispersion relation: the max
    amplitude difference over ``steps`` steps, and the relative errors of the
    frequency and decay per step measured from the simulated amplitudes (a
    least-squares fit of A[n+1] = p A[n] + q A[n-1], whose roots give them)."""
    kx, ky = 2 * np.pi * 5 / size, 2 * np.pi * 3 / size
    omega, decay = water.dispersion(k, half_life, kx, ky)
    yy, xx = np.mgrid[0:size, 0:size]
    pattern = np.cos(kx * xx + ky * yy).astype(np.float32)
    w = water.Water(size, size, k=k, half_life=half_life)
    w.h = pattern
    w.h_prev = pattern * np.float32(np.cos(omega) / decay)
    norm = float(np.sum(pattern * pattern))
    amps = [1.0]
    for _ in range(steps):
        w.step()
        amps.append(float(np.sum(w.h * pattern)) / norm)
    amps = np.array(amps)
    n = np.arange(steps + 1)
    err = float(np.abs(amps - decay**n * np.cos(omega * n)).max())
    (p, q), *_ = np.linalg.lstsq(np.stack([amps[1:-1], amps[:-2]], 1), amps[2:], rcond=None)
    decay_fit = np.sqrt(-q)
    omega_fit = np.arccos(p / (2 * decay_fit))
    return err, abs(omega_fit / omega - 1), abs(decay_fit / decay - 1)


def run(quick=False):
    sizes = (64, 128) if quick else (512, 1024)
    repeats = 5 if quick else 30
    rows = []
    for size in sizes:
        w = _rained(size)
        cells = size * size
        label = f"{size}x{size}"
        t_step = median_seconds(lambda w=w: w.step(), repeats)
        rows.append(
            {
                "effect": "water step",
                "path": "fast",
                "seconds": t_step,
                "size": label,
                "error": {},
                "note": f"{cells / t_step / 1e6:.0f} Mcells/s; k 0.25, half-life 30, wrap",
            }
        )
        h = w.h.copy()
        t_norm = median_seconds(lambda h=h: water.normals(h, strength=4.0), max(3, repeats // 5))
        rows.append(
            {
                "effect": "water normals",
                "path": "fast",
                "seconds": t_norm,
                "size": label,
                "error": {},
                "note": f"{cells / t_norm / 1e6:.0f} Mcells/s; central differences, wrap",
            }
        )
    size = sizes[-1]
    label = f"{size}x{size}"
    fast, ref = _rained(size), _rained(size)
    t_ref = median_seconds(lambda: _reference_step(ref), max(3, repeats // 5))
    fast.h, fast.h_prev = ref.h, ref.h_prev
    for _ in range(5):
        fast.step()
        _reference_step(ref)
    diff = float(np.abs(fast.h - ref.h).max())
    rows.append(
        {
            "effect": "water step",
            "path": "reference",
            "seconds": t_ref,
            "size": label,
            "error": {"max_abs": diff},
            "note": "np.roll neighbours; same sums as the fast path, which also flushes |h| < 1e-20",
        }
    )
    n = water.normals(fast.h, strength=4.0)
    t_mips = median_seconds(lambda: water.normal_mips(n), 3)
    rows.append(
        {
            "effect": "water normal mips",
            "path": "fast",
            "seconds": t_mips,
            "size": label,
            "error": {},
            "note": "area average + renormalise per level, down to 1x1",
        }
    )
    mode_size, steps = (32, 100) if quick else (256, 300)
    t0 = time.perf_counter()
    err, omega_err, decay_err = _mode_error(mode_size, steps)
    rows.append(
        {
            "effect": "water dispersion",
            "path": "fast vs analytic",
            "seconds": (time.perf_counter() - t0) / steps,
            "size": f"{mode_size}x{mode_size}",
            "error": {"max_abs": err, "omega_rel": omega_err, "decay_rel": decay_err},
            "note": f"standing mode (5, 3) of unit amplitude, {steps} steps; seconds per step",
        }
    )
    return rows
