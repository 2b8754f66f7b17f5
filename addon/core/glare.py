"""HDR-alpha glare: bright pass, circular glow, star streaks, composite and
afterimages (the talk's slides "グレア", "ポストプロセスによる生成", "グレア形状の生成").

Entry points: :func:`apply` (the chain's form), :func:`glare` (fast path) and
:func:`reference` (:func:`glow_reference`, :func:`streak_reference`: FFT
convolutions with the ideal kernels). Images are ``(H, W, C)`` float32, C = 3 or 4,
linear, row 0 at the bottom; alpha passes through; every size is a fraction of the
frame height. The recipe step by step (what ``RTFX Glare`` rebuilds), the glow's tap
offsets, the streak weights and the settings: ``docs/effects/glare.md``.
"""

import math

import numpy as np

from . import hdr_alpha
from .image import (
    CEILING,
    LUMA,
    area_taps,
    bilinear_axis,
    bilinear_taps,
    buffer_size,
    check_image,
    clamp,
    constant,
    sanitize,
)
from .params import Effect, Param, Port
from .threads import run_bands

#: Pass series of the 4-tap glow: the first ``glow_passes`` entries are used
#: (the talk's classic 0, 1, 2, 2, 3 for 5 passes).
GLOW_SERIES = (0, 1, 2, 2, 3, 3, 4, 4)

#: Glow levels: each level doubles the glow radius; weights sum to 1.
GLOW_LEVELS = 3
GLOW_WEIGHTS = (0.5, 0.3, 0.2)

#: Largest tap offset scale of the glow's first level: beyond it the cascade starts
#: from a halved buffer (u = 2 would sample every other texel: a checkerboard).
GLOW_MAX_U = 1.25

#: Streak passes per direction: 4^3 = 64 steps of streak.
STREAK_PASSES = 3

#: A streak step is 1/STREAK_STEPS of the frame height (one texel of the default
#: quarter-size glare buffer of a 1080-row frame).
STREAK_STEPS = 270

#: Per-channel exponent shift of the streak attenuation for R, G, B.
STREAK_SHIFT = (-0.5, 0.0, 0.5)

PARAMS = (
    Param(
        "weight_source", "enum", "image",
        choices=("image", "aov", "alpha"), socket=False, variant=True,
        doc="Where the glare weight comes from: the image's own HDR excess, the "
        "rtfx_luminance AOV pass, or the image alpha (luminance-in-alpha encoded inputs)",
    ),
    Param(
        "alpha_scale", "float", 1.0, 0.0, 1000.0, unit="times the weight",
        doc="Multiplier on the glare weight A in RGB * (Alpha Scale * A + Alpha Bias)",
    ),
    Param(
        "alpha_bias", "float", 0.0, -1000.0, 1000.0, unit="weight",
        doc="Added to the scaled glare weight (the talk: a bias on alpha can help)",
    ),
    Param(
        "threshold", "float", 0.0, 0.0, 65504.0, unit="scene-linear luminance",
        doc="Luminance subtracted softly from the weighted colour before it glows",
    ),
    Param(
        "strength", "float", 0.5, 0.0, 100.0, unit="times the glare",
        doc="How much glare is added: image + Strength * glare",
    ),
    Param(
        "glow_size", "float", 0.02, 0.0, 0.25, unit="fraction of frame height",
        doc="Radius (sigma) of the smallest glow level; the others are 2x and 4x",
    ),
    Param(
        "glow_passes", "int", 5, 1, len(GLOW_SERIES), unit="passes", socket=False,
        variant=True,
        doc="Passes of the 4-tap jittered filter per glow level (5: the classic 0,1,2,2,3)",
    ),
    Param(
        "streaks", "int", 4, 0, 8, unit="directions", choices=(0, 2, 4, 6, 8), variant=True,
        doc="Number of star streak directions (0: no streaks)",
    ),
    Param(
        "streak_angle", "float", 0.0, -360.0, 360.0, unit="degrees",
        doc="Angle of the first streak, counter-clockwise from the +x axis",
    ),
    Param(
        "streak_length", "float", 0.92, 0.0, 1.0, unit="attenuation per 1/270 of frame height",
        doc="Streak attenuation a: each step of 1/270 of the frame height along a "
        "streak keeps a of the previous step's light",
    ),
    Param(
        "color_shift", "float", 0.3, 0.0, 1.0, unit="fraction",
        doc="Diffraction colours along the streaks: red reaches further, blue less",
    ),
    Param(
        "buffer_size", "float", 0.25, 0.01, 1.0, unit="fraction of frame", variant=True,
        doc="Size of the glare buffer on each axis (the talk: about 200x150 of 640x480)",
    ),
    Param(
        "streak_strength", "float", 1.0, 0.0, 10.0, unit="times the star",
        doc="Weight of the star streaks against the glow: glare = glow + Streak Strength "
        "* star (the talk sets the two by hand; 0: glow only)",
    ),
    Param(
        "afterimage", "float", 0.0, 0.0, 0.99, unit="fraction per frame", socket=False,
        doc="Render-pass operator only: fraction of earlier frames' bright pass kept "
        "per frame (0: no afterimage)",
    ),
)



# --------------------------------------------------------------------------- settings


def _settings(settings):
    """Defaults overridden by ``settings``, each checked against :data:`PARAMS`."""
    return EFFECT.settings(settings)


def glow_variance(passes, u=1.0):
    """Exact per-axis variance, in texels^2, of the 4-tap passes with offsets
    ``d = (k + 0.5) * u``: bilinear taps at +-d contribute ``d^2 + f (1 - f)``
    (f = frac(d)) each; for u = 1 this is ``sum(k^2 + k + 1/2)``."""
    total = 0.0
    for k in passes:
        d = (k + 0.5) * u
        f = d - math.floor(d)
        total += d * d + f * (1.0 - f)
    return total


