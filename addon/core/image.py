"""Image utilities shared by every effect: validation, sanitising, resampling and
the 4-tap jittered ("Kawase") pass.

Images are ``(H, W, C)`` float32 arrays of linear, scene-referred values (C is 1, 3
or 4); single-channel passes such as depth may also be ``(H, W)``. Nothing here
modifies its input.
"""

import functools
import math
import threading

import numpy as np

from .threads import run_bands, temporary

#: Largest magnitude kept by :func:`sanitize`: the largest finite half float, which is
#: what an OpenEXR half channel can hold. One +Inf pixel becomes this instead of
#: spreading Inf (and then NaN) through a whole blur.
CEILING = 65504.0

#: Rec. 709 / sRGB luminance weights for linear RGB.
LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)


_constants = {}
_constants_lock = threading.Lock()


def constant(shape, value):
    """A read-only float32 array of ``shape`` filled with ``value`` (a view of one
    kept buffer per value, grown to the largest shape asked for).

    numpy's maximum and minimum against a scalar run a loop 3-8x slower than
    against an array of the same shape, so clamps on large arrays use these."""
    size = math.prod(shape)
    key = float(value)
    with _constants_lock:
        flat = _constants.get(key)
        if flat is None or flat.size < size:
            flat = np.full(max(size, 1), key, np.float32)
            flat.flags.writeable = False
            _constants[key] = flat
    return flat[:size].reshape(shape)


def clamp(x, lo, hi, out=None):
    """``min(max(x, lo), hi)`` into ``out`` (a new float32 array when None), with
    the bounds as :func:`constant` arrays (fast loops); NaN stays NaN."""
    shape = np.shape(x)
    out = np.maximum(x, constant(shape, lo), out=np.empty(shape, np.float32) if out is None else out)
    return np.minimum(out, constant(shape, hi), out=out)


def check_image(image, name="image", *, channels=(1, 3, 4), allow_2d=False):
    """Return ``image`` as a float32 array, or raise ValueError naming ``name``.

    Empty images (a zero dimension) are allowed: every effect maps them to an empty
    result of the same shape.
    """
    arr = np.asarray(image)
    if arr.dtype.kind not in "fiub":
        raise ValueError(f"{name}: expected a numeric array, got dtype {arr.dtype}")
    if arr.ndim == 2 and allow_2d:
        return arr.astype(np.float32, copy=False)
    if arr.ndim != 3 or arr.shape[2] not in channels:
        want = " or ".join(str(c) for c in channels)
        extra = " or (H, W)" if allow_2d else ""
        raise ValueError(
            f"{name}: expected shape (H, W, C) with C = {want}{extra}, got {arr.shape}"
        )
    return arr.astype(np.float32, copy=False)


def sanitize(image, *, ceiling=CEILING):
    """Return a float32 copy with NaN and -Inf set to 0 and values clamped to
    ``[-ceiling, ceiling]`` (so +Inf and 1e30 become ``ceiling``).

    ceiling: positive float, default :data:`CEILING` (65504, the half-float maximum).
    """
    if not ceiling > 0 or not np.isfinite(ceiling):
        raise ValueError(f"ceiling: must be a positive finite number, got {ceiling!r}")
    arr = np.array(image, dtype=np.float32, copy=True)
    arr[np.isnan(arr) | np.isneginf(arr)] = 0.0
    np.clip(arr, -ceiling, ceiling, out=arr)
    return arr


def luminance(image):
    """Rec. 709 luminance of the RGB channels of an ``(H, W, C>=3)`` image, ``(H, W)``."""
    arr = np.asarray(image, dtype=np.float32)
    return arr[..., 0] * LUMA[0] + arr[..., 1] * LUMA[1] + arr[..., 2] * LUMA[2]


def check_size(height, width, name="size"):
    """Validate an output size in pixels (both at least 1)."""
    for label, value in (("height", height), ("width", width)):
        if int(value) != value or value < 1:
            raise ValueError(f"{name}: {label} must be a whole number >= 1, got {value!r}")
    return int(height), int(width)


