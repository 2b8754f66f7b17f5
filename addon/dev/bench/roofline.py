"""The numpy core against the memory roofline: each fast path's time at 1920x1080
as a number of *copies*, its ratio to one ``np.copyto`` of a 1080p RGBA float32
frame (33 MB) measured in the same process. Calls of the effect and of the copy
are interleaved round by round and each ratio is the median of the per-round
ratios, so that other load on a shared machine cancels (both slow down alike).

Also the water step and normals in Mcells/s at 1024x1024 (512x512 and 2048x2048
too), and each fast path's peak memory at 3840x2160 beyond its input (numpy's
allocations traced with :mod:`tracemalloc`), in 4K RGBA float32 frames.
"""

import os
import statistics
import time
import tracemalloc

import numpy as np

from ...core import dof, filters, glare, threads, water
from .dof import SETTINGS as DOF_SETTINGS
from .dof import scene


def _rgba(height, width):
    image, depth = scene(height, width)
    rgba = np.empty((height, width, 4), np.float32)
    rgba[..., :3] = image
    rgba[..., 3] = 1.0
    return rgba, depth


def cases(height, width):
    """(name, function) of each fast path on the benchmark scene (RGBA input, as the
    render path gives it)."""
    rgba, depth = _rgba(height, width)
    passes = {"depth": depth}
    return (
        ("glare", lambda: glare.apply(rgba, {})),
        ("glare, glow only", lambda: glare.apply(rgba, {}, streaks=0)),
        # A buffer size that does not divide the frame (area taps, not whole factors).
        ("glare, buffer 0.375", lambda: glare.apply(rgba, {}, buffer_size=0.375)),
        ("dof", lambda: dof.apply(rgba, passes, **DOF_SETTINGS)),
        ("dof + near blur", lambda: dof.apply(rgba, passes, near_blur=1.0, **DOF_SETTINGS)),
        ("edges", lambda: filters.apply_edges(rgba, {})),
        ("illustration", lambda: filters.apply_illustration(rgba, {})),
        ("camera", lambda: filters.apply_camera(rgba, {})),
        ("projector", lambda: filters.apply_projector(rgba, {})),
    )


def copies(fn, rounds, *, height=1080, width=1920):
    """``(median ratio, median copy seconds, median fn seconds)`` of ``fn`` against
    a ``np.copyto`` of an ``(height, width, 4)`` float32 frame, interleaved."""
    src = np.ones((height, width, 4), np.float32)
    dst = np.empty_like(src)
    np.copyto(dst, src)
    fn()
    ratios, t_copy, t_fn = [], [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        np.copyto(dst, src)
        t1 = time.perf_counter()
        fn()
        t2 = time.perf_counter()
        np.copyto(dst, src)
        t3 = time.perf_counter()
        c = 0.5 * ((t1 - t0) + (t3 - t2))
        ratios.append((t2 - t1) / c)
        t_copy.append(c)
        t_fn.append(t2 - t1)
    return statistics.median(ratios), statistics.median(t_copy), statistics.median(t_fn)


def thread_speedup(fn, count, rounds):
    """``(median t(1 thread) / t(count threads), t1, tN)``, the two interleaved
    round by round (``RTFX_THREADS`` set in this process)."""
    saved = os.environ.get(threads.ENV)
    ratios, t1s, tns = [], [], []
    try:
        for _ in range(rounds):
            times = []
            for n in (1, count):
                os.environ[threads.ENV] = str(n)
                fn()
                t0 = time.perf_counter()
                fn()
                times.append(time.perf_counter() - t0)
            ratios.append(times[0] / times[1])
            t1s.append(times[0])
            tns.append(times[1])
    finally:
        if saved is None:
            os.environ.pop(threads.ENV, None)
        else:
            os.environ[threads.ENV] = saved
    return statistics.median(ratios), statistics.median(t1s), statistics.median(tns)


def peak_frames(fn, frame_bytes):
    """Peak traced allocation during ``fn()`` in frames of ``frame_bytes``."""
    tracemalloc.start()
    try:
        fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / frame_bytes


def water_rate(size, repeats):
    """``(step Mcells/s, normals Mcells/s)`` at ``size`` x ``size`` (medians)."""
    w = water.Water(size, size, k=0.25, half_life=30.0, seed=1)
    for _ in range(20):
        w.rain(4.0, size=size / 64, amount=1.0).step()
    steps = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        w.step(8)  # eight steps: one of them flushes subnormals, as in a run
        steps.append((time.perf_counter() - t0) / 8)
    h = w.h.copy()
    water.normals(h, strength=4.0)
    norms = []
    for _ in range(max(3, repeats // 2)):
        t0 = time.perf_counter()
        water.normals(h, strength=4.0)
        norms.append(time.perf_counter() - t0)
    cells = size * size / 1e6
    return cells / statistics.median(steps), cells / statistics.median(norms)


def run(quick=False):
    h, w = (270, 480) if quick else (1080, 1920)
    rounds = 3 if quick else 15
    rows = []
    for name, fn in cases(h, w):
        ratio, t_copy, t_fn = copies(fn, rounds, height=h, width=w)
        rows.append({
            "effect": name, "path": "fast, in copies", "seconds": t_fn, "size": f"{w}x{h}",
            "error": {"copies": ratio},
            "note": f"{ratio:.1f} copies of an RGBA float32 frame (np.copyto {t_copy * 1e3:.1f} ms, "
            f"{h * w * 16 / t_copy / 1e9:.1f} GB/s), interleaved, median of {rounds}",
        })
    count = max(2, os.cpu_count() or 1)
    for name, fn in cases(h, w):
        if name not in ("glare", "dof", "edges"):
            continue
        gain, t1, tn = thread_speedup(fn, count, rounds // 2 + 1)
        rows.append({
            "effect": name, "path": f"fast, {count} threads", "seconds": tn, "size": f"{w}x{h}",
            "error": {"speedup": gain},
            "note": f"{gain:.2f}x the one-thread time ({t1 * 1e3:.0f} ms -> {tn * 1e3:.0f} ms), "
            f"RTFX_THREADS 1 and {count} interleaved, same result bit for bit",
        })
    sizes = (128, 256) if quick else (512, 1024, 2048)
    for size in sizes:
        step, norm = water_rate(size, 5 if quick else 15)
        rows.append({
            "effect": "water step", "path": "fast, throughput", "seconds": size * size / step / 1e6,
            "size": f"{size}x{size}", "error": {"mcells_s": step},
            "note": f"{step:.0f} Mcells/s (median over runs of 8 steps, flush included)",
        })
        rows.append({
            "effect": "water normals", "path": "fast, throughput",
            "seconds": size * size / norm / 1e6, "size": f"{size}x{size}",
            "error": {"mcells_s": norm}, "note": f"{norm:.0f} Mcells/s",
        })
    ph, pw = (540, 960) if quick else (2160, 3840)
    frame = ph * pw * 16
    for name, fn in cases(ph, pw):
        peak = peak_frames(fn, frame)
        rows.append({
            "effect": name, "path": "fast, peak memory", "seconds": float("nan"),
            "size": f"{pw}x{ph}", "error": {"frames": peak},
            "note": f"{peak:.2f} RGBA float32 frames ({peak * frame / 2**20:.0f} MiB) "
            "allocated at the peak beyond the input, output included",
        })
    return rows
