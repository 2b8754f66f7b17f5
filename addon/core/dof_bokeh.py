"""Depth of field, "bokeh" quality: layers by circle of confusion blurred with the
camera's aperture shape, and highlight sprites (beyond the talk's "被写界深度（DOF）処理";
entry point :func:`addon.core.dof.apply` with ``quality="bokeh"``).

The fast path blends near-Gaussian blur levels; a thin lens spreads every point over
a hard-edged disc (or polygon) of its own radius. This path approximates that
scatter: highlight sprites, layers by signed blur radius gathered with the aperture
kernel, the exact reference's occlusion rule, Cycles' aperture polygon and
anamorphic ratio. Each step and why: ``docs/effects/dof.md``, "Bokeh quality".
"""

import functools
import math

import numpy as np

from . import threads
from .image import upsample

#: Radius (px) from which a pixel counts as blurred: sprites start there, and the 3x3
#: minimum depth does not make such a pixel sharp.
SHARP_RADIUS = 1.0
#: Highlight threshold floor (linear luminance) and its ratio to the median luminance.
HIGHLIGHT_MIN = 1.0
HIGHLIGHT_RELATIVE = 4.0
#: At most this share of the frame's pixels become sprites (the threshold rises).
HIGHLIGHT_SHARE = 0.005
#: Sprites are splatted at the coarsest octave where their radius (along the
#: aperture's narrower axis) is this many texels.
SPRITE_TEXELS = 3.0
#: Covered texels per batch of sprites (bounds the sprites' temporary arrays).
SPRITE_CHUNK = 1 << 20
#: Layers are blurred at the coarsest octave where their radius (along the aperture's
#: narrower axis) is this many texels.
LAYER_TEXELS = 3.0
#: Layers are gathered in tiles of this many texels of their octave (only the tiles
#: holding some of the layer's pixels are blurred).
TILE_TEXELS = 16
#: A far layer is hidden from a receiver in front of it, and sharper than
#: OPEN_LIMIT px, but for the share of the receiver's own disc that lies over pixels
#: behind it by more than OPEN_JUMP px of radius (:func:`_open_share`).
OPEN_JUMP = 1.0
OPEN_LIMIT = 6.0
#: Rows per band when the octave sums are doubled and divided on the thread pool.
UP_BAND = 64
#: Growth of the layer radii beyond 2 px.
BIN_GROWTH = 1.3
#: Levels the weights of a kernel are rounded to in the blur (each level multiplies once).
TAP_LEVELS = 16
#: Sub-samples per texel axis when the aperture's coverage is integrated.
SUPERSAMPLE = 8


# ---------------------------------------------------------------------------------------
# Aperture shape


def check_aperture(blades, rotation, ratio):
    """``(blades, rotation_rad, ratio)`` validated: blades a whole number in [0, 64]
    (below 3: a circle), rotation finite (radians), ratio in (0, inf)."""
    if isinstance(blades, bool) or int(blades) != blades or not 0 <= blades <= 64:
        raise ValueError(f"aperture_blades: must be a whole number in [0, 64], got {blades!r}")
    rot, rat = float(rotation), float(ratio)
    if not math.isfinite(rot):
        raise ValueError(f"aperture_rotation: must be finite, got {rotation!r}")
    if not (math.isfinite(rat) and rat > 0):
        raise ValueError(f"aperture_ratio: must be in (0, inf), got {ratio!r}")
    return (int(blades) if blades >= 3 else 0), rot, rat


def inside_aperture(x, y, blades, rotation, ratio):
    """Boolean mask of the points ``(x, y)`` (arrays, in units of the aperture radius,
    y up) inside the unit aperture: circle or regular polygon, squeezed in x by
    ``1 / ratio``."""
    x = np.asarray(x, np.float64) * ratio
    y = np.asarray(y, np.float64)
    if blades < 3:
        return x * x + y * y <= 1.0
    inner = math.cos(math.pi / blades)
    inside = np.ones(np.broadcast(x, y).shape, bool)
    for k in range(blades):
        a = rotation + 2.0 * math.pi * k / blades  # edge normal, midway between vertices
        inside &= x * math.cos(a) + y * math.sin(a) <= inner
    return inside


