"""RTFX Glare: the step-by-step recipe of :mod:`addon.core.glare` as nodes (the recipe,
one step per part of the group: ``docs/effects/glare.md``).

Sizes are the core's at every frame size: the glare buffer is
``max(1, round(side * Buffer Size))`` (Python's rounding, halves to even), the glow
starts from that buffer halved while the core's :func:`~addon.core.glare.glow_start`
halves it, its levels are the start's halves rounded the same way, and the star
runs on at most 270 rows, all computed in the group from the frame size and the
sockets. Every change of size is the core's area average or bilinear upsample
gathered texel by texel (:mod:`.resample`), so odd sides and ratios that are no
power of two match the core as exactly as even ones.

Structure that depends on settings (the variant): how many streak branches are
built (``streaks``: that many, none for 0), how many glow passes
(``glow_passes``) and how many texels per output texel and axis the frame is
averaged over into the glare buffer (``taps``, from ``buffer_size``: enough for
any Buffer Size down to ``1 / (taps - 2)``, the Buffer Size socket's minimum). The
Streaks socket stops at the branches built; each of its values lights that many
branches, spread evenly, each 1/Streaks of the star, and switches the others off
(values beyond the socket's range, which Python can set, are clamped to it).
:func:`not_exact` says where a build still differs from the core, and why.
"""

import math

import numpy as np

from ...core import glare as core
from ...core.image import area_taps, buffer_size
from ..graph import Graph, fed_by_passes, interface, param_socket, socket
from . import common, resample

NAME = core.EFFECT.group
VERSION = 14

#: The most streak branches a group can have: the most the parameter allows.
MAX_STREAKS = core.EFFECT.param("streaks").max

#: Buffer Size tiers: a build of tier t (Buffer Size in (2^-(t+1), 2^-t]) averages
#: the frame over ``2^(t+1) + 2`` texels per buffer texel and axis, enough down to
#: Buffer Size 2^-(t+1) (a frame-to-buffer ratio up to 2^(t+1), plus the rounding
#: of the buffer's sides). Tier 3 is the last: a group clamps Buffer Size to 1/16
#: and up (its socket's range), and the node path refuses smaller ones.
MAX_TIER = 3

#: Halvings of the glare buffer the glow start can make (the core's
#: :func:`~addon.core.glare.glow_start` loop, unrolled), and the texels per output
#: texel its one average then needs.
GLOW_START_STEPS = 3
GLOW_START_TAPS = 2**GLOW_START_STEPS + 2

#: Texels per output texel of each glow level's average of the one before (the
#: levels halve, at most 2.5x at small sides where rounding leaves 10 -> 5 -> 2).
LEVEL_TAPS = 4

#: Texels per output texel of the average of a glare buffer taller than
#: :data:`~addon.core.glare.STREAK_STEPS` rows to that height for the star: a
#: buffer up to 5x that tall (1350 rows: 3840x2160 at Buffer Size 0.5).
STAR_TAPS = 6


def variant(**settings):
    """The structure for these settings (the rows marked ``variant``; missing ones
    take their defaults, other settings are ignored)."""
    s = {name: settings.get(name, core.EFFECT.param(name).default)
         for name in core.EFFECT.variant_settings()}
    tier = max(0, int(math.floor(math.log2(1.0 / max(s["buffer_size"], 1e-3)) + 1e-9)))
    return {"streaks": min(MAX_STREAKS, max(0, int(s["streaks"]))),
            "glow_passes": int(s["glow_passes"]), "taps": 2 ** (min(tier, MAX_TIER) + 1) + 2}


def smallest_buffer(taps):
    """The smallest Buffer Size a build with ``taps`` covers."""
    return 1.0 / (taps - 2)


def _taps(n_in, n_out):
    """Texels per output texel the core's area average of an axis reads."""
    return int(area_taps(n_in, n_out)[1].shape[0])


def _glow_start_steps(height, h0, s):
    """``(halvings, near)``: how many times the core's glow start halves the
    buffer, and whether a level-0 offset scale it decides on lies within single
    precision's reach of the threshold (the group computes it in float32)."""
    h, steps, near = h0, 0, False
    while h > 1:
        u = core.glow_offsets(height, h, 0, s["glow_size"], s["glow_passes"])[0]
        near = near or abs(u - core.GLOW_MAX_U) <= 1e-4 * core.GLOW_MAX_U
        if u <= core.GLOW_MAX_U:
            break
        h, steps = max(1, round(h / 2)), steps + 1
    return steps, near