def glow_offsets(height, h0, level, glow_size, glow_passes):
    """Tap offset scale u of glow level ``level`` (``docs/effects/glare.md``, step 3).

    height: frame height H in pixels; h0: glare buffer height in texels.
    Returns ``(u, h_r)``: the scale of the offsets ``(k + 0.5) * u`` in level
    texels, and the level's height in texels. Level r blurs the previous level's
    result, so it adds only the variance that is still missing to reach the target
    standard deviation ``S_r = glow_size * H * 2^r`` pixels; the area downsample
    and the bilinear upsample blur by about ``(T^2 - 1) / 4`` pixels^2 by
    themselves (T = pixels per level texel), which is also subtracted::

        u_r = sqrt(max(S_r^2 - S_{r-1}^2 - (T_r^2 - T_{r-1}^2) / 4, 0) / (V(N) T_r^2))

    with ``S_{-1} = 0`` and ``T_{-1} = 1``. That closed form treats every pass as
    having the variance ``u^2 (k^2 + k + 1/2)``, exact for u = 1; a bilinear tap
    at a fractional offset really adds ``f (1 - f)`` (f = frac((k + 1/2) u))
    instead of ``u^2 / 4``. Two fixed-point refinements fix that::

        u <- sqrt(max(m - F(u), 0) / P),   F(u) = sum f (1 - f),   P = sum (k + 1/2)^2

    (m = the missing variance in level texels^2), and of the three candidates the
    one whose exact variance ``P u^2 + F(u)`` (:func:`glow_variance`) is closest to
    m is kept. This makes each level's radius right within about 1 % down to
    frames of 540 rows (the closed form alone is 4-6 % wide there).
    """
    if not (height >= 1 and h0 >= 1 and level >= 0):
        raise ValueError(f"height, h0: must be >= 1 and level >= 0, got {height}, {h0}, {level}")
    if not 0.0 <= glow_size <= 1.0:
        raise ValueError(f"glow_size: must be in [0, 1], got {glow_size!r}")
    if glow_passes not in range(1, len(GLOW_SERIES) + 1):
        raise ValueError(f"glow_passes: must be in [1, {len(GLOW_SERIES)}], got {glow_passes!r}")
    series = GLOW_SERIES[:glow_passes]
    var = sum(k * k + k + 0.5 for k in series)
    squares = sum((k + 0.5) ** 2 for k in series)

    def s_t(r):
        if r < 0:
            return 0.0, 1.0
        return glow_size * height * 2**r, height / max(1, round(h0 / 2**r))

    s_r, t_r = s_t(level)
    s_p, t_p = s_t(level - 1)
    m = max(s_r**2 - s_p**2 - (t_r**2 - t_p**2) / 4.0, 0.0) / t_r**2
    candidates = [math.sqrt(m / var)]
    for _ in range(2):
        u = candidates[-1]
        frac = sum(((k + 0.5) * u % 1.0) * (1.0 - (k + 0.5) * u % 1.0) for k in series)
        candidates.append(math.sqrt(max(m - frac, 0.0) / squares))
    u = min(candidates, key=lambda c: abs(glow_variance(series, c) - m))
    return u, max(1, round(h0 / 2**level))


def streak_weights(a, passes=STREAK_PASSES):
    """Per-pass tap weights of one streak: array ``(passes, 4)``, row n-1 holds
    ``a^(b s) / sum_s a^(b s)`` for s = 0..3, b = 4^(n-1). a: [0, 1]."""
    if not 0.0 <= a <= 1.0:
        raise ValueError(f"a: must be in [0, 1], got {a!r}")
    if int(passes) != passes or passes < 1:
        raise ValueError(f"passes: must be a whole number >= 1, got {passes!r}")
    rows = []
    for n in range(1, int(passes) + 1):
        b = 4 ** (n - 1)
        w = np.array([a ** (b * s) for s in range(4)], dtype=np.float64)
        rows.append(w / w.sum())
    return np.array(rows)


def streak_composed(a, passes=STREAK_PASSES):
    """The 1-D kernel the streak passes compose to, length ``4^passes``: entry x is
    the product of pass n's weight for the n-th base-4 digit of x (it equals
    ``a^x / sum_{x' < 4^passes} a^x'``)."""
    rows = streak_weights(a, passes)
    kernel = np.ones(1)
    for n, w in enumerate(rows):
        # Pass n+1 shifts by 4^n: the kernel so far occupies [0, 4^n).
        kernel = (w[:, None] * kernel[None, :]).reshape(-1)
        assert kernel.size == 4 ** (n + 1)
    return kernel


def channel_attenuation(a, color_shift):
    """Per-channel attenuation ``a ^ (1 + color_shift * SHIFT_c)`` for R, G, B."""
    return tuple(a ** (1.0 + color_shift * s) if a > 0 else 0.0 for s in STREAK_SHIFT)


def streak_directions(streaks, streak_angle):
    """Unit vectors ``(dx, dy)`` (y up) of the streak directions, degrees in."""
    return [
        (math.cos(t), math.sin(t))
        for t in (math.radians(streak_angle + j * 360.0 / streaks) for j in range(streaks))
    ]


# --------------------------------------------------------------------------- passes
# The small buffers are kept channel-first, (3, h, w): per-channel weights then
# broadcast over whole planes, which numpy does much faster than over a last axis
# of length 3.


def _glow_axis(arr, d, axis):
    # Bilinear taps at +-d along one axis (clamp to edge): with d = n + f the tap at
    # +d weighs texel n by (1 - f) and n + 1 by f, mirrored for -d; 1/2 per tap.
    # Mirrored texels share a weight, so each pair is added before one multiply.
    n = int(math.floor(d))
    f = d - n
    size = arr.shape[axis]
    m = n + 1
    shape = list(arr.shape)
    shape[axis] = size + 2 * m
    p = np.empty(shape, np.float32)

    def part(lo, hi):
        return (slice(None),) * axis + (slice(lo, hi),)

    p[part(m, m + size)] = arr
    p[part(0, m)] = arr[part(0, 1)]
    p[part(m + size, None)] = arr[part(size - 1, size)]

    def tap(offset):
        return p[part(m + offset, m + offset + size)]

    if n == 0:
        out = tap(0) * np.float32(1.0 - f)
    else:
        out = tap(-n) + tap(n)
        out *= np.float32(0.5 * (1.0 - f))
    if f > 1e-7:
        outer = tap(-n - 1) + tap(n + 1)
        outer *= np.float32(0.5 * f)
        out += outer
    return out


