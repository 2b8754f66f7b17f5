"""Timing and error measures shared by the benchmark modules."""

import statistics
import time

import numpy as np


def timed(fn, repeats, *, warmup=False):
    """``(median seconds, last result)`` of ``repeats`` calls of ``fn``; with
    ``warmup`` one untimed call first (first-touch page faults, caches)."""
    if warmup:
        fn()
    times, out = [], None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def median_seconds(fn, repeats):
    """Median wall time of ``repeats`` calls of ``fn`` after one warm-up call."""
    return timed(fn, repeats, warmup=True)[0]


def tone_map(image):
    """``x / (1 + x)`` of the non-negative part: maps [0, inf) into [0, 1)."""
    x = np.maximum(np.asarray(image, np.float32), 0.0)
    return x / (1.0 + x)


def psnr(a, b):
    """PSNR in dB of two images after :func:`tone_map` (peak 1); 99 when equal."""
    mse = float(np.mean((tone_map(a).astype(np.float64) - tone_map(b)) ** 2))
    return 99.0 if mse <= 1e-10 else 10.0 * np.log10(1.0 / mse)


def max_abs(a, b):
    """Largest absolute difference after :func:`tone_map`."""
    return float(np.abs(tone_map(a) - tone_map(b)).max())


def save_figure(fig, path):
    """Write the matplotlib figure ``fig`` to the PNG ``path`` whole (a temporary name,
    then a rename) and close it, even when writing fails; returns ``path``."""
    import matplotlib.pyplot as plt

    from ...util.atomic import atomic_path

    try:
        fig.tight_layout()
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)
    return path