def _area_matrix(n_in, n_out):
    """(n_out, n_in) weights of an exact box resample: output pixel i averages the
    input interval [i * n_in / n_out, (i + 1) * n_in / n_out)."""
    edges = np.arange(n_out + 1, dtype=np.float64) * (n_in / n_out)
    lo, hi = edges[:-1, None], edges[1:, None]
    left = np.arange(n_in, dtype=np.float64)[None, :]
    overlap = np.clip(np.minimum(hi, left + 1) - np.maximum(lo, left), 0.0, None)
    return (overlap / (hi - lo)).astype(np.float32)


@functools.lru_cache(maxsize=32)
def area_taps(n_in, n_out):
    """The exact box resample of an axis of ``n_in`` texels to ``n_out`` as a few
    taps per output: ``(start, weights)`` with output i equal to
    ``sum_k weights[k, i] * x[start[i] + k]`` (the weights of
    :func:`area_downsample`, overlap over interval, float32 ``(K, n_out)``, K the
    most texels one output overlaps); a tap past the end has weight 0 (clamp its
    index). Kept for the sizes last used (read-only arrays)."""
    edges = np.arange(n_out + 1, dtype=np.float64) * (n_in / n_out)
    lo, hi = edges[:-1], edges[1:]
    start = np.minimum(np.floor(lo).astype(np.intp), n_in - 1)
    cols = start[None, :] + np.arange(int(np.ceil(n_in / n_out)) + 1)[:, None]
    overlap = np.clip(np.minimum(hi, cols + 1) - np.maximum(lo, cols), 0.0, None)
    weights = (overlap / (hi - lo)).astype(np.float32)
    weights[cols >= n_in] = 0.0
    weights = weights[: int(np.flatnonzero(weights.any(axis=1)).max()) + 1]
    for arr in (start, weights):
        arr.flags.writeable = False
    return start, weights


def _area_axis(arr, n_out, axis):
    n_in = arr.shape[axis]
    if n_out == n_in:
        return arr
    if n_in % n_out == 0:
        f = n_in // n_out
        shape = arr.shape[:axis] + (n_out, f) + arr.shape[axis + 1 :]
        return arr.reshape(shape).mean(axis=axis + 1, dtype=np.float32)
    m = _area_matrix(n_in, n_out)
    moved = np.moveaxis(arr, axis, 0)
    out = np.tensordot(m, moved, axes=(1, 0))
    return np.moveaxis(out, 0, axis).astype(np.float32, copy=False)


def area_downsample(image, height, width):
    """Exact box (area-average) resample of ``image`` to ``(height, width)``.

    Any ratio works (not only whole factors); each output pixel is the mean of the
    input area it covers, so the image's mean value is preserved exactly. Use it to
    shrink; growing with it gives nearest-neighbour blocks (use :func:`bilinear_upsample`).
    """
    arr = check_image(image, allow_2d=True)
    height, width = check_size(height, width)
    if arr.size == 0:
        return np.zeros((height, width) + arr.shape[2:], np.float32)
    return _area_axis(_area_axis(arr, height, 0), width, 1)


def bilinear_taps(n_in, n_out):
    """The two input indices and the weight of the second, ``(i0, i1, frac)``, of each
    of ``n_out`` bilinear samples of an axis of ``n_in`` texels. Pixel centres line up
    as on a GPU: output centre i maps to input position (i + 0.5) * n_in / n_out - 0.5,
    clamped to the edge texels."""
    pos = (np.arange(n_out, dtype=np.float64) + 0.5) * (n_in / n_out) - 0.5
    pos = np.clip(pos, 0.0, n_in - 1)
    i0 = np.floor(pos).astype(np.intp)
    return i0, np.minimum(i0 + 1, n_in - 1), pos - i0