def glow_pass(buf, d):
    """One 4-tap jittered pass of a channel-first buffer ``(C, h, w)``: the mean
    of bilinear taps at ``(+-d, +-d)`` texels, clamp to edge. d >= 0, any real;
    ``d = k + 0.5`` is the talk's pass k (variance ``k^2 + k + 1/2`` per axis)."""
    return _glow_axis(_glow_axis(buf, d, 1), d, 2)


def _streak_pass(canvas, margin, weights, b, direction, acc, tmp, spare):
    # canvas: (C, H2, W2) = (C, h + 2 margin, w + 2 margin), zero outside the
    # buffer (light from outside the frame is black), flattened per channel.
    # Output pixel p gathers p - s*b*direction. A whole offset (cy, cx) of every
    # pixel of the buffer's rows is one contiguous run of the flat canvas,
    # starting at (margin + cy) * W2 + cx; the margin columns of the result
    # gather garbage (their neighbouring rows) and are cleared by the caller.
    # The first tap (s = 0, no offset) starts the sum.
    width2 = canvas.shape[2]
    flat = canvas.reshape(canvas.shape[0], -1)
    count = acc.shape[1]
    dx, dy = direction
    ey, ex = -b * dy, -b * dx
    if ey == round(ey) and ex == round(ex):
        return _streak_doubling(flat, margin, width2, weights, (int(ey), int(ex)), acc, spare)
    first = True
    for s in range(4):
        # Rows grow upwards (row 0 is the bottom), columns to the right.
        oy, ox = -s * b * dy, -s * b * dx
        iy, ix = math.floor(oy), math.floor(ox)
        fy, fx = oy - iy, ox - ix
        for cy, wy in ((iy, 1.0 - fy), (iy + 1, fy)):
            for cx, wx in ((ix, 1.0 - fx), (ix + 1, fx)):
                if wy * wx < 1e-7:
                    continue
                start = (margin + cy) * width2 + cx
                sl = flat[:, start : start + count]
                weight = (weights[:, s, 0] * (wy * wx)).astype(np.float32)
                if first:
                    np.multiply(sl, weight, out=acc)
                    first = False
                else:
                    np.multiply(sl, weight, out=tmp)
                    acc += tmp
    return acc


def _streak_doubling(flat, margin, width2, weights, step, acc, spare):
    # Whole texel offsets (the default: streaks along the axes, one texel per
    # step): the weights are geometric, w_s = w_0 q^s, so the four taps are
    # w_0 (y(p) + q^2 y(p + 2e)) with y(p) = x(p) + q x(p + e) (e = the tap step):
    # five operations instead of seven, within float32 rounding of the plain sum.
    # y lives in ``spare``, a canvas with a zero margin (so y is 0 outside the
    # buffer, as the taps of x beyond it are).
    count = acc.shape[1]
    base = margin * width2
    shift = step[0] * width2 + step[1]
    w = weights[:, :, 0, 0].astype(np.float64)  # (C, 4)
    q = (w[:, 1] / w[:, 0])[:, None]
    y = spare.reshape(spare.shape[0], -1)
    inside = y[:, base : base + count]
    np.multiply(flat[:, base + shift : base + shift + count], q.astype(np.float32), out=inside)
    inside += flat[:, base : base + count]
    c, h2, _ = spare.shape
    rows = spare[:, margin : h2 - margin]
    rows[:, :, :margin] = 0.0
    rows[:, :, width2 - margin :] = 0.0
    np.multiply(y[:, base + 2 * shift : base + 2 * shift + count], (q * q).astype(np.float32), out=acc)
    acc += inside
    acc *= w[:, :1].astype(np.float32)
    return acc


class _StreakCanvas:
    """Working arrays of the streaks of one ``(C, h, w)`` buffer: a canvas that
    holds the buffer inside a zero margin (shared by every direction), two more
    whose insides receive each pass's result, so that a pass writes straight into
    the next one's canvas (whole rows, then its margin columns cleared), and one
    for the partial sums of :func:`_streak_doubling`."""

    def __init__(self, buf, passes, step):
        c, h, w = buf.shape
        self.size = (c, h, w)
        self.margin = m = int(math.ceil(3 * 4 ** (passes - 1) * step)) + 2
        self.canvases = np.zeros((4, c, h + 2 * m, w + 2 * m), np.float32)
        self.canvases[0][:, m : m + h, m : m + w] = buf
        self.acc = np.empty((c, h * (w + 2 * m)), np.float32)
        self.tmp = np.empty_like(self.acc)

    def streak(self, rows, direction, step):
        """The streak along ``direction`` with per-pass tap weights ``rows``, a
        ``(C, h, w)`` view of working memory (overwritten by the next call)."""
        (c, h, w), m = self.size, self.margin
        passes = len(rows)
        for n in range(passes):
            src = self.canvases[0 if n == 0 else 1 + (n - 1) % 2]
            if n == passes - 1:
                out = self.acc
            else:
                nxt = self.canvases[1 + n % 2]
                out = nxt.reshape(c, -1)[:, m * nxt.shape[2] : (m + h) * nxt.shape[2]]
            _streak_pass(src, m, rows[n], 4**n * step, direction, out, self.tmp, self.canvases[3])
            if n < passes - 1:
                nxt[:, m : m + h, :m] = 0.0
                nxt[:, m : m + h, m + w :] = 0.0
        return self.acc.reshape(c, h, w + 2 * m)[:, :, m : m + w]


def _streak_rows(attenuation, passes):
    return np.stack([streak_weights(a, passes) for a in attenuation], axis=1)[:, :, :, None, None]


def _direction(direction):
    return tuple(0.0 if abs(v) < 1e-12 else float(v) for v in direction)