def gauge_array(x, y, aperture):
    """``(g, slope)`` of the aperture's gauge at the offsets ``(x, y)`` px (arrays, y
    up): each point lies on the boundary of the aperture of radius ``g``, and
    ``slope`` is how fast ``g`` grows per pixel across that boundary (1 for a circle),
    so that ``clip(1/2 + (r - g) / slope, 0, 1)`` is the anti-aliased coverage of the
    pixel by the aperture of radius ``r``. The ratio may be an array that broadcasts
    with ``x`` (one per sprite)."""
    blades, rotation, ratio = aperture
    x, y = np.asarray(x), np.asarray(y)
    ratio = np.asarray(ratio, x.dtype)
    u = x * ratio
    if blades < 3:
        g = np.hypot(u, y)
        if ratio.ndim == 0 and ratio == 1:
            return g, 1.0
        slope = np.hypot(u * ratio, y) / np.maximum(g, 1e-12)
        return g, np.where(g > 0, np.maximum(slope, 1e-6), 1.0).astype(g.dtype)
    inner = math.cos(math.pi / blades)
    angles = rotation + 2.0 * math.pi * np.arange(blades) / blades
    cos, sin = np.cos(angles), np.sin(angles)
    proj = (u[..., None] * cos.astype(u.dtype) + y[..., None] * sin.astype(u.dtype))
    proj *= u.dtype.type(1.0 / inner)
    edge = np.argmax(proj, axis=-1)
    g = np.take_along_axis(proj, edge[..., None], axis=-1)[..., 0]
    slope = (np.hypot(ratio[..., None] * cos, sin) / inner).astype(u.dtype)
    slope = np.take_along_axis(np.broadcast_to(slope, proj.shape), edge[..., None],
                               axis=-1)[..., 0]
    return np.maximum(g, 0.0), slope


@functools.lru_cache(maxsize=65536)
def aperture_gauge(x, y, aperture):
    """:func:`gauge_array` at one offset ``(x, y)`` px, as floats."""
    g, slope = gauge_array(np.float64(x), np.float64(y), aperture)
    return float(g), float(slope)


def octave_kernel(radius, octave, aperture):
    """``(rho, aperture)``: the kernel that blurs by ``radius`` px at ``octave`` once
    the area scaling and the bilinear way back have blurred by ``(4**o - 1) / 4`` px^2
    per axis by themselves: each axis of the aperture shrunk on its own (the circle's
    radius to ``sqrt(R**2 - (4**o - 1))``, the width ``R / ratio`` likewise), in
    texels; the ratio is then that of the shrunk axes."""
    blades, rotation, ratio = aperture
    n, spread = float(1 << octave), 4.0**octave - 1.0
    tall = math.sqrt(max(radius * radius - spread, 0.25))
    if ratio == 1.0:
        return tall / n, aperture
    wide = math.sqrt(max((radius / ratio) ** 2 - spread, 0.25))
    return tall / n, (blades, rotation, round(tall / wide, 4))


def kernel_reach(radius, aperture):
    """Half the size (texels) of :func:`aperture_kernel` of ``radius`` texels, centred:
    the farthest a texel's blur reaches."""
    return int(math.ceil(max(float(radius), 0.0) * max(1.0, 1.0 / aperture[2]) + 0.5))


@functools.lru_cache(maxsize=2048)
def aperture_kernel(radius, blades=0, rotation=0.0, ratio=1.0, flip=False, offset=(0.0, 0.0)):
    """Normalised anti-aliased aperture of ``radius`` texels (the circle's radius; a
    polygon is inscribed in it), as a ``(2k + 1, 2k + 1)`` float32 array indexed
    ``[k + dy, k + dx]`` with dy up, centred ``offset`` (x, y texels, within half a
    texel) off the middle texel; ``flip`` turns it by 180 degrees (near field).
    Coverage is integrated with SUPERSAMPLE x SUPERSAMPLE points per texel."""
    r = max(float(radius), 0.0)
    ox, oy = (float(v) for v in offset)
    k = kernel_reach(r, (blades, rotation, ratio)) + int(math.ceil(max(abs(ox), abs(oy))))
    sub = (np.arange(SUPERSAMPLE) + 0.5) / SUPERSAMPLE - 0.5
    grid = np.arange(-k, k + 1, dtype=np.float64)
    ys = (grid[:, None] + sub[None, :]).ravel() - oy
    xs = (grid[:, None] + sub[None, :]).ravel() - ox
    if r < 0.5:  # below half a texel the shape does not matter: a unit pixel footprint
        inside = (np.abs(xs[None, :]) <= 0.5) & (np.abs(ys[:, None]) <= 0.5)
    else:
        sign = -1.0 if flip else 1.0
        inside = inside_aperture(sign * xs[None, :] / r, sign * ys[:, None] / r,
                                 blades, rotation, ratio)
    n = 2 * k + 1
    cover = inside.reshape(n, SUPERSAMPLE, n, SUPERSAMPLE).mean(axis=(1, 3))
    if cover.sum() <= 0:
        cover[k, k] = 1.0
    return (cover / cover.sum()).astype(np.float32)


