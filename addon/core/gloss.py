"""Gloss-filtered mip maps for environment textures (the talk's slides
"動的環境マップのミップマップ", "ミップマップ生成", "フィルタを変更").

A 2x2 box is the right filter for minification but a wrong gloss filter: each level
here is built from four taps (up, down, left, right) of the level above, then
area-averaged, so neighbouring texels always influence each other; lookups clamp the
highest level instead of biasing it (:func:`roughness_level`). Entry points:
:func:`gloss_mips` (fast), :func:`box_mips` (plain box mips), :func:`reference` (the
ideal blur each level stands for, slow), :func:`level_sigma`, :func:`energy`,
:func:`lookup`. The filter as an exchange between texels, the variance per level,
equirectangular environments on the sphere and the reference's kernel:
``docs/effects/gloss.md``.
"""

import math

import numpy as np

from .image import area_downsample, check_image, sample_bilinear, sanitize

#: Largest magnitude kept (NaN and -Inf to 0, +Inf to this): far above any real
#: radiance, far below float32's limit so sums of a few taps cannot overflow.
GLOSS_CEILING = 1e30

#: Smallest cos(latitude) used for the longitude tap distance (the polar rows' centres
#: are at least half a texel from the pole, so this is never reached by a real image).
_MIN_COS = 1e-6


def _check(image, spread, levels, environment):
    arr = check_image(image, allow_2d=True)
    if isinstance(spread, bool) or not isinstance(spread, (int, float)) or not (
            0.0 <= spread <= 4.0):
        raise ValueError(f"spread: must be a number in [0, 4] (texels), got {spread!r}")
    if levels is not None and (isinstance(levels, bool) or int(levels) != levels or levels < 1):
        raise ValueError(f"levels: must be a whole number >= 1 or None, got {levels!r}")
    if arr.size == 0:
        raise ValueError(f"image: expected at least 1x1 pixels, got shape {arr.shape}")
    if environment and arr.shape[1] < 2:
        raise ValueError(f"image: an equirectangular environment needs at least 2 columns, "
                         f"got shape {arr.shape}")
    return arr


def sanitize_input(image, *, ceiling=GLOSS_CEILING):
    """Level 0 as :func:`gloss_mips` makes it: NaN and -Inf to 0, clamped to
    ``+-ceiling``."""
    return sanitize(check_image(image, allow_2d=True), ceiling=ceiling)