def streak(buf, *, direction, attenuation, passes=STREAK_PASSES, step=1.0):
    """One streak of a channel-first buffer ``(C, h, w)``: ``passes`` passes of
    four bilinear taps along ``direction`` (unit ``(dx, dy)``, y up), spaced
    ``4^(n-1) * step`` texels, weighted per channel by ``attenuation`` (one a per
    channel, per step) and normalised per pass. Outside the buffer is black."""
    c, h, w = buf.shape
    if len(attenuation) != c:
        raise ValueError(f"attenuation: expected {c} values (one per channel), got {attenuation!r}")
    rows = _streak_rows(attenuation, passes)  # (N, C, 4, 1, 1)
    if not 0.0 < step <= 64.0:
        raise ValueError(f"step: must be in (0, 64] texels, got {step!r}")
    return _StreakCanvas(buf, passes, step).streak(rows, _direction(direction), step).copy()


def glow_start(height, h0, glow_size, glow_passes):
    """Height of the buffer the glow cascade starts from: ``h0`` halved (rounded)
    while level 0's offset scale u would exceed :data:`GLOW_MAX_U`, so that a large
    glare buffer does not make the 4-tap passes skip texels."""
    h = h0
    while h > 1 and glow_offsets(height, h, 0, glow_size, glow_passes)[0] > GLOW_MAX_U:
        h = max(1, round(h / 2))
    return h


def _glow_buffer(buf, height, s):
    return np.concatenate([_glow_plane(buf[c : c + 1], height, s) for c in range(len(buf))])


def _glow_plane(buf, height, s):
    """The glow of one ``(1, h0, w0)`` channel plane of the glare buffer (the
    channels are independent: each can run on its own thread)."""
    _, h0, w0 = buf.shape
    series = GLOW_SERIES[: s["glow_passes"]]
    hg = glow_start(height, h0, s["glow_size"], s["glow_passes"])
    wg = max(1, round(w0 * hg / h0))
    glow = np.zeros_like(buf)
    lev = buf if hg == h0 else _area_planes(buf, hg, wg)
    for level in range(GLOW_LEVELS):
        u, h_r = glow_offsets(height, hg, level, s["glow_size"], s["glow_passes"])
        w_r = max(1, round(wg / 2**level))
        if level:
            # Each level continues from the previous one: its tail is the
            # convolution of all earlier passes, rounder than one short series.
            lev = _area_planes(lev, h_r, w_r)
        lev = _glow_passes(lev, series, u)
        up = _bilinear_planes(lev, h0, w0)
        glow += np.float32(GLOW_WEIGHTS[level]) * up
    return glow


def _glow_passes(plane, series, u):
    """:func:`glow_pass` for each k of ``series`` (offsets ``(k + 0.5) * u``) on a
    ``(C, h, w)`` buffer, the same sums bit for bit, on two buffers with a margin
    of M texels on every side that repeats the edge texels (clamp to edge): a
    tap of either axis is then one contiguous run of the flat buffer (an offset of
    whole rows or of texels), and a vertical pass computed over the margin
    columns too leaves them repeating its own edge columns, as the horizontal pass
    needs. Only the margins are refreshed after each pass, never the whole
    buffer padded."""
    c, h, w = plane.shape
    offsets = [(k + 0.5) * u for k in series]
    m = max(int(math.floor(d)) + 1 for d in offsets)
    a = np.empty((c, h + 2 * m, w + 2 * m), np.float32)
    b = np.empty_like(a)
    # The pass along the rows reads a few texels of b's top and bottom margin rows
    # (which the column pass does not write) into margin columns it then throws
    # away: zeros there, so no leftover memory makes NaN or overflow warnings.
    b[:, :m] = 0.0
    b[:, m + h :] = 0.0
    tmp = np.empty((c, h * (w + 2 * m)), np.float32)
    a[:, m : m + h, m : m + w] = plane
    for d in offsets:
        _edge_margins(a, m)
        _glow_taps(a, b, d, w + 2 * m, m, tmp)  # along the columns: whole rows apart
        _glow_taps(b, a, d, 1, m, tmp)  # along the rows
    return a[:, m : m + h, m : m + w]


def _edge_margins(a, m):
    # The margin of m texels of a (C, h + 2m, w + 2m) buffer: its edge texels repeated.
    h, w = a.shape[1] - 2 * m, a.shape[2] - 2 * m
    a[:, m : m + h, :m] = a[:, m : m + h, m : m + 1]
    a[:, m : m + h, m + w :] = a[:, m : m + h, m + w - 1 : m + w]
    a[:, :m] = a[:, m : m + 1]
    a[:, m + h :] = a[:, m + h - 1 : m + h]


def _glow_taps(src, dst, d, stride, m, tmp):
    # _glow_axis on the inner rows of a margined buffer, all columns, taps ``stride``
    # flat elements apart: the same products and sums.
    c, h2, w2 = src.shape
    n = int(math.floor(d))
    f = d - n
    flat, out = src.reshape(c, -1), dst.reshape(c, -1)[:, m * w2 : (h2 - m) * w2]
    count = out.shape[1]

    def tap(offset):
        start = m * w2 + offset * stride
        return flat[:, start : start + count]

    if n == 0:
        np.multiply(tap(0), np.float32(1.0 - f), out=out)
    else:
        np.add(tap(-n), tap(n), out=out)
        out *= np.float32(0.5 * (1.0 - f))
    if f > 1e-7:
        np.add(tap(-n - 1), tap(n + 1), out=tmp)
        tmp *= np.float32(0.5 * f)
        out += tmp


def _star_buffer(buf, s):
    return np.concatenate([_star_plane(buf, c, s) for c in range(len(buf))])


def _star_plane(buf, c, s):
    """The star of channel ``c`` of the ``(3, h0, w0)`` glare buffer, ``(1, h0,
    w0)``: the mean of the streaks of every direction (channels independent, as
    for the glow)."""
    dirs = streak_directions(s["streaks"], s["streak_angle"])
    a = channel_attenuation(s["streak_length"], s["color_shift"])[c]
    _, h0, w0 = buf.shape
    src = buf[c : c + 1]
    if h0 > STREAK_STEPS:
        # At most one texel per step, or the taps would leave gaps: a dotted streak.
        src = _area_planes(src, STREAK_STEPS, max(1, round(w0 * STREAK_STEPS / h0)))
    step = src.shape[1] / STREAK_STEPS
    star = np.zeros_like(src)
    canvas = _StreakCanvas(src, STREAK_PASSES, step)
    rows = _streak_rows((a,), STREAK_PASSES)
    for direction in dirs:
        star += canvas.streak(rows, _direction(direction), step)
    star *= np.float32(s["streak_strength"] / len(dirs))
    if star.shape[1:] != (h0, w0):
        star = _bilinear_planes(star, h0, w0)
    return star