@functools.lru_cache(maxsize=512)
def _row_runs(radius, blades, rotation, ratio, flip):
    """The gather form of :func:`aperture_kernel` (turned by 180 degrees: the pixel
    ``p`` receives from ``p - offset``) as ``(reach, runs, taps)``: per kernel row the
    columns of its largest weight as one run ``(dy, a, b)``, the rest of each side as
    one tap ``(dy, dx)`` beside it, both grouped by weight (``{weight: [...]}``) so that each weight
    multiplies once."""
    kern = aperture_kernel(radius, blades, rotation, ratio, flip)[::-1, ::-1]
    k = kern.shape[0] // 2
    # Weights rounded to 1/TAP_LEVELS of the largest, so that few multiplies serve many
    # taps; renormalised to unit sum.
    step = float(kern.max()) / TAP_LEVELS
    kern = np.round(kern.astype(np.float64) / step) * step
    kern /= kern.sum()
    runs, taps = {}, {}
    for i, row in enumerate(kern):
        nz = np.flatnonzero(row > 0)
        if not nz.size:
            continue
        top = float(row.max())
        full = np.flatnonzero(row >= top * (1 - 1e-6))
        a, b = int(full[0]), int(full[-1])
        runs.setdefault(float(np.float32(top)), []).append((i - k, a - k, b - k))
        # The partial weights of each side as one tap beside the run (the row's sum and
        # the kernel's reach kept; at most a fraction of a texel moved).
        for side, at in ((nz[nz < a], a - 1), (nz[nz > b], b + 1)):
            if side.size:
                tap = float(np.float32(row[side].sum()))
                taps.setdefault(tap, []).append((i - k, int(at) - k))
    return k, tuple(runs.items()), tuple(taps.items())


def blur_with_kernel(layer, radius, aperture, flip=False):
    """``layer`` (H, W, C) gathered through the aperture kernel of ``radius`` texels
    (zero outside): per kernel row one run from a prefix sum along x plus its edge taps.
    Returns a new (H, W, C) float32 array."""
    h, w = layer.shape[:2]
    pad, inside = padded_for_blur((h, w) + layer.shape[2:], radius, aperture)
    inside[...] = layer
    return blur_padded(pad, radius, aperture, flip)


def padded_for_blur(shape, radius, aperture):
    """``(pad, inside)``: the zero buffer :func:`blur_padded` takes for a layer of
    ``shape`` (H, W, C) and the view of it where the layer goes (so that a layer can
    be made in place)."""
    k = kernel_reach(round(float(radius), 3), aperture)
    h, w = shape[:2]
    pad = np.zeros((h + 2 * k, w + 2 * k + 1) + tuple(shape[2:]), np.float32)
    return pad, pad[k : k + h, k + 1 : k + 1 + w]


def blur_padded(pad, radius, aperture, flip=False):
    """:func:`blur_with_kernel` of the layer inside ``pad`` (from
    :func:`padded_for_blur`, used up: it becomes a prefix sum)."""
    blades, rotation, ratio = aperture
    k, runs, taps = _row_runs(round(float(radius), 3), blades, rotation, ratio, bool(flip))
    h, w = pad.shape[0] - 2 * k, pad.shape[1] - 2 * k - 1
    out = np.empty((h, w) + pad.shape[2:], np.float32)
    group = np.empty_like(out)
    first = True
    # Taps first: they read the padded layer, which then becomes its own prefix sum.
    for weights, add in ((taps, _add_taps), (runs, _add_runs)):
        if add is _add_runs:
            np.cumsum(pad, axis=1, out=pad)  # pad[:, j] = sum of the layer's pad[:, 1..j]
        for weight, items in weights:
            add(group, pad, items, k, h, w)
            if first:
                np.multiply(group, np.float32(weight), out=out)
                first = False
            else:
                group *= np.float32(weight)
                out += group
    if first:
        out[...] = 0.0
    return out


def _add_runs(acc, prefix, runs, k, h, w):
    """``acc =`` the sum of the row runs ``(dy, a, b)`` from the prefix sums."""
    for j, (dy, a, b) in enumerate(runs):
        ys = slice(k + dy, k + dy + h)
        if j:
            acc += prefix[ys, k + 1 + b : k + 1 + b + w]
        else:
            acc[...] = prefix[ys, k + 1 + b : k + 1 + b + w]
        acc -= prefix[ys, k + a : k + a + w]


def _add_taps(acc, pad, taps, k, h, w):
    """``acc =`` the sum of the taps ``(dy, dx)`` of the padded layer."""
    for j, (dy, dx) in enumerate(taps):
        tap = pad[k + dy : k + dy + h, k + 1 + dx : k + 1 + dx + w]
        if j:
            acc += tap
        else:
            acc[...] = tap


# ---------------------------------------------------------------------------------------
# Radius and highlights


def min_filter3(depth):
    """3x3 minimum of ``depth`` (H, W), edges clamped."""
    rows = depth.copy()
    np.minimum(rows[:, 1:], depth[:, :-1], out=rows[:, 1:])
    np.minimum(rows[:, :-1], depth[:, 1:], out=rows[:, :-1])
    out = rows.copy()
    np.minimum(out[1:], rows[:-1], out=out[1:])
    np.minimum(out[:-1], rows[1:], out=out[:-1])
    return out