def not_exact(settings, size):
    """Why the group built for ``settings`` (glare settings; missing ones take
    their defaults) differs from the core beyond float rounding on a frame of
    ``size`` = (width, height), or "" where it matches: a Buffer Size below what
    a group covers, a buffer side that single precision rounds the other way, a
    glow start of more halvings than the group unrolls (or one decided within
    float rounding of the threshold), or an average that needs more texels per
    texel than the group reads (tiny frames)."""
    s = core.EFFECT.settings(settings)
    width, height = size
    where = f"glare at {width}x{height}"
    taps = variant(**s)["taps"]
    low = smallest_buffer(taps)
    fraction = s["buffer_size"]
    if fraction < low:
        return (f"{where}: Buffer Size {fraction:g} is below {low:g}, the smallest a node "
                f"group averages the frame for (at most {taps} texels per buffer texel)")
    h0, w0 = buffer_size(height, width, fraction)
    for side, want in ((width, w0), (height, h0)):
        # round() halves to even, as the group's rounding does.
        got = max(1, round(float(np.float32(side) * np.float32(fraction))))
        if got != want:
            return (f"{where}: {side} x Buffer Size {fraction!r} rounds to {want} texels "
                    f"in the core and to {got} in the group's single precision")
    steps, near = _glow_start_steps(height, h0, s)
    if steps > GLOW_START_STEPS:
        return (f"{where}: the core starts the glow from its {h0}-row buffer halved "
                f"{steps} times; the node group halves it at most {GLOW_START_STEPS} times")
    if near:
        return (f"{where}: whether the core halves the {h0}-row buffer before the glow is "
                "decided within single precision of its threshold")
    hg = core.glow_start(height, h0, s["glow_size"], s["glow_passes"])
    wg = max(1, round(w0 * hg / h0))
    steps = [("the glare buffer", (width, height), (w0, h0), taps),
             ("the glow start", (w0, h0), (wg, hg), GLOW_START_TAPS)]
    prev = (wg, hg)
    for r in range(1, core.GLOW_LEVELS):
        level = (max(1, round(wg / 2**r)), max(1, round(hg / 2**r)))
        steps.append((f"glow level {r}", prev, level, LEVEL_TAPS))
        prev = level
    if s["streaks"] and h0 > core.STREAK_STEPS:
        source = (max(1, round(w0 * core.STREAK_STEPS / h0)), core.STREAK_STEPS)
        steps.append(("the star's source", (w0, h0), source, STAR_TAPS))
    for what, (wi, hi), (wo, ho), most in steps:
        need = max(_taps(wi, wo), _taps(hi, ho))
        if need > most:
            return (f"{where}: {what} averages {wi}x{hi} texels to {wo}x{ho}, {need} per "
                    f"texel and axis, more than the {most} the node group reads")
    return ""


def _bright_pass(g):
    """Full resolution, so as few nodes as possible. Returns (bright, clean RGB);
    bright may have negative channels and is clamped in the glare buffer (as the
    core clamps its area average).

    With L = lum(RGB) and w = max(Alpha Scale * A + Alpha Bias, 0), lum(RGB * w) =
    w * L, and for L > 0: w * L = max((Alpha Scale * A + Alpha Bias) * L, 0). With
    Threshold t >= 0 the outer max(w * L - t, 0) absorbs the inner one, so

        bright = RGB * max(k1 * max(L, 0) + Y - t, 0) / max(L, EPS)

    where k1 * L collects the terms linear in L and Y the image's own excess: on
    the unconnected path A * L = max(L - 1, 0) = max(L, 1) - 1 for every L, and
    L <= 0 gives max(-t, 0) = 0 as w * L <= 0 does. Only L, max(L, 0), max(L, 1)
    and what is made of them are full-resolution; sums of sockets are single
    values. Equal to the step-by-step pass except where 0 < w * L < EPS."""
    rgb = g.vsanitize(g.param("image"))
    lum = g.vmath("DOT_PRODUCT", rgb, common.LUMA)
    # Glare Weight defaults to -1 (unconnected): then the image's own excess is used.
    weight = g.sanitize(g.param("glare_weight"), low=-1.0)
    use = g.math("GREATER_THAN", weight, -0.5)
    k1 = g.math("MULTIPLY_ADD", g.mul(use, weight), g.param("alpha_scale"), g.param("alpha_bias"))
    k2 = g.mul(g.param("alpha_scale"), g.sub(1.0, use))
    # k2 * (max(L, 1) - 1) - t as one multiply-add.
    own = g.math("MULTIPLY_ADD", g.max(1.0, lum), k2,
                 g.mul(-1.0, g.add(k2, g.param("threshold"))))
    soft = g.math("MULTIPLY_ADD", g.max(0.0, lum), k1, own)
    gain = g.div(g.max(0.0, soft), g.max(common.EPS, lum))
    return g.vmath("SCALE", rgb, scale=gain), rgb