def sample_bilinear(image, x, y, *, wrap_x=False):
    """``image`` (``(H, W, C)``) looked up at fractional texel positions ``x`` (columns)
    and ``y`` (rows), arrays that broadcast to one shape, where texel ``(i, j)``'s centre
    is at ``x = j``, ``y = i``: bilinear weights in the dtype of the positions, positions
    clamped to the edge texels' centres (``x`` wrapped around the width instead with
    ``wrap_x``, as for an equirectangular environment's longitude). Returns
    ``broadcast shape + (C,)``."""
    h, w, c = image.shape
    x, y = np.broadcast_arrays(np.asarray(x), np.asarray(y))
    y = np.clip(y, 0.0, h - 1)
    y0 = np.floor(y).astype(np.intp)
    y1 = np.minimum(y0 + 1, h - 1)
    if wrap_x:
        x_floor = np.floor(x)
        fx = (x - x_floor)[..., None]
        x0 = x_floor.astype(np.intp) % w
        x1 = (x0 + 1) % w
    else:
        x = np.clip(x, 0.0, w - 1)
        x0 = np.floor(x).astype(np.intp)
        x1 = np.minimum(x0 + 1, w - 1)
        fx = (x - x0)[..., None]
    fy = (y - y0)[..., None]
    flat = image.reshape(-1, c)

    def at(row, col):
        return np.take(flat, row * w + col, axis=0)

    bottom = at(y0, x0) * (1 - fx) + at(y0, x1) * fx
    top = at(y1, x0) * (1 - fx) + at(y1, x1) * fx
    return bottom * (1 - fy) + top * fy


def bilinear_axis(arr, n_out, axis):
    """Bilinear resample of ``arr`` (any shape) along one ``axis`` to ``n_out``
    texels, pixel centres and clamping as :func:`bilinear_taps`:
    ``a + (b - a) * frac`` of the two nearest texels."""
    n_in = arr.shape[axis]
    if n_out == n_in:
        return arr
    i0, i1, frac = bilinear_taps(n_in, n_out)
    frac = frac.astype(np.float32)
    shape = [1] * arr.ndim
    shape[axis] = n_out
    frac = frac.reshape(shape)
    inner = arr.shape[axis + 1 :]
    if 1 < int(np.prod(inner)) <= 16:
        # A weight broadcast over a short inner axis (the channels) runs numpy's
        # slowest loops: the same weights as a whole array.
        frac = np.ascontiguousarray(np.broadcast_to(frac, frac.shape[: axis + 1] + inner))
    a = np.take(arr, i0, axis=axis)
    b = np.take(arr, i1, axis=axis)
    return a + (b - a) * frac


def bilinear_upsample(image, height, width):
    """Bilinear resample of ``image`` to ``(height, width)`` with GPU-style pixel
    centres and clamp-to-edge addressing (the way a texture unit magnifies a small
    glare or blur buffer)."""
    arr = check_image(image, allow_2d=True)
    height, width = check_size(height, width)
    if arr.size == 0:
        return np.zeros((height, width) + arr.shape[2:], np.float32)
    # Width first while there are few rows, then whole rows are gathered (fast).
    return bilinear_axis(bilinear_axis(arr, width, 1), height, 0)


def pixel_view(arr):
    """``arr`` (C-contiguous, ``(H, W)`` or ``(H, W, C)``) viewed as ``(H, W)`` whole
    pixels: interleaving columns then moves 4 C bytes at a time instead of running
    numpy's loops over an inner axis of C."""
    if arr.ndim == 2:
        return arr
    size = arr.itemsize * arr.shape[2]
    # 16 bytes (RGBA) as complex128, whose strided copies numpy runs faster than a
    # void type's; the bytes are moved, never computed on.
    return arr.view(np.complex128 if size == 16 else np.dtype((np.void, size)))[..., 0]


def double_axis(arr, axis, out=None):
    """Bilinear x2 along ``axis`` (0 rows, 1 columns), float32 (into ``out`` when
    given)."""
    # Bilinear x2 with GPU pixel centres: output 2i samples a[i] - (a[i] - a[i-1]) / 4,
    # output 2i+1 samples a[i] + (a[i+1] - a[i]) / 4 (edges clamp). The even and odd
    # outputs are computed on whole rows, then interleaved.
    n = arr.shape[axis]

    def part(lo, hi):
        return (slice(None),) * axis + (slice(lo, hi),)

    arr = np.ascontiguousarray(arr)
    later = arr[part(1, None)]
    step = np.subtract(later, arr[part(None, -1)], out=temporary("double step", later.shape))
    step *= np.float32(0.25)
    even, odd = temporary("double even", arr.shape), temporary("double odd", arr.shape)
    np.subtract(arr[part(1, None)], step, out=even[part(1, None)])
    np.add(arr[part(None, -1)], step, out=odd[part(None, -1)])
    even[part(0, 1)] = arr[part(0, 1)]
    odd[part(n - 1, n)] = arr[part(n - 1, n)]
    if out is None:
        out = np.empty(arr.shape[:axis] + (2 * n,) + arr.shape[axis + 1 :], np.float32)
    pixels, every = pixel_view(out), (slice(None),) * axis
    pixels[every + (slice(0, None, 2),)] = pixel_view(even)
    pixels[every + (slice(1, None, 2),)] = pixel_view(odd)
    return out