def _area_planes(planes, height, width):
    """:func:`~addon.core.image.area_downsample` of a channel-first buffer (rows
    first, then columns), without moving its channels."""
    return _shrink(_shrink(planes, height, 1), width, 2)


def _bilinear_planes(planes, height, width):
    """:func:`~addon.core.image.bilinear_upsample` of a channel-first buffer
    (columns first, then rows), bit for bit, without moving its channels."""
    return bilinear_axis(bilinear_axis(planes, width, 2), height, 1)


def _chw(arr):
    return np.ascontiguousarray(np.moveaxis(arr, 2, 0))


def _hwc(arr):
    return np.ascontiguousarray(np.moveaxis(arr, 0, 2))


# --------------------------------------------------------------------------- glare


class Afterimage:
    """Afterimage state carried across frames (render-pass operator).

    ``accumulate(bright, decay)`` returns ``bright + decay * previous`` and keeps it,
    so frame t sees ``sum_i decay^i bright_{t-i}``: earlier frames' bright pass,
    fading by ``decay`` per frame. It works on the small glare buffer, so it costs
    little and does not depend on the resolution; a change of buffer shape (another
    resolution) starts afresh, and :meth:`reset` forgets.
    """

    def __init__(self):
        self.buffer = None

    def reset(self):
        self.buffer = None

    def accumulate(self, bright, decay):
        if not 0.0 <= decay < 1.0:
            raise ValueError(f"decay: must be in [0, 1), got {decay!r}")
        bright = np.asarray(bright, dtype=np.float32)
        if self.buffer is None or self.buffer.shape != bright.shape or decay == 0.0:
            acc = bright.copy()
        else:
            acc = bright + np.float32(decay) * self.buffer
        self.buffer = acc
        return acc.copy()


def _weight_from(image, glare_weight, source):
    if source == "aov":
        if glare_weight is None:
            raise ValueError(
                "glare_weight: weight_source is 'aov' but no glare_weight pass was given "
                "(render the rtfx_luminance AOV or use weight_source='image')"
            )
        return glare_weight
    if source == "alpha":
        if image.shape[2] != 4:
            raise ValueError(
                f"image: weight_source is 'alpha' but the image has {image.shape[2]} "
                "channels (need RGBA)"
            )
        return image[..., 3]
    return None


def bright(image, *, glare_weight=None, **settings):
    """Full-resolution bright pass of ``image`` with the glare ``settings`` (weight
    source, Alpha Scale, Alpha Bias, Threshold), ``(H, W, 3)``: the exact formula of
    :func:`addon.core.hdr_alpha.bright_pass`, used by the references."""
    arr = check_image(image, channels=(3, 4))
    s = _settings(settings)
    weight = _weight_from(arr, glare_weight, s["weight_source"])
    return hdr_alpha.bright_pass(
        arr,
        weight=weight,
        alpha_scale=s["alpha_scale"],
        alpha_bias=s["alpha_bias"],
        threshold=s["threshold"],
    )


def _finite(arr):
    """``arr`` itself when all of it is finite and within the ceiling (two cheap
    reductions), else a sanitised copy."""
    if arr.size and -CEILING <= float(arr.min()) and float(arr.max()) <= CEILING:
        return arr
    return sanitize(arr)


#: Rows processed at a time at full resolution: the intermediates of a band stay
#: in cache, and no full-frame temporary is ever allocated.
BAND = 32


def _gain(lum, a, s, own):
    # b = RGB * w and lum(b) = w * lum(RGB) because w is a scalar per pixel, so the
    # whole bright pass is one per-pixel gain on RGB. ``own``: ``a`` is the
    # fallback weight (a temporary, >= 0, and > 0 only where lum > 1).
    if s["alpha_scale"] != 1.0:
        gain = a * np.float32(s["alpha_scale"])
    else:
        gain = a if own else a.copy()
    if s["alpha_bias"] != 0.0:
        gain += np.float32(s["alpha_bias"])
    if not own or s["alpha_bias"] < 0.0:
        np.maximum(gain, 0.0, out=gain)
    threshold = np.float32(s["threshold"])
    if threshold:
        lum_b = lum * gain
        soft = np.maximum(lum_b - threshold, 0.0)
        soft /= np.maximum(lum_b, np.float32(hdr_alpha.EPS))
        gain *= soft
    elif not own or s["alpha_bias"] != 0.0:
        # max(L, 0) / max(L, EPS) with L = lum * gain: 1 where lit, else 0.
        gain *= lum * gain > 0
    return gain


def _excess(lum):
    # max(1 - 1/max(lum, EPS), 0) as 1 - 1/max(lum, 1), the same bits: below 1,
    # 1/max(lum, EPS) rounds to 1 or more, so the first gives 0 as the second
    # does; from 1 up both are 1 - 1/lum. The bound is an array (image.constant).
    a = np.maximum(lum, constant(lum.shape, 1.0))
    np.divide(np.float32(1.0), a, out=a)
    return np.subtract(np.float32(1.0), a, out=a)


def _shrink(arr, n_out, axis, out=None):
    """Area average of ``arr`` along ``axis`` to ``n_out`` texels. A whole factor f
    is a sum of f strided slices times 1/f; any other ratio the sum of the few
    weighted texels each output overlaps (:func:`~addon.core.image.area_taps`: about 1 + n_in /
    n_out gathers), instead of a dense matrix product over the whole axis."""
    n_in = arr.shape[axis]
    lead = (slice(None),) * axis
    if n_in % n_out == 0:
        f = n_in // n_out
        if f == 1:
            if out is None:
                return arr
            out[...] = arr
            return out
        out = np.add(arr[lead + (slice(0, None, f),)], arr[lead + (slice(1, None, f),)], out=out)
        for j in range(2, f):
            out += arr[lead + (slice(j, None, f),)]
        out *= np.float32(1.0 / f)
        return out
    start, weights = area_taps(n_in, n_out)
    shape = [1] * arr.ndim
    shape[axis] = n_out
    size = list(arr.shape)
    size[axis] = n_out
    if out is None:
        out = np.empty(size, np.float32)
    term = np.empty(size, np.float32)
    for k, weight in enumerate(weights):
        np.take(arr, start + k, axis=axis, out=term, mode="clip")
        term *= weight.reshape(shape)
        if k == 0:
            out[...] = term
        else:
            out += term
    return out