def bin_radii(largest):
    """Signed layer radii: ``0, +-1, +-2`` then growing by BIN_GROWTH until ``largest``
    (px) is reached; ascending."""
    pos = [0.0]
    if largest > 0:
        pos.append(1.0)
        while pos[-1] < largest:
            pos.append(2.0 if pos[-1] < 2.0 else pos[-1] * BIN_GROWTH)
    return np.array([-p for p in pos[:0:-1]] + pos, np.float64)


def highlight_threshold(lum, blurred):
    """Luminance above which a blurred pixel becomes a sprite (``docs/effects/dof.md``);
    ``inf`` when none qualifies."""
    cand = lum[blurred]
    if not cand.size:
        return math.inf
    t = max(HIGHLIGHT_MIN, HIGHLIGHT_RELATIVE * float(np.median(lum)))
    cap = max(16, int(HIGHLIGHT_SHARE * lum.size))
    over = cand[cand > t]
    if over.size > cap:
        t = float(np.partition(over, over.size - cap)[over.size - cap])
    return t


# ---------------------------------------------------------------------------------------
# Layers and sprites


def _octave(radius, texels):
    return max(0, int(math.floor(math.log2(max(radius, 1e-6) / texels)))) if radius > 0 else 0


def narrow_axis(aperture):
    """The aperture's narrower half-axis per unit radius: ``1 / ratio`` when the
    ratio squeezes the width below the height, else 1 (the height is the radius).
    Octaves are chosen from it: an anamorphic kernel chosen from its height would be
    only ``texels / ratio`` texels across its width, where the area scaling's own blur
    and the texel grid would decide its shape."""
    return min(1.0, 1.0 / float(aperture[2]))


def _down(arr, o):
    """Area-scale by 2**o (both sizes are multiples of 2**o): ``o`` exact halvings."""
    for _ in range(o):
        half = arr[0::2] + arr[1::2]
        arr = half[:, 0::2] + half[:, 1::2]
        arr *= np.float32(0.25)
    return arr