def _frame_size(g):
    return common.size_of(g, g.param("image"))


def _buffer(g, bright, taps):
    """The frame's area average to ``max(1, round(side * Buffer Size))`` texels per
    side. Returns (buffer, its size)."""
    fraction = g.min(1.0, g.max(smallest_buffer(taps), g.param("buffer_size")))
    frame = _frame_size(g)
    size = tuple(resample.rounded_size(g, g.mul(side, fraction)) for side in frame)
    small = resample.area(g, bright, frame, size, taps)
    # The core clamps the area average: negative channels to 0, at most 65504.
    return g.vmath("MINIMUM", (65504.0,) * 3, g.vmath("MAXIMUM", (0.0,) * 3, small)), size


def _frac_sum(g, series, u):
    """F(u) = sum over the passes of f (1 - f), f = frac((k + 1/2) u): the variance a
    bilinear tap at a fractional offset adds beyond u^2 (k + 1/2)^2."""
    terms = []
    for k in series:
        f = g.math("FRACT", g.mul(u, k + 0.5))
        terms.append(g.mul(f, g.sub(1.0, f)))
    return g.sum(terms)


def _glow_offset_spec(series):
    """Nested group: u of :func:`addon.core.glare.glow_offsets` from the target and
    previous standard deviations S, S_prev (pixels) and pixels per texel T, T_prev:
    the closed form, two fixed-point refinements, and the candidate whose exact
    variance is closest to the missing one."""
    g = Graph()
    var = sum(k * k + k + 0.5 for k in series)
    squares = sum((k + 0.5) ** 2 for k in series)
    missing = g.sub(g.mul("in.S", "in.S"), g.mul("in.S Prev", "in.S Prev"))
    missing = g.sub(missing, g.div(g.sub(g.mul("in.T", "in.T"),
                                         g.mul("in.T Prev", "in.T Prev")), 4.0))
    m = g.div(g.max(0.0, missing), g.mul("in.T", "in.T"))
    candidates = [g.math("SQRT", g.div(m, var))]
    for _ in range(2):
        rest = g.max(0.0, g.sub(m, _frac_sum(g, series, candidates[-1])))
        candidates.append(g.math("SQRT", g.div(rest, squares)))
    best, best_err = None, None
    for c in candidates:
        err = g.math("ABSOLUTE", g.sub(g.add(g.mul(g.mul(c, c), squares),
                                              _frac_sum(g, series, c)), m))
        if best is None:
            best, best_err = c, err
            continue
        # Strictly closer wins, as min() keeps the first of equal candidates.
        take = g.math("LESS_THAN", err, best_err)
        best = g.add(best, g.mul(take, g.sub(c, best)))
        best_err = g.min(best_err, err)
    g.link(best, "out.U")
    names = (("S", "target standard deviation, px"), ("S Prev", "previous level's, px"),
             ("T", "pixels per level texel"), ("T Prev", "previous level's"))
    return g.spec(
        f".RTFX Glow Offset {len(series)}", version=1,
        inputs=[socket(n, doc=d) for n, d in names],
        outputs=[socket("U", doc="Tap offset scale, level texels")],
    )


def _glow_offset(g, series, height, t_r, t_p, r):
    size = g.mul(g.param("glow_size"), height)
    s_r = g.mul(size, float(2 ** r))
    s_p = g.mul(size, float(2 ** (r - 1))) if r else 0.0
    key = g.group(_glow_offset_spec(series),
                  {"S": s_r, "S Prev": s_p, "T": t_r, "T Prev": t_p})
    return f"{key}.U"


def _glow_start(g, series, height, h0):
    """The core's :func:`~addon.core.glare.glow_start`: the buffer height halved
    (rounded) while level 0's offset scale would exceed ``GLOW_MAX_U``, at most
    :data:`GLOW_START_STEPS` times."""
    h = h0
    for _ in range(GLOW_START_STEPS):
        u = _glow_offset(g, series, height, g.div(height, h), 1.0, 0)
        halve = g.mul(g.math("GREATER_THAN", h, 1.0), g.math("GREATER_THAN", u, core.GLOW_MAX_U))
        h = g.add(h, g.mul(halve, g.sub(resample.rounded_size(g, g.mul(h, 0.5)), h)))
    return h