def _bright_buffer(arr, weight, s, h0, w0, check=False):
    """The bright pass, computed band by band at full resolution and area-averaged
    to the ``(3, h0, w0)`` glare buffer. Negative channels are clamped to 0 in the
    small buffer (the exact pass clamps them per pixel). With ``check``, None
    when a band of the frame holds NaN, Inf or a value beyond the ceiling (any
    channel: the caller then sanitises the frame and calls again).

    Each band's R, G and B are first copied into contiguous planes (one strided
    read, in cache): luminance, gain, weighting and the vertical shrink then run
    on whole contiguous rows, and alpha is never touched. The area sums run rows
    first where the frame height is a whole number of glare rows (within float32
    rounding of :func:`~addon.core.image.area_downsample`, which sums columns
    first)."""
    height, width = arr.shape[:2]
    if weight is not None:
        weight = check_image(weight, "glare_weight", channels=(1,), allow_2d=True)
        weight = _finite(weight.reshape(weight.shape[:2]))
        if weight.shape != (height, width):
            raise ValueError(
                f"glare_weight: expected shape {(height, width)} to match the image, "
                f"got {weight.shape}"
            )
    # A whole vertical factor fv: each band (a whole number of glare rows) is
    # shrunk vertically first, adding whole rows, so that the horizontal shrink
    # (strided) reads a quarter of the data; other ratios shrink each band
    # horizontally and the collected rows vertically at the end.
    bad = []
    fv = height // h0 if height % h0 == 0 else 0
    rows = max(fv, BAND // fv * fv) if fv else BAND
    small = np.empty((3, h0, w0), np.float32)
    full = None if fv else np.empty((3, height, w0), np.float32)

    def work(r0):
        band = arr[r0 : r0 + rows]
        if check and not (band.min() >= -CEILING and band.max() <= CEILING):
            bad.append(r0)  # NaN fails both tests
            return
        n = band.shape[0]
        planes = np.empty((3, n, width), np.float32)
        for c in range(3):
            planes[c] = band[..., c]
        lum = planes[0] * LUMA[0]
        lum += planes[1] * LUMA[1]
        lum += planes[2] * LUMA[2]
        a = _excess(lum) if weight is None else weight[r0 : r0 + n]
        planes *= _gain(lum, a, s, own=weight is None)
        if fv:
            _shrink(_shrink(planes, n // fv, 1), w0, 2, out=small[:, r0 // fv : (r0 + n) // fv])
        else:
            _shrink(planes, w0, 2, out=full[:, r0 : r0 + n])

    run_bands(work, range(0, height, rows))
    if bad:
        return None
    if not fv:
        small = _shrink(full, h0, 1)
    return clamp(small, 0.0, CEILING, out=small)


#: Output rows per step of the full-resolution upsample (about: a step takes whole
#: runs of rows that read the same buffer row): a step's rows and the few widened
#: buffer rows it reads stay in cache.
UP_BAND = 32


def _blocks(i0, frac, per_band):
    """The output rows of a vertical upsample as blocks ``(r0, runs, length)``: a
    block is ``runs`` consecutive runs of ``length`` rows each, run j reading
    buffer rows ``i0[r0] + j`` and the next one, all with the same row weights
    (the interior of a whole upscale factor repeats one pattern), at most
    ``per_band`` runs; anything else is a block of one run."""
    rows, weights = i0.tolist(), frac.tolist()
    blocks = []
    r0 = 0
    while r0 < len(rows):
        r1 = r0 + 1
        while r1 < len(rows) and rows[r1] == rows[r0]:
            r1 += 1
        if blocks:
            b0, runs, length = blocks[-1]
            last = b0 + (runs - 1) * length
            if (runs < per_band and r1 - r0 == length and rows[r0] == rows[last] + 1
                    and weights[r0:r1] == weights[last : last + length]):
                blocks[-1] = (b0, runs + 1, length)
                r0 = r1
                continue
        blocks.append((r0, 1, r1 - r0))
        r0 = r1
    return blocks


#: Rows of the output written at a time within a block: the output rows, the
#: frame rows they add and their step stay in a 1 MiB L2 cache at 1920 wide RGBA.
UP_CHUNK_BYTES = 256 * 1024


def _upsample(small, height, width, base=None, scale=1.0, out=None):
    """``base + scale * up(small)``: bilinear upsample of a channel-first
    ``(3, h, w)`` buffer to ``(H, W, C)``, written band by band into ``out`` (a
    new ``(H, W, 3)`` array when None; C = 3 or 4, then alpha is ``base``'s own).
    This and the bright pass are the only full-resolution work of the glare.

    The output rows come in runs that read the same two buffer rows i0, i0 + 1
    (four rows per buffer row at a quarter-size buffer), and runs with the same
    row weights form blocks (:func:`_blocks`). A block widens the few buffer rows
    it reads to full width (with as many channels as ``out``, a zero alpha), so
    every full-resolution operation runs on whole contiguous rows, never on the
    strided RGB of an RGBA frame, and nothing of frame size is allocated; then
    ``out = (a[i0] + base) + frac * (a[i0 + 1] - a[i0])`` with ``a[i0]``
    broadcast over each run's rows (a few whole-block operations), in that order
    for every channel: the sums of :func:`bilinear_upsample` (width first), bit
    for bit."""
    if out is None:
        out = np.empty((height, width, 3), np.float32)
    channels = out.shape[2]
    _, h, w = small.shape
    scaled = np.zeros((h, w, channels), np.float32)
    for c in range(3):
        np.multiply(small[c], np.float32(scale), out=scaled[..., c])
    small = scaled
    i0, _, frac = bilinear_taps(h, height)
    frac = frac.astype(np.float32)
    if w != width:
        c0, _, fx = bilinear_taps(w, width)
        # The column weights as a whole (W, C) array: a weight broadcast over an
        # inner axis of 3 or 4 runs numpy's slowest loops.
        fx = np.repeat(fx.astype(np.float32), channels).reshape(width, channels)
        # b - a of every column pair, at the buffer's width (0 past the last
        # column, where both taps are the edge texel).
        steps = np.zeros_like(small)
        np.subtract(small[:, 1:], small[:, :-1], out=steps[:, :-1])
    blocks = _blocks(i0, frac, max(1, round(UP_BAND * h / height)))
    # Row-weight patterns kept across blocks where a few repeat (a whole factor);
    # other ratios give every run its own, made per block (never all at once).
    keys = {frac[r0 : r0 + length].tobytes() for r0, _, length in blocks}
    patterns = {} if len(keys) <= 8 else None

    def widened(lo, hi):
        rows = small[lo:hi]
        if w == width:
            return rows
        step = np.take(steps[lo:hi], c0, axis=1)
        step *= fx
        step += np.take(rows, c0, axis=1)
        return step

    def work(block):
        r0, runs, length = block
        lo = int(i0[r0])
        a = widened(lo, min(lo + runs + 1, h))
        diff = np.empty_like(a)
        np.subtract(a[1:], a[:-1], out=diff[:-1])
        diff[-1] = 0.0  # used only for the last buffer row: no step beyond it
        # The run's row weights as a whole (length, W, C) array (kept for the
        # blocks with the same pattern): the product then runs numpy's fast
        # array-by-array loop, not one weight per row.
        key = frac[r0 : r0 + length].tobytes()
        weights = None if patterns is None else patterns.get(key)
        if weights is None:
            weights = np.empty((length, width, channels), np.float32)
            weights[...] = frac[r0 : r0 + length, None, None]
            if patterns is not None:
                patterns[key] = weights
        per_chunk = max(1, UP_CHUNK_BYTES // weights.nbytes)
        step = np.empty((min(runs, per_chunk),) + weights.shape, np.float32)
        for j0 in range(0, runs, per_chunk):
            j1 = min(runs, j0 + per_chunk)
            rows = slice(r0 + j0 * length, r0 + j1 * length)
            shape = (j1 - j0, length, width, channels)
            band = out[rows].reshape(shape)
            if base is None:
                band[...] = a[j0:j1, None]
            else:
                np.add(a[j0:j1, None], base[rows].reshape(shape), out=band)
            band += np.multiply(diff[j0:j1, None], weights, out=step[: j1 - j0])

    run_bands(work, blocks)
    return out


def glare(image, *, glare_weight=None, state=None, composite=True, **settings):
    """The fast path: returns ``(composite, glare_only)``.

    image: ``(H, W, 3|4)`` linear colour; alpha, if any, is passed through.
    glare_weight: ``(H, W)`` weight pass, used when ``weight_source = "aov"``.
    state: an :class:`Afterimage`, used when ``afterimage > 0``.
    composite: False skips the composite (returns ``None`` for it).
    settings: the parameters of :data:`PARAMS` (keyword-only, validated).
    ``composite = image + strength * glare_only`` on RGB; ``glare_only`` is
    ``(H, W, 3)`` float32. Non-finite input is sanitised (NaN and -Inf -> 0,
    +Inf and huge values -> 65504), so the output is always finite.
    """
    arr = check_image(image, channels=(3, 4))
    s = _settings(settings)
    height, width = arr.shape[:2]
    if arr.size == 0:
        return arr.copy() if composite else None, np.zeros((height, width, 3), np.float32)
    weight = _weight_from(arr, glare_weight, s["weight_source"])
    buf, arr = _glare_buffer(arr, weight, s, state)
    glare_only = _upsample(buf, height, width)
    return (_composite(arr, buf, s) if composite else None), glare_only


def _glare_buffer(arr, weight, s, state):
    """``(glare buffer, arr)``: the glow + star buffer of ``arr`` and ``arr``
    itself, or a sanitised copy when it holds NaN, Inf or values beyond the
    ceiling (found by the bright pass's bands as they read the frame)."""
    height, width = arr.shape[:2]
    h0, w0 = buffer_size(height, width, s["buffer_size"])
    buf = _bright_buffer(arr, weight, s, h0, w0, check=True)
    if buf is None:
        arr = sanitize(arr)
        buf = _bright_buffer(arr, weight, s, h0, w0)
    if s["afterimage"] > 0 and state is not None:
        buf = state.accumulate(buf, s["afterimage"])
    # The glow and the star of each channel are six independent tasks for the
    # thread pool (each its own result, summed in a fixed order afterwards).
    tasks = [(_glow_plane, (buf[c : c + 1], height, s)) for c in range(3)]
    if s["streaks"]:
        tasks += [(_star_plane, (buf, c, s)) for c in range(3)]
    parts = [None] * len(tasks)

    def work(i):
        fn, args = tasks[i]
        parts[i] = fn(*args)

    run_bands(work, range(len(tasks)))
    out = np.concatenate(parts[:3])
    if s["streaks"]:
        out += np.concatenate(parts[3:])
    return out, arr


def _composite(arr, buf, s):
    # Alpha gains a zero glare, so it passes through unchanged.
    height, width = arr.shape[:2]
    out = np.empty_like(arr)
    return _upsample(buf, height, width, base=arr, scale=s["strength"], out=out)


def apply(image, passes=None, *, state=None, **settings):
    """Pipeline entry point: ``image + strength * glare``, same shape as ``image``,
    float32 (alpha passed through; non-finite input sanitised).

    passes: dict of render passes; ``"glare_weight"`` (``(H, W)``) is used when
    ``weight_source = "aov"``. state: optional :class:`Afterimage` for animations
    (advanced once per call; with ``strength = 0`` nothing is computed and the
    state is left as it was).
    settings: the glare parameters (:data:`PARAMS`), keyword-only.
    """
    arr = check_image(image, channels=(3, 4))
    s = _settings(settings)
    if arr.size == 0 or s["strength"] == 0:
        return sanitize(arr)
    weight = _weight_from(arr, (passes or {}).get("glare_weight"), s["weight_source"])
    buf, arr = _glare_buffer(arr, weight, s, state)
    return _composite(arr, buf, s)


# --------------------------------------------------------------------------- references


def _fast_len(n):
    """Smallest 2^a 3^b 5^c >= n (sizes the FFT is quick at)."""
    best = 1 << max(0, (n - 1).bit_length())
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


def _convolve(image, kernels, mode):
    """Linear convolution of each channel of ``image`` ``(H, W, 3)`` with the odd-sized
    ``kernels`` ``(3, kh, kw)`` (centred) by FFT; outside the image is its edge
    (``mode = "edge"``) or black (``"constant"``)."""
    h, w, _ = image.shape
    _, kh, kw = kernels.shape
    py, px = kh // 2, kw // 2
    shape = (_fast_len(h + 2 * py + kh - 1), _fast_len(w + 2 * px + kw - 1))
    out = np.empty(image.shape, np.float32)
    for c in range(image.shape[2]):
        padded = np.pad(image[..., c].astype(np.float64), ((py, py), (px, px)), mode=mode)
        spectrum = np.fft.rfft2(padded, shape) * np.fft.rfft2(kernels[c], shape)
        full = np.fft.irfft2(spectrum, shape)
        out[..., c] = full[2 * py : 2 * py + h, 2 * px : 2 * px + w]
    return out


def _gaussian(sigma, radius):
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    if sigma < 0.3:
        g = (x == 0).astype(np.float64)
    else:
        g = np.exp(-0.5 * (x / sigma) ** 2)
    return g / g.sum()


def glow_kernel(height, **settings):
    """The ideal glow kernel at full resolution, ``(k, k)``: the sum over levels r of
    ``GLOW_WEIGHTS[r]`` times a normalised Gaussian of standard deviation
    ``glow_size * height * 2^r`` pixels, cut at 4 sigma of the widest (and at twice
    the frame height). Sums to 1."""
    s = _settings(settings)
    sigmas = [s["glow_size"] * height * 2**r for r in range(GLOW_LEVELS)]
    radius = int(min(math.ceil(4.0 * max(sigmas)), 2 * height)) + 1
    kernel = np.zeros((2 * radius + 1,) * 2)
    for weight, sigma in zip(GLOW_WEIGHTS, sigmas, strict=True):
        g = _gaussian(sigma, radius)
        kernel += weight * np.outer(g, g)
    return kernel / kernel.sum()


def glow_reference(image, *, glare_weight=None, **settings):
    """Exact glow: the full-resolution bright pass convolved (FFT, edge-extended like
    the fast path's clamp) with :func:`glow_kernel`, ``(H, W, 3)``."""
    b = bright(image, glare_weight=glare_weight, **settings)
    if b.size == 0:
        return b
    k = glow_kernel(b.shape[0], **settings)
    return _convolve(b, np.broadcast_to(k, (3,) + k.shape), "edge")


def streak_kernel(height, **settings):
    """The ideal star kernel at full resolution, ``(3, k, k)``: for each direction a
    line ``a_c^(t / T)`` for t in [0, 4^N T) pixels (T = height / STREAK_STEPS
    pixels per step), drawn with bilinear splats every 1/8 pixel, normalised per
    channel, averaged over the directions."""
    s = _settings(settings)
    unit = height / STREAK_STEPS
    length = 4**STREAK_PASSES * unit
    radius = int(math.ceil(length)) + 2
    size = 2 * radius + 1
    kernels = np.zeros((3, size, size))
    t = np.arange(0.0, length, 0.125)
    att = channel_attenuation(s["streak_length"], s["color_shift"])
    for dx, dy in streak_directions(s["streaks"], s["streak_angle"]):
        x, y = radius + t * dx, radius + t * dy
        x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
        fx, fy = x - x0, y - y0
        for c, a in enumerate(att):
            line = np.zeros((size, size))
            w = np.power(a, t / unit)
            for oy, wy in ((0, 1 - fy), (1, fy)):
                for ox, wx in ((0, 1 - fx), (1, fx)):
                    np.add.at(line, (y0 + oy, x0 + ox), w * wy * wx)
            kernels[c] += line / line.sum()
    return kernels / max(1, s["streaks"])


def streak_reference(image, *, glare_weight=None, **settings):
    """Exact star: the full-resolution bright pass convolved (FFT, black outside the
    frame like the fast path) with :func:`streak_kernel`, ``(H, W, 3)``; zeros
    when ``streaks`` is 0."""
    s = _settings(settings)
    b = bright(image, glare_weight=glare_weight, **s)
    if b.size == 0 or not s["streaks"]:
        return np.zeros_like(b)
    star = _convolve(b, streak_kernel(b.shape[0], **s), "constant")
    star *= np.float32(s["streak_strength"])
    return star


def reference(image, passes=None, **settings):
    """Exact counterpart of :func:`glare`: ``(composite, glare_only)`` with the glow
    and star of :func:`glow_reference` and :func:`streak_reference`."""
    arr = check_image(image, channels=(3, 4))
    s = _settings(settings)
    weight = _weight_from(arr, (passes or {}).get("glare_weight"), s["weight_source"])
    glare_only = glow_reference(arr, glare_weight=weight, **s)
    if s["streaks"]:
        glare_only += streak_reference(arr, glare_weight=weight, **s)
    out = sanitize(arr)
    out[..., :3] += np.float32(s["strength"]) * glare_only
    return out, glare_only


EFFECT = Effect(
    name="glare",
    label="Glare",
    params=PARAMS,
    optional_passes={"glare_weight": ("weight_source", "aov")},
    strength="strength",
    doc="Kawase's HDR-alpha glare: glow and star streaks from a small buffer",
    group="RTFX Glare",
    ports=(
        Port("image", "Image", "RGBA", default=(0.0, 0.0, 0.0, 1.0), doc="Linear HDR colour"),
        Port("glare_weight", "Glare Weight", default=-1.0, min=-1.0, max=65504.0,
             doc="Glare weight A: the rtfx_luminance AOV, or the alpha of an encoded "
             "image; unconnected (-1): the image's own brightness above white",
             feed="glare_weight"),
    ),
    entry=apply,
    stateful=True,
)