def _aligned_box(rows, cols, margin, align, shape):
    """Slices covering ``rows`` x ``cols`` (index arrays) widened by ``margin``,
    starting and ending on multiples of ``align`` within ``shape``."""
    out = []
    for idx, n in ((rows, shape[0]), (cols, shape[1])):
        lo = max(0, (int(idx[0]) - margin) // align * align)
        hi = min(n, -(-(int(idx[-1]) + 1 + margin) // align) * align)
        out.append(slice(lo, hi))
    return tuple(out)


def _visible(bin_signed, bin_lo, recv_signed, near_blur, open_share=None):
    """Share of a bin a receiver sees (``docs/effects/dof.md``, "Occlusion"); ``open_share``
    (receivers' :func:`_open_share`) bounds what a far bin shows a receiver in front."""
    big = abs(bin_signed)
    if big <= 0:
        return None
    r_p = np.abs(recv_signed)
    jump = np.float32(big + 0.5) - r_p
    hidden = np.clip(jump * np.float32(1.0 / big), 0.0, 1.0)
    hidden *= hidden
    if open_share is not None and bin_signed > 0:
        np.maximum(hidden, np.float32(1.0) - open_share, out=hidden)
    hidden[r_p >= np.float32(bin_lo)] = 0.0
    behind = np.float32(bin_signed) > recv_signed
    if bin_signed < 0:  # near bin: weakened where the receiver is behind it
        hidden[behind] = 0.0
        hidden *= np.float32(1.0 - near_blur)
    else:
        hidden[~behind] = 0.0
    return np.float32(1.0) - hidden


def _tile_bins(u, nbins, tile):
    """``(tile rows, tile cols, nbins)`` bool: which bins have a pixel of non-zero hat
    weight in each tile of ``tile`` x ``tile`` pixels (bin position ``u``; the last
    row and column of tiles ragged). Bins are OR-ed into 64-bit words per tile, a few
    rows of tiles per task on the thread pool."""
    h, w = u.shape
    rows, cols = np.arange(0, h, tile), np.arange(0, w, tile)
    out = np.zeros((rows.size, cols.size, nbins), bool)
    one = np.uint64(1)
    step = 4  # rows of tiles per task

    def work(t0):
        band = u[t0 * tile : (t0 + step) * tile]
        low = np.floor(band).astype(np.int16)
        up = band > low  # the pixel also weighs in bin low + 1
        starts = np.arange(0, band.shape[0], tile)
        for first in range(0, nbins, 64):
            rel = low - np.int16(first)
            bits = np.left_shift(one, np.clip(rel, 0, 63).astype(np.uint64))
            bits *= (rel >= 0) & (rel < 64)
            nxt = np.left_shift(one, np.clip(rel + np.int16(1), 0, 63).astype(np.uint64))
            nxt *= up & (rel >= -1) & (rel < 63)
            bits |= nxt
            word = np.bitwise_or.reduceat(np.bitwise_or.reduceat(bits, starts, axis=0),
                                          cols, axis=1)
            for j in range(min(64, nbins - first)):
                out[t0 : t0 + step, :, first + j] = (word >> np.uint64(j)) & one

    threads.run_bands(work, range(0, rows.size, step))
    return out


def _coarser_tiles(marks, factor):
    """Tile marks OR-ed over ``factor`` x ``factor`` groups of tiles."""
    th, tw, n = marks.shape
    gh, gw = -(-th // factor), -(-tw // factor)
    pad = np.zeros((gh * factor, gw * factor, n), bool)
    pad[:th, :tw] = marks
    return pad.reshape(gh, factor, gw, factor, n).any(axis=(1, 3))


def _bin_boxes(active, tile, margin, shape):
    """Boxes ``(core, box)`` (pairs of slices) for the tiles marked in ``active``
    (tile rows x tile columns) of ``tile`` pixels: per tile row one core from its first
    to its last marked tile, merged with the core above while the merged box is no
    larger than the two apart; ``box`` is the core widened by ``margin`` (within
    ``shape``). The cores are disjoint and cover every marked tile."""
    h, w = shape

    def area(c):
        return ((min(h, c[1] + margin) - max(0, c[0] - margin))
                * (min(w, c[3] + margin) - max(0, c[2] - margin)))

    cores = []
    for ti, row in enumerate(active):
        idx = np.flatnonzero(row)
        if not idx.size:
            continue
        cur = (ti * tile, min(h, (ti + 1) * tile), int(idx[0]) * tile,
               min(w, (int(idx[-1]) + 1) * tile))
        if cores and cores[-1][1] == cur[0]:
            last = cores[-1]
            merged = (last[0], cur[1], min(last[2], cur[2]), max(last[3], cur[3]))
            if area(merged) <= area(last) + area(cur):
                cores[-1] = merged
                continue
        cores.append(cur)
    return [((slice(c[0], c[1]), slice(c[2], c[3])),
             (slice(max(0, c[0] - margin), min(h, c[1] + margin)),
              slice(max(0, c[2] - margin), min(w, c[3] + margin)))) for c in cores]


def _hat(u, i):
    """Bin ``i``'s hat weight ``max(0, 1 - |u - i|)`` of the bin positions ``u`` (new
    array)."""
    wt = u - np.float32(i)
    np.abs(wt, out=wt)
    np.subtract(np.float32(1.0), wt, out=wt)
    return np.maximum(wt, np.float32(0.0), out=wt)


def _open_share(signed, u, bins, marks, aperture):
    """Per pixel ``p`` the share of its own aperture disc (radius ``|s_p|``, the
    bin radii's hat blend of it) that lies over pixels behind it by more than
    :data:`OPEN_JUMP` px of radius: the share of the lens through which ``p`` can
    see what lies behind it at all (the rays through the aperture cross ``p``'s own
    depth within that disc; where they meet ``p``'s own surface, the far field is
    hidden). Computed for the bins under :data:`OPEN_LIMIT` px (sharp receivers,
    over their tiles); 1 elsewhere, where the rule of :func:`_visible` alone holds."""
    h, w = signed.shape
    out = np.ones((h, w), np.float32)
    small = [i for i in range(bins.size) if abs(bins[i]) < OPEN_LIMIT]

    def one(i):
        s_b = float(bins[i])
        big = abs(s_b)
        if not marks[..., i].any():
            return ()
        margin = kernel_reach(big, aperture) + 1
        got = []
        for core, box in _bin_boxes(marks[..., i], TILE_TEXELS, margin, (h, w)):
            wt = _hat(u[core], i)
            behind = signed[box] > np.float32(s_b + OPEN_JUMP)
            inner = tuple(slice(c.start - b.start, c.stop - b.start)
                          for c, b in zip(core, box, strict=True))
            if not behind.any():
                share = np.zeros(wt.shape, np.float32)
            elif big > 0:  # the receiver's own disc, gathered: the kernel turned
                share = blur_with_kernel(behind[..., None].astype(np.float32), big,
                                         aperture, flip=s_b > 0)[inner + (0,)]
            else:
                share = behind[inner].astype(np.float32)
            share -= np.float32(1.0)
            share *= wt
            got.append((core, share))
        return got

    done = {}

    def work(i):
        done[i] = one(i)

    threads.run_bands(work, small)
    for i in small:
        for core, share in done.pop(i):
            out[core] += share
    return out


def _layers(premult, signed, recv, aperture, near_blur, acc, levels, sprites=None):
    """Add every bin's blurred pair into the octave accumulators ``acc`` (and the
    result of ``sprites()``, a list of ``(octave, colour)``, into their colour);
    ``recv[o]`` is the signed radius area-scaled to octave ``o``. A bin is
    gathered only over the tiles (:data:`TILE_TEXELS` texels of its octave) where
    some pixel has a weight in it, as a few disjoint boxes each blurred with its
    margin (the blur is linear: the sum over the boxes is the blur of the whole bin).
    Bins (and the sprites) are blurred on the thread pool and added in bin order, so
    the sums (and the result) do not depend on the number of threads."""
    h, w = signed.shape
    bins = bin_radii(float(np.abs(signed).max()))
    # Fractional bin position of every pixel: bin i's hat weight is 1 - |u - i|.
    u = np.empty((h, w), np.float32)
    index = np.arange(bins.size, dtype=np.float64)

    def position(y0):
        u[y0 : y0 + UP_BAND] = np.interp(signed[y0 : y0 + UP_BAND], bins, index)

    threads.run_bands(position, range(0, h, UP_BAND))
    marks = {0: _tile_bins(u, bins.size, TILE_TEXELS)}

    def one(i):
        s_b = float(bins[i])
        big = abs(s_b)
        o = min(_octave(big * narrow_axis(aperture), LAYER_TEXELS), levels)
        n = 1 << o
        active = marks[o][..., i]
        if not active.any():
            return None
        inner = abs(bins[i - 1 if s_b > 0 else i + 1]) if big > 0 else 0.0
        rho, shape = octave_kernel(big, o, aperture)
        margin = (kernel_reach(rho, shape) + 1) * n  # all the blur reaches, aligned
        out = []
        for core, box in _bin_boxes(active, TILE_TEXELS * n, margin, (h, w)):
            # Only the core's pixels are sources (the margins belong to other boxes):
            # the core's layer is made and area-scaled, the margins are zeros.
            wt = _hat(u[core], i)[..., None]
            if big <= 0:  # the sharp bin: not blurred, no margins
                box = core
                low = premult[core] * wt  # premult's 4th channel is 1: the weight
            else:
                pad, inside = padded_for_blur(
                    ((box[0].stop - box[0].start) >> o, (box[1].stop - box[1].start) >> o, 4),
                    rho, shape)
                at = inside[(core[0].start - box[0].start) >> o
                            : (core[0].stop - box[0].start) >> o,
                            (core[1].start - box[1].start) >> o
                            : (core[1].stop - box[1].start) >> o]
                if o == 0:
                    np.multiply(premult[core], wt, out=at)
                else:
                    at[...] = _down(premult[core] * wt, o)
                low = blur_padded(pad, rho, shape, flip=s_b < 0)
            ob = tuple(slice(sl.start >> o, sl.stop >> o) for sl in box)
            vis = _visible(s_b, inner, recv[o][ob], near_blur, opens[o][ob])
            if vis is not None:
                low *= vis[..., None]
            out.append((o, ob, low))
        return out

    for o in range(1, levels + 1):
        marks[o] = _coarser_tiles(marks[0], 1 << o)
    opens = [_open_share(signed, u, bins, marks[0], aperture)]
    for _ in range(levels):
        opens.append(_down(opens[-1], 1))
    def work(i):
        return sprites() if i < 0 else one(i)

    # The sprites first: one long task that the bins' tasks run beside; each bin is
    # added (in bin order) while the pool blurs the next ones.
    order = ([-1] if sprites is not None else []) + list(range(bins.size))
    spots = ()
    for i, got in zip(order, threads.map_in_order(work, order), strict=True):
        if i < 0:
            spots = got
            continue
        for o, ob, low in got or ():
            acc[o][ob] += low
    for o, rgb in spots:
        acc[o][..., :3] += rgb


def _sprites(ys, xs, excess, signed, recv, aperture, levels):
    """The highlight ``excess`` (N, 3) of the pixels ``(ys, xs)`` scattered as
    aperture sprites: a list of ``(octave, colour)``, colour (H >> o, W >> o, 3). Per octave the excess area-summed
    into texels, each texel's sprite centred where its excess lies, its coverage
    anti-aliased from the aperture's gauge (:func:`gauge_array`) and normalised over
    the sprite, all sprites of the octave at once (in chunks of
    :data:`SPRITE_CHUNK` covered texels)."""
    h, w = signed.shape
    r = np.abs(signed)
    out = []
    # The octave from the aperture's narrower axis (an anamorphic sprite stays as
    # many texels across its width).
    narrow = np.float32(narrow_axis(aperture))
    octs = np.minimum(np.floor(np.log2(np.maximum(r[ys, xs] * narrow, 1e-6) / SPRITE_TEXELS)),
                      levels)
    octs = np.maximum(octs, 0).astype(np.int64)
    for o in np.unique(octs):
        o = int(o)
        n = 1 << o
        sel = octs == o
        th, tw = h // n, w // n
        # area-sum the excess of this octave's sprites into texels, radius weighted by
        # luminance, and where in its texel the excess lies (texel units from the centre)
        flat = (ys[sel] >> o) * tw + (xs[sel] >> o)
        got = excess[sel]
        lum = got.sum(axis=1).astype(np.float64) + 1e-12
        ids, inv = np.unique(flat, return_inverse=True)

        def total(v, inv=inv, m=ids.size):
            return np.bincount(inv, weights=v, minlength=m)

        wr = total(lum)
        s_q = total(lum * signed[ys[sel], xs[sel]]) / wr
        cx = total(lum * ((xs[sel] + 0.5) / n - 0.5 - (xs[sel] >> o))) / wr
        cy = total(lum * ((ys[sel] + 0.5) / n - 0.5 - (ys[sel] >> o))) / wr
        e = np.stack([total(got[:, ch]) for ch in range(3)], axis=1) / (n * n)
        ty, tx = ids // tw, ids % tw
        r_q = np.abs(s_q)
        # each axis shrunk on its own, as in octave_kernel
        rho = np.sqrt(np.maximum(r_q * r_q - (4.0**o - 1.0), 0.25)) / n
        wide = np.sqrt(np.maximum((r_q / aperture[2]) ** 2 - (4.0**o - 1.0), 0.25)) / n
        ratio = (rho / wide).astype(np.float32)
        cx, cy, rho = cx.astype(np.float32), cy.astype(np.float32), rho.astype(np.float32)
        s32, r32 = s_q.astype(np.float32), r_q.astype(np.float32)
        receivers = recv[o].ravel()
        # Sprites grouped by their reach, so that each covers about its own square.
        reach = np.ceil(np.maximum(rho, wide) + 1.0).astype(np.int64)
        where, adds = [], []
        for k in np.unique(reach):
            k = int(k)
            dy, dx = (v.ravel() for v in np.mgrid[-k : k + 1, -k : k + 1])
            dist = (np.hypot(dy, dx) * n - 0.5 * n).astype(np.float32)
            fy, fx = dy.astype(np.float32), dx.astype(np.float32)
            group = np.flatnonzero(reach == k)
            per = max(1, SPRITE_CHUNK // dy.size)
            for c0 in range(0, group.size, per):
                c = group[c0 : c0 + per]
                sign = np.where(s32[c] < 0, np.float32(-1), np.float32(1))[:, None]  # near: turned
                g, slope = gauge_array(sign * (fx - cx[c, None]), sign * (fy - cy[c, None]),
                                       (aperture[0], aperture[1],
                                        ratio[c, None] if aperture[2] != 1 else 1.0))
                g -= rho[c, None]
                g /= slope
                cover = np.clip(np.float32(0.5) - g, 0.0, 1.0)
                cover /= cover.sum(axis=1, keepdims=True)
                yy, xx = ty[c, None] + dy, tx[c, None] + dx
                inside = (yy >= 0) & (yy < th) & (xx >= 0) & (xx < tw)
                at = np.where(inside, yy * tw + xx, 0)
                rp = receivers[at]
                hidden = (s32[c, None] > rp) & (r32[c, None] - np.abs(rp) > dist)
                cover[hidden | ~inside] = 0.0
                hit = np.nonzero(cover)
                where.append(at[hit])
                adds.append(cover[hit][:, None] * e[c][hit[0]].astype(np.float32))
        target = _sum_at(np.concatenate(where), np.concatenate(adds), th * tw)
        out.append((o, target.reshape(th, tw, 3)))
    return out


def _sum_at(where, adds, size, block=4096):
    """``(size, C)`` float32: the rows ``adds`` (N, C) summed at the indices ``where``
    (N,), counted only over the blocks of ``block`` indices that some index falls in
    (sprites cover a small part of the frame)."""
    blocks = -(-size // block)
    which = where // block
    used = np.flatnonzero(np.bincount(which, minlength=blocks))
    slot = np.zeros(blocks, np.int64)
    slot[used] = np.arange(used.size)
    at = slot[which] * block + where % block
    out = np.zeros((blocks, block, adds.shape[1]), np.float32)
    for ch in range(adds.shape[1]):
        out[used, :, ch] = np.bincount(at, weights=adds[:, ch],
                                       minlength=used.size * block).reshape(used.size, block)
    return out.reshape(-1, adds.shape[1])[:size]


def _add_doubled(fine, coarse):
    """``fine += `` the bilinear doubling of ``coarse`` (:func:`addon.core.image.upsample`),
    band by band of :data:`UP_BAND` rows of ``fine`` on the thread pool: each band
    doubles the coarse rows it needs with one more on each side (the doubling reads
    one neighbour) and keeps its own rows, so the sums are the same as doubling the
    whole frame at once."""
    n = coarse.shape[0]

    def work(y0):
        lo, hi = max(0, y0 // 2 - 1), min(n, (y0 + UP_BAND) // 2 + 1)
        part = upsample(coarse[lo:hi], 2 * (hi - lo), fine.shape[1])
        fine[y0 : y0 + UP_BAND] += part[y0 - 2 * lo : y0 + UP_BAND - 2 * lo]

    threads.run_bands(work, range(0, fine.shape[0], UP_BAND))


def border_pads(signed, align, aperture=(0, 0.0, 1.0)):
    """``((top, bottom), (left, right))`` pixels to extend the frame by: on each side
    the aperture's half-extent across that edge at the largest radius along it, plus
    one (what the lens sees past the frame reaches in that far: the radius up and
    down, ``radius / ratio`` left and right), the ends raised so that both sizes are
    multiples of ``align``."""
    h, w = signed.shape
    r = np.abs(signed)
    across = (1.0, 1.0, 1.0 / aperture[2], 1.0 / aperture[2])
    reach = [int(math.ceil(float(edge.max()) * k)) + 1 if edge.max() > 0 else 0
             for edge, k in zip((r[0], r[-1], r[:, 0], r[:, -1]), across, strict=True)]
    bottom = reach[1] + (-(h + reach[0] + reach[1])) % align
    right = reach[3] + (-(w + reach[2] + reach[3])) % align
    return (reach[0], bottom), (reach[2], right)


def _extend_border(arr, pads):
    """Fill the ``pads`` of ``arr`` (H, W, C) in place with its frame's edge pixels."""
    (top, bottom), (left, right) = pads
    h, w = arr.shape[0] - top - bottom, arr.shape[1] - left - right
    rows = slice(top, top + h)
    arr[rows, :left] = arr[rows, left : left + 1]
    arr[rows, left + w :] = arr[rows, left + w - 1 : left + w]
    arr[:top] = arr[top : top + 1]
    arr[top + h :] = arr[top + h - 1 : top + h]


def bokeh(image, signed, near_blur, *, aperture=(0, 0.0, 1.0)):
    """The bokeh quality (``docs/effects/dof.md``). ``image`` (H, W, C) finite float32;
    ``signed`` (H, W) the signed blur radius in pixels (near negative) to blur with
    (:func:`addon.core.dof.bokeh_radius`, which the caller computes: the lens model is
    depth of field's); ``near_blur`` the dof setting;
    ``aperture`` ``(blades, rotation_rad, ratio)``. Returns a new (H, W, C) float32
    image (debug tint not applied)."""
    h, w, c = image.shape
    largest = float(np.abs(signed).max())
    if not largest > 0:
        return image.copy()
    aperture = check_aperture(*aperture)
    narrow = largest * narrow_axis(aperture)
    levels = max(_octave(narrow, LAYER_TEXELS), _octave(narrow, SPRITE_TEXELS))
    while levels > 0 and min(h, w) < (1 << levels):
        levels -= 1
    pads = border_pads(signed, 1 << levels, aperture)
    (top, bottom), (left, right) = pads
    frame = (slice(top, top + h), slice(left, left + w))
    rgb = image[..., :3] if c >= 3 else np.repeat(image, 3, axis=2)
    premult = np.empty((h + top + bottom, w + left + right, 4), np.float32)
    premult[frame + (slice(0, 3),)] = rgb
    premult[..., 3] = 1.0
    _extend_border(premult, pads)
    signed = np.pad(signed, pads, mode="edge")
    weights = [1 / 3] * 3 if c < 3 else [0.2126, 0.7152, 0.0722]
    lum = np.einsum("ijk,k->ij", premult[..., :3], np.array(weights, np.float32))
    blurred = np.abs(signed) >= SHARP_RADIUS
    t = highlight_threshold(lum[frame], blurred[frame])
    mask = np.zeros(blurred.shape, bool)  # the border's guessed pixels are no sprites
    mask[frame] = blurred[frame] & (lum[frame] > t)
    ph, pw = premult.shape[:2]
    sprites = None
    if mask.any():
        ys, xs = np.nonzero(mask)
        keep = np.float32(t) / lum[ys, xs]
        excess = premult[ys, xs, :3] * (1.0 - keep)[:, None]
        premult[ys, xs, :3] *= keep[:, None]

        def sprites():
            return _sprites(ys, xs, excess, signed, recv, aperture, levels)
    recv = [signed]
    for _ in range(levels):
        recv.append(_down(recv[-1], 1))
    acc = [np.zeros((ph >> o, pw >> o, 4), np.float32) for o in range(levels + 1)]
    _layers(premult, signed, recv, aperture, float(near_blur), acc, levels,
            sprites)
    for o in range(levels, 0, -1):
        _add_doubled(acc[o - 1], acc[o])
    out_rgb = np.empty((h, w, 3), np.float32)

    def divide(y0):
        total = acc[0][frame][y0 : y0 + UP_BAND]
        np.divide(total[..., :3], np.maximum(total[..., 3:], np.float32(1e-12)),
                  out=out_rgb[y0 : y0 + UP_BAND])

    threads.run_bands(divide, range(0, h, UP_BAND))
    if c == 3:
        return out_rgb
    if c > 3:
        out = image.copy()
        out[..., :3] = out_rgb
        return out
    return out_rgb.mean(axis=2, keepdims=True).astype(np.float32)