def upsample(arr, height, width):
    """:func:`bilinear_upsample`; exact doubling takes a faster path (the same
    sampling, within float rounding)."""
    h, w = arr.shape[:2]
    if (2 * h, 2 * w) == (height, width):
        return np.ascontiguousarray(double_axis(double_axis(arr, 1), 0))
    return bilinear_upsample(arr, height, width)


def resample(image, height, width):
    """Resize each axis with :func:`area_downsample` where it shrinks and
    :func:`bilinear_upsample` where it grows."""
    arr = check_image(image, allow_2d=True)
    height, width = check_size(height, width)
    if arr.size == 0:
        return np.zeros((height, width) + arr.shape[2:], np.float32)
    for axis, n in ((1, width), (0, height)):
        arr = _area_axis(arr, n, axis) if n < arr.shape[axis] else bilinear_axis(arr, n, axis)
    return arr


EDGES = ("clamp", "wrap")


#: Bytes of one band of rows of :func:`kawase_pass`: 1 MiB bands measured fastest
#: (smaller ones lose to per-band call overhead, larger ones fall out of cache), and
#: give the thread pool several bands of a large level.
KAWASE_BAND_BYTES = 1024 * 1024


def _edge_index(n, m, edge):
    """Indices into an axis of ``n`` texels of that axis extended by ``m`` at both ends."""
    index = np.arange(-m, n + m)
    return np.clip(index, 0, n - 1) if edge == "clamp" else index % n


def _kawase_taps(p, k, axis, out):
    # The 1-D factor of the 4-tap pass on ``p``, extended by m = k + 1 texels at both
    # ends: bilinear taps at +-(k + 0.5) average texel pairs, so output j (texel j + m
    # of p) sums the taps -m, -k, k, m: (p[j] + p[j + 1]) + (p[j + 2k + 1] + p[j + 2k + 2])
    # in p's indices, two sums of neighbouring pairs (the factor 1/4 is left out).
    count = p.shape[axis] - 2 * (k + 1)

    def part(start, length):
        return p[(slice(None),) * axis + (slice(start, start + length),)]

    if axis == 1 and p.flags.c_contiguous:
        # Along whole rows, the pairs are one flat sum over the band (one loop, not one
        # per row); the sum of the last texel of a row with the next row's first is
        # never read.
        texel = math.prod(p.shape[2:])
        flat, pairs = p.reshape(-1), temporary("kawase pairs", p.shape)
        np.add(flat[:-texel], flat[texel:], out=pairs.reshape(-1)[:-texel])
    else:
        first = part(0, count + 2 * k + 1)
        pairs = np.add(first, part(1, count + 2 * k + 1),
                       out=temporary("kawase pairs", first.shape))
    shifted = pairs[(slice(None),) * axis + (slice(2 * k + 1, 2 * k + 1 + count),)]
    return np.add(pairs[(slice(None),) * axis + (slice(0, count),)], shifted, out=out)


def _check_pass(k, edge):
    if int(k) != k or k < 0:
        raise ValueError(f"k: must be a whole number >= 0, got {k!r}")
    if edge not in EDGES:
        raise ValueError(f"edge: must be one of {EDGES}, got {edge!r}")
    return int(k)