def level_sizes(height, width, levels=None):
    """``(h, w)`` of levels 0 .. levels - 1 (default: down to 1 pixel on the longer
    axis): each level ``max(1, h // 2) x max(1, w // 2)`` of the one above."""
    sizes = [(int(height), int(width))]
    while levels is None and max(sizes[-1]) > 1 or levels is not None and len(sizes) < levels:
        h, w = sizes[-1]
        if h == w == 1:
            break
        sizes.append((max(1, h // 2), max(1, w // 2)))
    return sizes


def level_sigma(n, spread=1.0):
    """Standard deviation per axis, in pixels of level 0, of the blur level ``n``
    stands for: ``sqrt((d^2 / 2 + 1/4) (4^n - 1) / 3)`` (0 for level 0)."""
    return math.sqrt((spread * spread / 2.0 + 0.25) * (4.0 ** n - 1.0) / 3.0)


def row_edges(height):
    """Latitudes in radians of the ``height + 1`` row edges, south pole first."""
    return -0.5 * math.pi + np.arange(height + 1, dtype=np.float64) * (math.pi / height)


def row_weights(height):
    """Solid-angle weight of each row, ``sin(phi_(r+1)) - sin(phi_r)`` (sums to 2)."""
    return np.diff(np.sin(row_edges(height)))


def _exchange(arr, lam, axis, conductance, weight):
    """One conservative exchange step along ``axis``: ``y_i = x_i + (F_i - F_(i-1)) / w_i``
    with flux ``F_i = lam c_i (x_(i+1) - x_i)`` and nothing across the ends."""
    moved = np.moveaxis(arr, axis, 0)
    if moved.shape[0] < 2:
        return arr
    shape = (-1,) + (1,) * (moved.ndim - 1)
    flux = (lam * conductance).reshape(shape).astype(np.float32) * (moved[1:] - moved[:-1])
    out = moved.copy()
    out[:-1] += flux / weight[:-1].reshape(shape).astype(np.float32)
    out[1:] -= flux / weight[1:].reshape(shape).astype(np.float32)
    return np.moveaxis(out, 0, axis)


def _pair_taps(arr, spread, axis, conductance=None, weight=None):
    """The mean of the two taps at +-spread texels along ``axis`` (the exchange of
    ``docs/effects/gloss.md``): ``ceil(spread^2)`` exchange steps of ``spread^2 / (2 steps)``."""
    steps = math.ceil(spread * spread - 1e-9)
    n = arr.shape[axis]
    if steps == 0 or n < 2:
        return arr
    c = np.ones(n - 1) if conductance is None else conductance
    w = np.ones(n) if weight is None else weight
    lam = spread * spread / (2.0 * steps)
    for _ in range(steps):
        arr = _exchange(arr, lam, axis, c, w)
    return arr


def _longitude_taps(arr, spread):
    """The longitude pair of taps on the sphere: a box along each row of the same
    variance as two taps ``spread / cos(latitude)`` texels either side (half-width
    ``sqrt(3)`` times that, at most half the row: then the ring's mean), wrapped
    around in longitude. Exact integral of the row's texels over the box."""
    h, w = arr.shape[:2]
    mid = 0.5 * (row_edges(h)[:-1] + row_edges(h)[1:])
    half = np.minimum(math.sqrt(3.0) * spread / np.maximum(np.cos(mid), _MIN_COS), w / 2.0)
    rows = arr.astype(np.float64)
    cum = np.concatenate([np.zeros_like(rows[:, :1]), np.cumsum(rows, axis=1)], axis=1)
    total = cum[:, -1:]
    extra = (1,) * (arr.ndim - 2)

    def integral(x):  # of the row from column 0's left edge to x (periodic)
        k = np.floor(x)
        wraps = np.floor_divide(k, w)
        i = (k - wraps * w).astype(np.intp)
        frac = (x - k).reshape(x.shape + extra)
        i = i.reshape(i.shape + extra)
        at = np.take_along_axis(cum, i, axis=1) + frac * np.take_along_axis(rows, i, axis=1)
        return at + wraps.reshape(wraps.shape + extra) * total

    centre = np.arange(w)[None, :] + 0.5
    lo = integral(centre - half[:, None])
    hi = integral(centre + half[:, None])
    return ((hi - lo) / (2.0 * half.reshape((-1, 1) + extra))).astype(np.float32)


def _sphere_downsample(arr, height, width):
    """Area average weighted by each row's solid angle, to ``(height, width)``."""
    w_rows = row_weights(arr.shape[0]).astype(np.float32)
    shape = (-1,) + (1,) * (arr.ndim - 1)
    num = area_downsample(arr * w_rows.reshape(shape), height, width)
    den = area_downsample(np.broadcast_to(w_rows.reshape(shape), arr.shape[:2] + arr.shape[2:]
                                          ).astype(np.float32), height, width)
    return num / den


def next_level(level, *, spread=1.0, environment=False):
    """The level below ``level`` (half its size per axis): the four taps, then the area
    average. ``spread`` 0 is the plain 2x2 box."""
    h, w = level.shape[:2]
    size = (max(1, h // 2), max(1, w // 2))
    if environment:
        edges = row_edges(h)
        conductance = np.cos(edges[1:-1]) * (math.pi / h)
        d = spread / math.sqrt(2.0)
        lat = _pair_taps(level, d, 0, conductance, row_weights(h))
        both = _longitude_taps(lat, d) if spread > 0 else lat
        return _sphere_downsample(both, *size)
    taps = (_pair_taps(level, spread, 0) + _pair_taps(level, spread, 1)) * np.float32(0.5)
    return area_downsample(taps, *size)


def gloss_mips(image, levels=None, *, spread=1.0, environment=False, ceiling=GLOSS_CEILING):
    """Every mip level of ``image`` built with the talk's gloss filter.

    image: ``(H, W)`` or ``(H, W, C)`` float linear values (HDR welcome), row 0 at the
      bottom; an equirectangular environment (longitude across, latitude up) when
      ``environment``.
    levels: how many levels to return, level 0 (the sanitised image) included;
      default None: down to 1 pixel on the longer axis. The talk: about 16x16 is
      usually enough.
    spread: tap offset d in texels of the level above, in [0, 4]; 1 is the talk's
      up/down/left/right, 0 gives box mips.
    environment: wrap in longitude and weigh texels by solid angle.
    ceiling: values are clamped to +-ceiling, NaN and -Inf become 0.

    Returns a list of float32 arrays, largest first.
    """
    arr = sanitize_input(_check(image, spread, levels, environment), ceiling=ceiling)
    out = [arr]
    for _ in level_sizes(*arr.shape[:2], levels)[1:]:
        out.append(next_level(out[-1], spread=float(spread), environment=environment))
    return out


def box_mips(image, levels=None, *, environment=False, ceiling=GLOSS_CEILING):
    """Plain 2x2 box mips (:func:`gloss_mips` with no taps): what a GPU builds."""
    return gloss_mips(image, levels, spread=0.0, environment=environment, ceiling=ceiling)


def energy(level, *, environment=False):
    """The level's integral per channel: its mean (flat), or the solid-angle-weighted
    mean (environment; the integral over the sphere divided by 4 pi)."""
    arr = np.asarray(level, np.float64)
    if not environment:
        return arr.mean(axis=(0, 1))
    w = row_weights(arr.shape[0]) / 2.0
    return np.tensordot(w, arr.mean(axis=1), axes=(0, 0))


def texel_directions(height, width):
    """Unit vectors ``(H, W, 3)`` of the texel centres of an equirectangular image:
    longitude ``u 2 pi`` from +x towards +y, latitude ``(v - 1/2) pi``, z up, with
    ``u, v`` the texture coordinates of :func:`lookup`."""
    lat = (np.arange(height) + 0.5) / height * math.pi - 0.5 * math.pi
    lon = (np.arange(width) + 0.5) / width * 2.0 * math.pi
    cl = np.cos(lat)[:, None]
    return np.stack([cl * np.cos(lon)[None, :], cl * np.sin(lon)[None, :],
                     np.broadcast_to(np.sin(lat)[:, None], (height, width))], axis=-1)


def _gauss_matrix(n_in, n_out, sigma):
    """(n_out, n_in) weights of a Gaussian of ``sigma`` input pixels, mirrored at the
    borders, sampled at the centres of ``n_out`` texels covering the same extent."""
    centres = (np.arange(n_out) + 0.5) * (n_in / n_out)
    src = np.arange(n_in) + 0.5
    reach = int(math.ceil(8 * sigma / (2 * n_in))) + 1
    m = np.zeros((n_out, n_in))
    for k in range(-reach, reach + 1):
        for mirrored in (False, True):
            pos = (2 * k * n_in - src) if mirrored else (2 * k * n_in + src)
            m += np.exp(-0.5 * ((centres[:, None] - pos[None, :]) / sigma) ** 2)
    return m / m.sum(axis=1, keepdims=True)


def _reference_flat(arr, size, sigma):
    my = _gauss_matrix(arr.shape[0], size[0], sigma)
    mx = _gauss_matrix(arr.shape[1], size[1], sigma)
    out = np.tensordot(my, arr.astype(np.float64), axes=(1, 0))
    out = np.moveaxis(np.tensordot(mx, np.moveaxis(out, 1, 0), axes=(1, 0)), 0, 1)
    return out


def blur_at(image, directions, sigma_px):
    """The ideal blur of an equirectangular ``image`` at unit ``directions`` (``(..., 3)``):
    the von Mises-Fisher kernel of angular width ``sigma_px * pi / H`` weighted by solid
    angle and normalised. Returns ``directions.shape[:-1] + (C,)``, float64."""
    arr = np.asarray(image, np.float64)
    if arr.ndim == 2:
        arr = arr[..., None]
    h, w = arr.shape[:2]
    src = texel_directions(h, w).reshape(-1, 3)
    sw = np.repeat(row_weights(h), w)
    flat = arr.reshape(h * w, -1)
    s = max(sigma_px * math.pi / h, 1e-9)
    dirs = np.asarray(directions, np.float64)
    rows = dirs.reshape(-1, 3)
    out = np.empty((rows.shape[0], flat.shape[1]))
    for start in range(0, rows.shape[0], 256):
        cos = np.clip(rows[start:start + 256] @ src.T, -1.0, 1.0)
        k = np.exp((cos - 1.0) / (s * s)) * sw[None, :]
        out[start:start + 256] = (k @ flat) / k.sum(axis=1, keepdims=True)
    return out.reshape(dirs.shape[:-1] + (flat.shape[1],))


def _reference_sphere(arr, size, sigma_px):
    return blur_at(arr, texel_directions(*size), sigma_px)


def reference(image, levels=None, *, spread=1.0, environment=False, ceiling=GLOSS_CEILING):
    """Each level as the ideal blur it stands for (``docs/effects/gloss.md``): a list
    like :func:`gloss_mips`'s, float64. Slow (a dense sum per level; on the sphere
    every texel of level 0 for every texel of the level): for small images."""
    arr = sanitize_input(_check(image, spread, levels, environment), ceiling=ceiling)
    squeeze = arr.ndim == 2
    arr3 = arr[..., None] if squeeze else arr
    out = [arr.astype(np.float64)]
    for n, size in enumerate(level_sizes(*arr.shape[:2], levels)[1:], start=1):
        sigma = level_sigma(n, spread)
        level = (_reference_sphere if environment else _reference_flat)(arr3, size, sigma)
        out.append(level[..., 0] if squeeze else level)
    return out


def lookup(level, u, v, *, environment=False):
    """Bilinear lookup of ``level`` at texture coordinates ``u`` (across) and ``v``
    (up), in [0, 1] (arrays of one shape): what a texture unit or Blender's Linear
    interpolation returns. Wraps in ``u`` for environments, clamps otherwise; clamps
    in ``v``. Returns ``u.shape + (C,)``."""
    arr = np.asarray(level, np.float32)
    if arr.ndim == 2:
        arr = arr[..., None]
    h, w = arr.shape[:2]
    x = np.asarray(u, np.float64) * w - 0.5
    y = np.asarray(v, np.float64) * h - 0.5
    return sample_bilinear(arr, x, y, wrap_x=environment).astype(np.float32)


def roughness_level(roughness, base_height, *, max_level, spread=1.0):
    """The mip level a lookup uses for a surface ``roughness`` in [0, 1]: the level
    whose blur :func:`level_sigma` matches the reflection lobe's angular width
    ``alpha = roughness^2`` radians, ``log2(alpha H / (pi c))`` with
    ``c = sqrt((d^2 / 2 + 1/4) / 3)``, clamped to ``[0, max_level]`` (the talk: clamp
    the highest level instead of biasing the level). ``base_height``: level 0's rows
    (latitude spans pi)."""
    r = np.clip(np.nan_to_num(np.asarray(roughness, np.float64), nan=0.0), 0.0, 1.0)
    c = math.sqrt((spread * spread / 2.0 + 0.25) / 3.0)
    with np.errstate(divide="ignore"):
        level = np.log2(np.maximum(r * r, 1e-12) * base_height / (math.pi * c))
    return np.clip(level, 0.0, float(max_level))