def _glow(g, buf, size0, passes):
    """Three levels in a cascade from the glow start: level r continues from level
    r-1's blurred result, averaged down to ``round(start / 2^r)``, with the offset
    scale u_r of :func:`addon.core.glare.glow_offsets` (computed in the nodes from
    the frame height H and the level heights); each level is upsampled onto the
    buffer and weighted."""
    series = core.GLOW_SERIES[:passes]
    height = _frame_size(g)[1]
    w0, h0 = size0
    hg = _glow_start(g, series, height, h0)
    wg = resample.rounded_size(g, g.div(g.mul(w0, hg), h0))
    size = (wg, hg)
    level = resample.area(g, buf, size0, size, GLOW_START_TAPS)
    total = None
    t_p = 1.0
    for r, weight in enumerate(core.GLOW_WEIGHTS[: core.GLOW_LEVELS]):
        if r:
            smaller = tuple(resample.rounded_size(g, g.mul(side, 0.5 ** r)) for side in (wg, hg))
            level = resample.area(g, level, size, smaller, LEVEL_TAPS)
            size = smaller
        t_r = g.div(height, size[1])
        u = _glow_offset(g, series, height, t_r, t_p, r)
        t_p = t_r
        for k in series:
            level = common.kawase_pass(g, level, g.mul(u, k + 0.5))
        img = resample.bilinear(g, level, size, buf, size0)
        total = (common.scale_colour(g, img, weight) if total is None
                 else g.mix(total, img, weight, blend="ADD"))
    return total


def _streak_weights_spec(n):
    """Nested group: the per-channel tap weights of streak pass n,
    a_c^(b s) / sum_s' a_c^(b s') with a_c = a^(1 + Color Shift * SHIFT_c)."""
    g = Graph()
    b = 4 ** (n - 1)
    per_channel = []
    for shift in core.STREAK_SHIFT:
        a_c = g.math("POWER", g.max(1e-6, "in.Streak Length"),
                     g.add(1.0, g.mul("in.Color Shift", shift)))
        taps = [g.math("POWER", a_c, float(b * s)) for s in range(4)]
        norm = g.sum(taps)
        per_channel.append([g.div(t, g.max(1e-12, norm)) for t in taps])
    for s in range(4):
        g.link(g.combine(*(per_channel[c][s] for c in range(3)), 1.0), f"out.W{s}")
    return g.spec(
        f".RTFX Streak Weights {n}", version=1,
        inputs=[socket("Streak Length"), socket("Color Shift")],
        outputs=[socket(f"W{s}", "RGBA") for s in range(4)],
    )


def _streak_weights(g, n):
    """Per-channel tap weights (colour refs) of pass n."""
    key = g.group(_streak_weights_spec(n),
                  {"Streak Length": g.param("streak_length"), "Color Shift": g.param("color_shift")})
    return [f"{key}.W{s}" for s in range(4)]


STREAK_PASS = ".RTFX Streak Pass"


def _streak_pass_spec():
    """One streak pass: sum of four taps at s * (X, Y) texels, s = 0..3, each times
    its per-channel weight (black outside the buffer)."""
    g = Graph()
    acc = common.scale_colour(g, "in.Image", "in.W0")
    for s in range(1, 4):
        tap = g.translate("in.Image", g.mul("in.X", float(s)), g.mul("in.Y", float(s)),
                          extension="CLIP")
        acc = g.vmath("ADD", acc, common.scale_colour(g, tap, f"in.W{s}"))
    g.link(acc, "out.Image")
    weights = [socket(f"W{s}", "RGBA", default=(0.25, 0.25, 0.25, 1.0),
                      doc=f"Weight of tap {s} per channel") for s in range(4)]
    return g.spec(
        STREAK_PASS, version=2,
        inputs=[socket("Image", "RGBA"), socket("X", doc="Tap spacing, texels"),
                socket("Y", doc="Tap spacing, texels"), *weights],
        outputs=[socket("Image", "RGBA")],
    )


def _star_source(g, buf, size0):
    """The buffer as the core's star reads it: averaged to
    :data:`~addon.core.glare.STREAK_STEPS` rows where it is taller (at most one
    texel per streak step). Returns (source, its size)."""
    w0, h0 = size0
    taller = g.math("GREATER_THAN", h0, float(core.STREAK_STEPS))
    hs = g.min(h0, float(core.STREAK_STEPS))
    narrow = resample.rounded_size(g, g.div(g.mul(w0, float(core.STREAK_STEPS)), h0))
    ws = g.add(w0, g.mul(taller, g.sub(narrow, w0)))
    return resample.area(g, buf, size0, (ws, hs), STAR_TAPS), (ws, hs)