def _kawase_bands(arr, k, edge, scale, out):
    """``(work, bands)`` of one pass of ``arr`` (non-empty) into ``out``: ``work(band)``
    for each band of rows writes that band of ``out``."""
    # Band by band of rows (with the m = k + 1 rows each side that the vertical taps
    # read), so that both axes of a band run in cache; a band's columns are extended
    # by m texels at both ends in its own buffer. The sums per texel do not depend on
    # the band.
    (n, w), m = arr.shape[:2], k + 1
    rows = max(2 * m, KAWASE_BAND_BYTES // (arr[0].size * 4))
    row_index, col_index = _edge_index(n, m, edge), _edge_index(w, m, edge)

    def work(band):
        r0, r1 = band
        if r0 >= m and r1 + m <= n:  # reads rows of the image itself
            p = arr[r0 - m : r1 + m]
        else:
            p = np.take(arr, row_index[r0 : r1 + 2 * m], axis=0, mode="clip",
                        out=temporary("kawase rows", (r1 - r0 + 2 * m,) + arr.shape[1:]))
        wide = temporary("kawase wide", (r1 - r0, w + 2 * m) + arr.shape[2:])
        _kawase_taps(p, k, 0, wide[:, m : m + w])
        wide[:, :m] = wide[:, col_index[:m] + m]
        wide[:, m + w :] = wide[:, col_index[m + w :] + m]
        band = _kawase_taps(wide, k, 1, out[r0:r1])
        if scale:
            band *= np.float32(1.0 / 16.0)

    if n > max(2 * m, rows):  # the m rows at each end read a short extended copy, the rest
        # the image (an image of one band's size is one band, read through the copy)
        bands = [(0, m), *((r, min(r + rows, n - m)) for r in range(m, n - m, rows)), (n - m, n)]
    else:
        bands = [(0, n)]
    return work, bands


def kawase_pass(image, k, *, edge="clamp", scale=True):
    """One pass of the 4-tap jittered filter (talk: "Kawase blur").

    Each output texel is the mean of four bilinear taps at (+-(k+0.5), +-(k+0.5))
    texels, i.e. a separable 4-tap kernel per axis with variance ``k^2 + k + 1/2``.

    k: whole number >= 0, the pass index in texels. edge: ``"clamp"`` (repeat the
    border texel) or ``"wrap"`` (tile). scale: False leaves out the factor 1/16 (the
    result is 16 times the mean, exactly, barring overflow and subnormals): a ratio of
    two images blurred alike needs no scale.
    """
    arr = check_image(image, allow_2d=True)
    k = _check_pass(k, edge)
    if arr.size == 0:
        return arr.copy()
    out = np.empty(arr.shape, np.float32)
    run_bands(*_kawase_bands(arr, k, edge, scale, out))
    return out


def kawase_planes(planes, k, *, edge="clamp", scale=True):
    """:func:`kawase_pass` of each plane of a channel-first ``(P, H, W)`` float32 array
    (the same sums per texel), the bands of every plane on the thread pool at once."""
    arr = np.asarray(planes)
    if arr.ndim != 3 or arr.dtype != np.float32:
        raise ValueError(f"planes: expected a (P, H, W) float32 array, got {arr.shape} "
                         f"{arr.dtype}")
    k = _check_pass(k, edge)
    out = np.empty(arr.shape, np.float32)
    if arr.size == 0:
        return out
    plans = [_kawase_bands(arr[i], k, edge, scale, out[i]) for i in range(arr.shape[0])]
    run_bands(lambda job: plans[job[0]][0](job[1]),
              [(i, band) for i, (_, bands) in enumerate(plans) for band in bands])
    return out


def kawase_blur(image, passes=(0, 1, 2, 2, 3), *, edge="clamp"):
    """Apply :func:`kawase_pass` for each k in ``passes``; the result approximates a
    Gaussian of variance ``sum(k^2 + k + 1/2)`` texels^2 per axis (5.34^2 for the
    classic 0, 1, 2, 2, 3)."""
    arr = check_image(image, allow_2d=True).copy()
    for k in passes:
        arr = kawase_pass(arr, k, edge=edge)
    return arr


def kawase_variance(passes):
    """Per-axis variance in texels^2 of :func:`kawase_blur` with ``passes``."""
    return float(sum(k * k + k + 0.5 for k in passes))


def buffer_size(height, width, fraction):
    """Size of a working buffer that is ``fraction`` of the frame on each axis,
    at least 1x1. fraction: (0, 1]."""
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction: must be in (0, 1], got {fraction!r}")
    return max(1, round(height * fraction)), max(1, round(width * fraction))
