"""RTFX Glare: the step-by-step recipe of :mod:`addon.core.glare` as nodes (the recipe,
one step per part of the group: ``docs/effects/glare.md``).

Structure that depends on settings (the variant): whether streak branches are
built (``streaks`` 0 builds none; any other value builds one branch per direction
the Streaks socket allows, :data:`MAX_STREAKS`), how many glow passes
(``glow_passes``) and how many exact halvings shrink the frame to the glare buffer
(``halvings``, from ``buffer_size``: a Buffer Size below 1/2^halvings is finished
with one bilinear scale). Every value of the Streaks socket does what the core does
with it: it lights that many branches, spread evenly, each 1/Streaks of the star,
and switches the others off (values beyond the socket's range, which Python can
set, are clamped to it).
"""

import math

from ...core import glare as core
from ..graph import Graph, fed_by_passes, interface, param_socket, socket
from . import common

NAME = core.EFFECT.group
VERSION = 13

#: Streak branches built when the group has streaks: the most the parameter allows.
MAX_STREAKS = core.EFFECT.param("streaks").max


def variant(**settings):
    """The structure for these settings (the rows marked ``variant``; missing ones
    take their defaults, other settings are ignored)."""
    s = {name: settings.get(name, core.EFFECT.param(name).default)
         for name in core.EFFECT.variant_settings()}
    halvings = max(0, int(math.floor(math.log2(1.0 / max(s["buffer_size"], 1e-3)) + 1e-9)))
    return {"streaks": MAX_STREAKS if int(s["streaks"]) else 0,
            "glow_passes": int(s["glow_passes"]), "halvings": min(halvings, 6)}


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


def _buffer(g, bright, halvings):
    """Exact 2x2 box halvings, then one bilinear resize to round(H * Buffer Size)."""
    small = common.halve(g, bright, halvings)
    small = common.resize(g, small, common.size_of(g, g.param("image"), g.param("buffer_size"), even=True))
    # The core clamps the area average: negative channels to 0, at most 65504.
    return g.vmath("MINIMUM", (65504.0,) * 3, g.vmath("MAXIMUM", (0.0,) * 3, small))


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


def _glow(g, buf, passes):
    """Three levels in a cascade: level r continues from level r-1's blurred
    result, scaled down to h0 / 2^r, with the offset scale u_r of
    :func:`addon.core.glare.glow_offsets` (computed in the nodes from the frame
    height H and the level heights)."""
    series = core.GLOW_SERIES[:passes]
    height = common.to_pixels(g, 1.0, g.param("image"))
    total = None
    level = buf
    w0, h0 = common.size_of(g, buf)
    t_p = 1.0
    for r, weight in enumerate(core.GLOW_WEIGHTS[: core.GLOW_LEVELS]):
        if r:
            level = common.resize(g, level, common.size_of(g, buf, 0.5 ** r, even=True))
        t_r = g.div(height, g.max(1.0, common.to_pixels(g, 1.0, level)))
        u = _glow_offset(g, series, height, t_r, t_p, r)
        t_p = t_r
        for k in series:
            level = common.kawase_pass(g, level, g.mul(u, k + 0.5))
        img = common.magnify(g, level, (w0, h0)) if r else level
        if total is None:
            total = common.scale_colour(g, common.onto(g, buf, img), weight)
        else:
            total = g.mix(total, img, weight, blend="ADD")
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


def _streaks(g, buf, built):
    # Whole directions in [0, built]: the socket's range, also for values set from
    # Python (which Blender does not clamp); 0 lights none.
    lit_count = g.min(float(built), g.max(0.0, g.math("ROUND", g.param("streaks"))))
    count = g.max(1.0, lit_count)
    weights = [_streak_weights(g, n) for n in range(1, core.STREAK_PASSES + 1)]
    # A step is 1/STREAK_STEPS of the frame height: h0 / STREAK_STEPS buffer texels.
    step = g.div(common.to_pixels(g, 1.0, buf), float(core.STREAK_STEPS))
    sub = _streak_pass_spec()
    star = None
    for j in range(built):
        angle = g.math("RADIANS", g.add(g.param("streak_angle"), g.mul(g.div(360.0, count), j)))
        cos = g.mul(g.math("COSINE", angle), step)
        sin = g.mul(g.math("SINE", angle), step)
        img = buf
        for n in range(1, core.STREAK_PASSES + 1):
            b = float(4 ** (n - 1))
            inputs = {"Image": img, "X": g.mul(cos, b), "Y": g.mul(sin, b)}
            inputs.update({f"W{s}": weights[n - 1][s] for s in range(4)})
            img = f"{g.group(sub, inputs)}.Image"
        lit = g.mul(g.div(g.math("LESS_THAN", float(j), lit_count), count),
                    g.param("streak_strength"))
        star = (common.scale_colour(g, img, g.combine(lit, lit, lit, 1.0)) if star is None
                else g.mix(star, img, lit, blend="ADD"))
    return star


def _composite(g, glare, rgb):
    """Outputs: the glare on the frame's grid, and Image + Strength * Glare."""
    # The clean image is finite and on the frame's grid (0 * rgb + glare). Sizes are
    # read from the group input: a size taken from rgb would store rgb at full
    # resolution instead of leaving it to the per-pixel operations that use it.
    frame_size = common.size_of(g, g.param("image"))
    frame = common.onto(g, rgb, common.magnify(g, glare, frame_size))
    g.link(frame, "out.Glare")
    common.add_strength(g, frame, rgb)


def spec(*, streaks=4, glow_passes=5, halvings=2):
    g = Graph(effect=core.EFFECT)
    bright, rgb = _bright_pass(g)
    buf = _buffer(g, bright, halvings)
    glare = _glow(g, buf, glow_passes)
    if streaks:
        glare = g.mix(glare, _streaks(g, buf, streaks), 1.0, blend="ADD")
    _composite(g, glare, rgb)
    return g.spec(
        NAME, version=VERSION, inputs=_inputs(streaks),
        outputs=[socket("Image", "RGBA", doc="Image + Strength * Glare"),
                 socket("Glare", "RGBA", doc="The glare alone")],
        meta={"passes": fed_by_passes(core.EFFECT), "variant":
              {"streaks": streaks, "glow_passes": glow_passes, "halvings": halvings}},
    )


def fixed_part_spec(*, halvings=2):
    """The group without glow or streaks (the glare is the buffer itself): bright
    pass, buffer, upscale and composite, the part whose cost does not depend on
    the glare's shape. The node benchmark measures it beside the whole group."""
    g = Graph(effect=core.EFFECT)
    bright, rgb = _bright_pass(g)
    _composite(g, _buffer(g, bright, halvings), rgb)
    return g.spec(
        f"{NAME} fixed part", version=VERSION, inputs=_inputs(0),
        outputs=[socket("Image", "RGBA"), socket("Glare", "RGBA")],
    )


def _inputs(streaks):
    # The Streaks socket stops at the branches built (none without streaks).
    p = core.EFFECT.param("streaks")
    return interface(core.EFFECT, streaks=param_socket(
        p, default=min(p.default, streaks), low=0, high=streaks,
        doc=p.describe(extra=f"this build has {streaks} streak branches")))