def _streaks(g, buf, size0, built):
    # Whole directions in [0, built]: the socket's range, also for values set from
    # Python (which Blender does not clamp); 0 lights none.
    lit_count = g.min(float(built), g.max(0.0, g.math("ROUND", g.param("streaks"))))
    count = g.max(1.0, lit_count)
    weights = [_streak_weights(g, n) for n in range(1, core.STREAK_PASSES + 1)]
    src, size = _star_source(g, buf, size0)
    # A step is 1/STREAK_STEPS of the frame height: hs / STREAK_STEPS texels.
    step = g.div(size[1], float(core.STREAK_STEPS))
    sub = _streak_pass_spec()
    star = None
    for j in range(built):
        angle = g.math("RADIANS", g.add(g.param("streak_angle"), g.mul(g.div(360.0, count), j)))
        cos = g.mul(g.math("COSINE", angle), step)
        sin = g.mul(g.math("SINE", angle), step)
        img = src
        for n in range(1, core.STREAK_PASSES + 1):
            b = float(4 ** (n - 1))
            inputs = {"Image": img, "X": g.mul(cos, b), "Y": g.mul(sin, b)}
            inputs.update({f"W{s}": weights[n - 1][s] for s in range(4)})
            img = f"{g.group(sub, inputs)}.Image"
        lit = g.mul(g.div(g.math("LESS_THAN", float(j), lit_count), count),
                    g.param("streak_strength"))
        star = (common.scale_colour(g, img, g.combine(lit, lit, lit, 1.0)) if star is None
                else g.mix(star, img, lit, blend="ADD"))
    return resample.bilinear(g, star, size, buf, size0)


def _composite(g, glare, size0, rgb):
    """Outputs: the glare on the frame's grid, and Image + Strength * Glare."""
    # The clean image is finite and on the frame's grid (0 * rgb + glare). Sizes are
    # read from the group input: a size taken from rgb would store rgb at full
    # resolution instead of leaving it to the per-pixel operations that use it.
    frame = resample.magnify_onto(g, rgb, glare, size0, _frame_size(g))
    g.link(frame, "out.Glare")
    common.add_strength(g, frame, rgb)


def spec(*, streaks=4, glow_passes=5, taps=10):
    g = Graph(effect=core.EFFECT)
    bright, rgb = _bright_pass(g)
    buf, size0 = _buffer(g, bright, taps)
    glare = _glow(g, buf, size0, glow_passes)
    if streaks:
        glare = g.mix(glare, _streaks(g, buf, size0, streaks), 1.0, blend="ADD")
    _composite(g, glare, size0, rgb)
    return g.spec(
        NAME, version=VERSION, inputs=_inputs(streaks, taps),
        outputs=[socket("Image", "RGBA", doc="Image + Strength * Glare"),
                 socket("Glare", "RGBA", doc="The glare alone")],
        meta={"passes": fed_by_passes(core.EFFECT), "variant":
              {"streaks": streaks, "glow_passes": glow_passes, "taps": taps}},
    )


def fixed_part_spec(*, taps=10):
    """The group without glow or streaks (the glare is the buffer itself): bright
    pass, buffer, upscale and composite, the part whose cost does not depend on
    the glare's shape. The node benchmark measures it beside the whole group."""
    g = Graph(effect=core.EFFECT)
    bright, rgb = _bright_pass(g)
    buf, size0 = _buffer(g, bright, taps)
    _composite(g, buf, size0, rgb)
    return g.spec(
        f"{NAME} fixed part", version=VERSION, inputs=_inputs(0, taps),
        outputs=[socket("Image", "RGBA"), socket("Glare", "RGBA")],
    )


def _inputs(streaks, taps):
    # The Streaks socket stops at the branches built (none without streaks); Buffer
    # Size at the smallest the build's taps cover.
    p = core.EFFECT.param("streaks")
    b = core.EFFECT.param("buffer_size")
    low = max(b.min, smallest_buffer(taps))
    return interface(core.EFFECT, streaks=param_socket(
        p, default=min(p.default, streaks), low=0, high=streaks,
        doc=p.describe(extra=f"this build has {streaks} streak branches")),
        buffer_size=param_socket(
        b, default=max(b.default, low), low=low,
        doc=b.describe(low=low, extra="a smaller Buffer Size needs a group built for it")))
