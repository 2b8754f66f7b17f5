"""Glare: parameter table, glow passes and their variance, streak weights and
directions, the fast path against the exact FFT reference, resolution independence,
afterimages and hard inputs."""

import math

import numpy as np
import pytest

from addon.core import glare as gl
from addon.core import hdr_alpha
from addon.core import image as im

#: Float32 round-off on sums of a few hundred thousand positive values.
SUM_TOL = 1e-5
#: Required tolerances: impulse variance within 1 %, composed streak weights 1e-6.
VARIANCE_TOL = 0.01
STREAK_TOL = 1e-6
#: Glow (and glow + 4 streaks) against the exact reference on the test scene at
#: 960x540; measured 51.2 dB (glow) and 49.7 dB (glare).
GLOW_PSNR_DB = 49.0
GLARE_PSNR_DB = 47.0
#: The star alone (4 streaks at 0 and 30 degrees): measured 48.2 and 48.1 dB.
STAR_PSNR_DB = 46.0
#: Glow at Buffer Size 1 (the cascade starts one halving lower): measured 48.9 dB;
#: 46.2 dB when it does not.
BIG_BUFFER_PSNR_DB = 47.5
#: Radius of each glow level through the whole fast path; measured within 1.1 %.
SIGMA_TOL = 0.02
#: Resolution independence: the glare of the same scene at 960x540 and 1920x1080,
#: both area-averaged to 240x135 (the smaller render's glare buffer, the finest
#: detail a glare has): relative L1 measured 4.6 % (glow + 4 streaks), largest
#: difference 10 % of the peak. Blender's own Bloom differs by 139 % in L1.
RES_L1 = 0.06
RES_PEAK = 0.13



def scene(h, w, ss=4):
    """A dim gradient with four HDR discs placed in frame-relative coordinates (disc
    coverage supersampled ``ss`` x ``ss`` per pixel), so every resolution renders
    the same picture."""
    y = (np.arange(h, dtype=np.float32) + 0.5) / h
    x = (np.arange(w, dtype=np.float32) + 0.5) / w
    img = np.empty((h, w, 3), np.float32)
    img[..., 0] = 0.3 + 0.2 * x[None, :]
    img[..., 1] = 0.3 + 0.2 * y[:, None]
    img[..., 2] = 0.4
    sub = (np.arange(ss, dtype=np.float32) + 0.5) / ss
    for cx, cy, r, v in [(0.3, 0.4, 0.01, 40), (0.7, 0.6, 0.006, 200), (0.5, 0.2, 0.03, 5),
                         (0.9, 0.9, 0.02, 20)]:
        r0, r1 = int((cy - r) * h) - 1, int((cy + r) * h) + 2
        c0, c1 = int((cx - r * h / w) * w) - 1, int((cx + r * h / w) * w) + 2
        yy = (np.arange(r0, r1)[:, None] + sub[None, :]).reshape(-1) / h
        xx = (np.arange(c0, c1)[:, None] + sub[None, :]).reshape(-1) / w
        inside = np.hypot((xx[None, :] - cx) * w / h, yy[:, None] - cy) < r
        cover = inside.reshape(r1 - r0, ss, c1 - c0, ss).mean(axis=(1, 3))[..., None]
        img[r0:r1, c0:c1] = img[r0:r1, c0:c1] * (1 - cover) + v * cover
    return img


def psnr(a, ref):
    """PSNR in dB with the reference's peak as the signal."""
    mse = float(np.mean((a.astype(np.float64) - ref) ** 2))
    return 10.0 * math.log10(float(ref.max()) ** 2 / mse)


def moments(resp):
    """(mean, variance) along rows and columns of a non-negative ``(h, w)`` array."""
    r = resp.astype(np.float64)
    tot = r.sum()
    out = []
    for axis in (1, 0):
        prof = r.sum(axis)
        pos = np.arange(prof.size)
        mean = (prof * pos).sum() / tot
        out.append((mean, (prof * (pos - mean) ** 2).sum() / tot))
    return out


def chw_impulse(h, w, y, x, channels=3):
    buf = np.zeros((channels, h, w), np.float32)
    buf[:, y, x] = 1.0
    return buf


@pytest.fixture(scope="module")
def scene1080():
    return scene(1080, 1920)


@pytest.fixture(scope="module")
def scene540(scene1080):
    # The same picture at half the resolution, as a renderer would give it.
    return im.area_downsample(scene1080, 540, 960)


# ---------------------------------------------------------------- parameter table


def test_effect_declares_its_choices_and_passes():
    assert gl.EFFECT.param("streaks").choices == (0, 2, 4, 6, 8)
    assert gl.EFFECT.strength == "strength"
    assert "glare_weight" not in gl.EFFECT.needs(gl.EFFECT.defaults())
    assert "glare_weight" in gl.EFFECT.needs(gl.EFFECT.settings({"weight_source": "aov"}))


def test_settings_are_validated_with_named_errors(scene540):
    img = scene540[:20, :20]
    for key, bad in [("streaks", 3), ("buffer_size", 0.0), ("streak_length", 1.5),
                     ("glow_passes", 0), ("strength", -1.0), ("weight_source", "depth"),
                     ("afterimage", 1.0)]:
        with pytest.raises(ValueError, match=key):
            gl.glare(img, **{key: bad})
    with pytest.raises(ValueError, match="unknown setting"):
        gl.apply(img, {}, radius=3)


@pytest.mark.parametrize(
    "source, shape",
    [(src, shp) for src in ("image", "aov", "alpha") for shp in ((70, 90, 4), (72, 88, 4))]
    + [("image", (72, 88, 3)), ("aov", (72, 88, 3))],
)
@pytest.mark.parametrize(
    "settings",
    [{}, {"alpha_bias": 0.3}, {"alpha_bias": -0.3}, {"threshold": 0.7},
     {"alpha_scale": 2.0, "threshold": 0.2, "alpha_bias": 0.1}],
)
def test_fast_bright_buffer_is_the_shrunk_exact_bright_pass(source, shape, settings):
    # The fast path folds the bright pass into one gain per pixel, band by band,
    # and shrinks at once (whole and fractional factors); for non-negative colour
    # that is exactly the area average of the exact bright pass.
    rng = np.random.default_rng(13)
    img = rng.random(shape, dtype=np.float32) * 5
    weight = (rng.random(shape[:2], dtype=np.float32) - 0.2) * 3
    s = gl.EFFECT.settings(dict(settings, weight_source=source))
    wt = weight if source == "aov" else None
    exact = im.area_downsample(gl.bright(img, glare_weight=wt, **s), 18, 22)
    fast = gl._hwc(gl._bright_buffer(img, gl._weight_from(img, wt, source), s, 18, 22))
    np.testing.assert_allclose(fast, exact, rtol=1e-5, atol=1e-6 * exact.max())


def test_excess_weight_shortcut_is_the_formula_bit_for_bit():
    # 1 - 1/max(lum, 1) against max(1 - 1/max(lum, EPS), 0): every 97th float32
    # from 0 to 2 (all of [EPS, 1), where the shortcut relies on rounding), and
    # the edges.
    lum = np.arange(0, 0x40000000, 97, dtype=np.uint32).view(np.float32)
    lum = np.concatenate([lum, np.float32([-0.0, -3.0, 1.0, 65504.0, np.nextafter(1, 0)])])
    eps = np.float32(hdr_alpha.EPS)
    formula = np.maximum(np.float32(1) - np.float32(1) / np.maximum(lum, eps), np.float32(0))
    got = gl._excess(lum.copy())
    np.testing.assert_array_equal(got.view(np.uint32), formula.view(np.uint32))


# ---------------------------------------------------------------- glow


@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_glow_pass_at_half_texel_offsets_is_the_talks_pass(k):
    rng = np.random.default_rng(11)
    img = rng.random((13, 17, 3), dtype=np.float32)
    fast = gl._hwc(gl.glow_pass(gl._chw(img), k + 0.5))
    np.testing.assert_allclose(fast, im.kawase_pass(img, k, edge="clamp"), atol=1e-6)


@pytest.mark.parametrize("u", [1.0, 0.5, 1.3, 2.2])
def test_glow_impulse_variance_and_energy(u):
    series = gl.GLOW_SERIES[:5]
    buf = chw_impulse(91, 91, 45, 45, channels=1)
    for k in series:
        buf = gl.glow_pass(buf, (k + 0.5) * u)
    assert buf.sum() == pytest.approx(1.0, abs=SUM_TOL)  # energy conserved
    (my, vy), (mx, vx) = moments(buf[0])
    expect = gl.glow_variance(series, u)
    assert vy == pytest.approx(expect, rel=VARIANCE_TOL)
    assert vx == pytest.approx(expect, rel=VARIANCE_TOL)
    assert (my, mx) == (pytest.approx(45.0, abs=1e-6), pytest.approx(45.0, abs=1e-6))
    if u == 1.0:
        assert expect == sum(k * k + k + 0.5 for k in series) == 28.5


@pytest.mark.parametrize("shape", [(1, 270, 480), (3, 17, 9), (1, 1, 1), (2, 2, 3), (1, 5, 40)])
@pytest.mark.parametrize("u", [1.007, 0.87, 1.0, 0.0, 2.3])
def test_glow_passes_on_margined_buffers_are_the_chained_glow_passes(shape, u):
    # The fast series (flat runs of buffers with an edge-repeating margin) does
    # the sums of glow_pass after glow_pass, bit for bit.
    buf = np.random.default_rng(4).random(shape, dtype=np.float32) * 9
    series = gl.GLOW_SERIES[:5]
    chained = buf
    for k in series:
        chained = gl.glow_pass(chained, (k + 0.5) * u)
    np.testing.assert_array_equal(gl._glow_passes(buf, series, u), chained)


def test_glow_passes_never_compute_on_leftover_memory(monkeypatch):
    # A fresh buffer holds whatever memory held before (here +inf and -inf, whose
    # sum warns): the passes must give the same sums without ever adding it.
    import warnings

    real = np.empty_like

    def leftover(a, *args, **kwargs):
        out = real(a, *args, **kwargs)
        out.reshape(-1)[0::2] = np.inf
        out.reshape(-1)[1::2] = -np.inf
        return out

    buf = np.random.default_rng(6).random((3, 40, 56), dtype=np.float32) * 9
    series = gl.GLOW_SERIES[:5]
    chained = buf
    for k in series:
        chained = gl.glow_pass(chained, (k + 0.5) * 2.3)
    monkeypatch.setattr(np, "empty_like", leftover)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        got = gl._glow_passes(buf, series, 2.3)
    np.testing.assert_array_equal(got, chained)


def test_glow_offsets_at_the_classic_setting():
    # 1080 rows, quarter buffer, Glow Size 0.02: sigma 21.6 px = 5.4 texels, which
    # the classic series gives with u just above 1 (minus the resampling blur).
    u, h_r = gl.glow_offsets(1080, 270, 0, 0.02, 5)
    assert h_r == 270 and u == pytest.approx(0.02 * 270 / math.sqrt(28.5), rel=0.01)
    # Later levels add the missing variance only: (2^2 - 1) times level 0's.
    for level in (1, 2):
        u2, h2 = gl.glow_offsets(1080, 270, level, 0.02, 5)
        assert h2 == round(270 / 2**level) and u2 == pytest.approx(u * math.sqrt(3) / 2, rel=0.02)
    assert gl.glow_offsets(1080, 270, 0, 0.0, 5)[0] == 0.0


@pytest.mark.parametrize("level", [0, 1, 2])
def test_each_glow_level_has_its_target_radius(level, monkeypatch):
    # At 540 rows u is about 0.5: the taps are fractional and the radius rests on
    # the refined offsets. The impulse response of one level through the whole fast
    # path (bright pass, shrink, cascade, upsample) has sigma = 0.02 * 540 * 2^level.
    monkeypatch.setattr(gl, "GLOW_WEIGHTS", tuple(float(r == level) for r in range(3)))
    h, w = 540, 960
    img = np.zeros((h, w, 3), np.float32)
    img[h // 2, w // 2] = 1000.0
    _, out = gl.glare(img, streaks=0)
    (_, vy), (_, vx) = moments(out[..., 1])
    target = 0.02 * h * 2**level
    assert math.sqrt(vy) == pytest.approx(target, rel=SIGMA_TOL)
    assert math.sqrt(vx) == pytest.approx(target, rel=SIGMA_TOL)


def test_glow_matches_exact_reference(scene540):
    s = gl.EFFECT.settings({"streaks": 0})
    _, fast = gl.glare(scene540, **s)
    ref = gl.glow_reference(scene540, **s)
    print(f"glow PSNR {psnr(fast, ref):.2f} dB")
    assert psnr(fast, ref) >= GLOW_PSNR_DB
    # Both integrate to the bright pass (the fast path loses only what leaves the
    # frame, the reference extends the edge).
    total = gl.bright(scene540).sum(axis=(0, 1))
    np.testing.assert_allclose(fast.sum(axis=(0, 1)), total, rtol=0.02)
    np.testing.assert_allclose(ref.sum(axis=(0, 1)), total, rtol=0.02)


def test_large_glare_buffer_starts_the_glow_lower(scene540):
    # Buffer Size 1 at 540 rows would need u = 2: every other texel skipped.
    assert gl.glow_start(540, 540, 0.02, 5) == 270
    assert gl.glow_start(1080, 270, 0.02, 5) == 270  # the default needs nothing
    s = gl.EFFECT.settings({"streaks": 0, "buffer_size": 1.0})
    _, fast = gl.glare(scene540, **s)
    assert psnr(fast, gl.glow_reference(scene540, **s)) >= BIG_BUFFER_PSNR_DB


def test_glow_kernel_is_normalised_sum_of_gaussians():
    k = gl.glow_kernel(100, glow_size=0.02)
    assert k.sum() == pytest.approx(1.0, abs=1e-12)
    c = k.shape[0] // 2
    prof = k.sum(axis=0)
    x = np.arange(k.shape[0]) - c
    expect = sum(w * (0.02 * 100 * 2**r) ** 2 for r, w in enumerate(gl.GLOW_WEIGHTS))
    assert (prof * x * x).sum() == pytest.approx(expect, rel=0.01)


# ---------------------------------------------------------------- streaks


@pytest.mark.parametrize("a", [0.9, 0.5, 0.97, 1.0])
@pytest.mark.parametrize("passes", [1, 2, 3, 4])
def test_composed_streak_weights_are_a_to_the_x(a, passes):
    kernel = gl.streak_composed(a, passes)
    x = np.arange(4**passes)
    ideal = a**x / (a**x).sum()
    np.testing.assert_allclose(kernel, ideal, atol=STREAK_TOL, rtol=0)
    np.testing.assert_allclose(gl.streak_weights(a, passes).sum(axis=1), 1.0, atol=1e-12)


def test_streak_weights_edge_attenuations():
    np.testing.assert_array_equal(gl.streak_composed(0.0, 2), np.eye(16)[0])
    np.testing.assert_allclose(gl.streak_composed(1.0, 2), 1 / 16)
    with pytest.raises(ValueError, match="a"):
        gl.streak_weights(1.2)


def test_streak_impulse_along_x_is_the_composed_kernel():
    buf = chw_impulse(9, 80, 4, 3)
    att = (0.9, 0.8, 0.7)
    out = gl.streak(buf, direction=(1.0, 0.0), attenuation=att, passes=3, step=1.0)
    for c, a in enumerate(att):
        np.testing.assert_allclose(out[c, 4, 3:67], gl.streak_composed(a, 3), atol=STREAK_TOL)
        assert out[c].sum() == pytest.approx(1.0, abs=SUM_TOL)
    assert out[:, 4, :3].max() == 0.0 and out[:, :4].max() == 0.0  # only along +x


#: Streaks along the axes at whole steps sum their geometric taps by doubling
#: (two partial sums) instead of one by one: float32 rounding of the plain sum.
DOUBLING_RTOL = 2e-6


def _streak_taps_float64(buf, direction, attenuation, step):
    # Plain sums of the four taps per pass, in float64, black outside the buffer.
    x = buf.astype(np.float64)
    _, h, w = x.shape
    rows = np.stack([gl.streak_weights(a) for a in attenuation], axis=1)  # (N, C, 4)
    for n, weights in enumerate(rows):
        b = 4**n * step
        out = np.zeros_like(x)
        for tap in range(4):
            oy, ox = round(-tap * b * direction[1]), round(-tap * b * direction[0])
            y0, y1, x0, x1 = max(0, -oy), min(h, h - oy), max(0, -ox), min(w, w - ox)
            if y0 < y1 and x0 < x1:
                src = x[:, y0 + oy : y1 + oy, x0 + ox : x1 + ox]
                out[:, y0:y1, x0:x1] += weights[:, tap, None, None] * src
        x = out
    return x


@pytest.mark.parametrize("direction", [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)])
@pytest.mark.parametrize("step", [1.0, 2.0])
def test_streaks_at_whole_steps_are_the_plain_tap_sums(direction, step):
    rng = np.random.default_rng(21)
    buf = rng.random((3, 40, 150), dtype=np.float32) ** 8 * 50  # a few bright texels
    att = (0.95, 0.9, 0.7)
    got = gl.streak(buf, direction=direction, attenuation=att, step=step)
    ref = _streak_taps_float64(buf, direction, att, step)
    np.testing.assert_allclose(got, ref, rtol=DOUBLING_RTOL, atol=1e-7 * ref.max())


def test_streak_direction_up_is_increasing_rows():
    buf = chw_impulse(40, 9, 2, 4, channels=1)
    out = gl.streak(buf, direction=(0.0, 1.0), attenuation=(0.8,), passes=2)
    np.testing.assert_allclose(out[0, 2:18, 4], gl.streak_composed(0.8, 2), atol=STREAK_TOL)


@pytest.mark.parametrize("angle", [30.0, 137.0, -60.0])
def test_streak_at_any_angle_keeps_energy_and_direction(angle):
    h = w = 161
    buf = chw_impulse(h, w, 80, 80, channels=1)
    t = math.radians(angle)
    a, step = 0.9, 0.75
    out = gl.streak(buf, direction=(math.cos(t), math.sin(t)), attenuation=(a,), passes=3,
                    step=step)
    assert out.sum() == pytest.approx(1.0, abs=SUM_TOL)
    (my, _), (mx, _) = moments(out[0])
    k = gl.streak_composed(a, 3)
    mean = (k * np.arange(k.size)).sum() * step  # expected distance in texels
    assert mx - 80 == pytest.approx(mean * math.cos(t), abs=0.01 * mean)
    assert my - 80 == pytest.approx(mean * math.sin(t), abs=0.01 * mean)


@pytest.mark.parametrize("buffer", [0.25, 1.0])
def test_streaks_are_continuous_at_any_buffer_size(buffer):
    # A tall glare buffer (540 rows here) would need taps two texels apart per step
    # (a dotted streak: zeros between the taps); the star is built at 270 rows.
    img = np.zeros((540, 960, 3), np.float32)
    img[270, 300] = 5000.0
    _, out = gl.glare(img, streaks=2, buffer_size=buffer, glow_size=0.0)
    row = out[270, 310:420, 1]  # along the +x streak, before it ends
    ratio = row[1:] / row[:-1]
    # a = 0.92 per step of 2 px: 0.959 per pixel, smoothly.
    np.testing.assert_allclose(ratio, 0.92**0.5, atol=0.01)


def test_color_shift_makes_red_reach_further_than_blue():
    att = gl.channel_attenuation(0.9, 1.0)
    assert att[0] > att[1] == 0.9 > att[2]
    buf = chw_impulse(5, 80, 2, 2)
    out = gl.streak(buf, direction=(1.0, 0.0), attenuation=att)
    reach = [(out[c, 2] * np.arange(80)).sum() / out[c, 2].sum() for c in range(3)]
    assert reach[0] > reach[1] > reach[2]


def test_streak_directions_are_evenly_spread():
    dirs = gl.streak_directions(6, 10.0)
    assert len(dirs) == 6
    angles = sorted(math.degrees(math.atan2(dy, dx)) % 360 for dx, dy in dirs)
    np.testing.assert_allclose(np.diff(angles), 60.0, atol=1e-9)
    assert angles[0] == pytest.approx(10.0)


def test_streak_kernel_is_the_a_to_the_x_line():
    height, a = 270, 0.9  # one step = 1 px
    k = gl.streak_kernel(height, streaks=2, streak_angle=0.0, streak_length=a, color_shift=0.0)
    assert k.shape[0] == 3
    np.testing.assert_allclose(k.sum(axis=(1, 2)), 1.0, atol=1e-9)
    c = k.shape[1] // 2
    row = k[1, c]  # both directions lie on the centre row
    x = np.arange(1, 40)
    np.testing.assert_allclose(row[c + x] / row[c + 1], a ** (x - 1), rtol=1e-6)
    np.testing.assert_allclose(row[c - x], row[c + x], rtol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 30.0])
def test_star_matches_exact_reference(scene540, angle):
    s = gl.EFFECT.settings({"streak_angle": angle})
    buf = gl._bright_buffer(scene540, None, s, 135, 240)
    star = gl._upsample(gl._star_buffer(buf, s), 540, 960)
    ref = gl.streak_reference(scene540, **s)
    assert psnr(star, ref) >= STAR_PSNR_DB
    assert star.sum() == pytest.approx(ref.sum(), rel=0.01)


def test_glare_matches_exact_reference(scene540):
    _, fast = gl.glare(scene540)
    _, ref = gl.reference(scene540)
    print(f"glare PSNR {psnr(fast, ref):.2f} dB")
    assert psnr(fast, ref) >= GLARE_PSNR_DB


# ---------------------------------------------------------------- composite


def test_composite_is_image_plus_strength_times_glare(scene540):
    img = np.concatenate([scene540, np.full(scene540.shape[:2] + (1,), 0.25, np.float32)], 2)
    before = img.copy()
    comp, glare_only = gl.glare(img, strength=0.7, streaks=2, streak_angle=33.0)
    np.testing.assert_allclose(comp[..., :3], img[..., :3] + 0.7 * glare_only, atol=1e-5)
    np.testing.assert_array_equal(comp[..., 3], 0.25)  # alpha passes through
    np.testing.assert_array_equal(img, before)  # input untouched
    applied = gl.apply(img, {}, strength=0.7, streaks=2, streak_angle=33.0)
    np.testing.assert_allclose(applied, comp, atol=1e-5)


@pytest.mark.parametrize(
    "small, size",
    [((270, 480), (1080, 1920)), ((18, 22), (70, 90)), ((1, 1), (5, 7)), ((3, 2), (3, 2)),
     ((7, 9), (1000, 33)), ((40, 5), (41, 5))],
)
@pytest.mark.parametrize("channels", [3, 4])
def test_upsample_is_the_bilinear_upsample_bit_for_bit(small, size, channels, monkeypatch):
    # The fused full-resolution upsample (runs of rows reading the same buffer
    # rows, widened band by band) does the sums of bilinear_upsample, width first,
    # and the composite adds the frame before the vertical step, for any band.
    monkeypatch.setattr(gl, "UP_BAND", 3)
    monkeypatch.setattr(gl, "UP_CHUNK_BYTES", 1)
    rng = np.random.default_rng(8)
    buf = rng.random((3,) + small, dtype=np.float32) * 10
    base = rng.random(size + (channels,), dtype=np.float32)
    scaled = gl._hwc(buf) * np.float32(0.7)
    up = im.bilinear_upsample(scaled, *size)
    np.testing.assert_array_equal(gl._upsample(buf, *size, scale=0.7), up)
    comp = gl._upsample(buf, *size, base=base, scale=0.7, out=np.empty_like(base))
    np.testing.assert_allclose(comp[..., :3], base[..., :3] + up, rtol=1e-6)
    if channels == 4:
        np.testing.assert_array_equal(comp[..., 3], base[..., 3])
    # The order of the sums: (a[i0] + base) + frac * (a[i0 + 1] - a[i0]).
    wide = im.bilinear_upsample(scaled, small[0], size[1])
    i0, i1, frac = im.bilinear_taps(small[0], size[0])
    step = (wide[i1] - wide[i0]) * frac.astype(np.float32)[:, None, None]
    np.testing.assert_array_equal(comp[..., :3], (wide[i0] + base[..., :3]) + step)


#: The glow cascade and the star's 270-row buffer resample channel-first with
#: a few area taps per output instead of image.area_downsample's matrix product
#: (the same weights, summed in another order): within float32 rounding.
AREA_RTOL = 1e-6


@pytest.mark.parametrize("small, size", [((270, 480), (135, 240)), ((135, 240), (68, 120)),
                                         ((300, 500), (270, 450)), ((7, 5), (1, 1)), ((4, 4), (4, 4))])
def test_channel_first_resamples_match_the_image_ones(small, size):
    rng = np.random.default_rng(11)
    buf = rng.random((3,) + small, dtype=np.float32) * 100
    down = gl._area_planes(buf, *size)
    ref = gl._chw(im.area_downsample(gl._hwc(buf), *size))
    factors = [n // m if n % m == 0 else 3 for n, m in zip(small, size, strict=True)]
    if all(f & (f - 1) == 0 for f in factors):
        # Whole power-of-two factors (the halvings of the cascade): the same sums,
        # times 1/f where the mean divides by f, exactly.
        np.testing.assert_array_equal(down, ref)
    np.testing.assert_allclose(down, ref, rtol=AREA_RTOL)
    up = gl._bilinear_planes(down, *small)
    np.testing.assert_array_equal(up, gl._chw(im.bilinear_upsample(gl._hwc(down), *small)))


def test_star_canvases_give_each_streak_alone(scene540):
    # The star reuses one set of canvases per channel for every direction: each
    # direction's streak must be what streak() gives on its own.
    s = gl.EFFECT.settings({"streaks": 6, "streak_angle": 17.0})
    buf = gl._bright_buffer(scene540[:200, :300], None, s, 50, 75)
    att = gl.channel_attenuation(s["streak_length"], s["color_shift"])
    alone = sum(gl.streak(buf, direction=d, attenuation=att, step=50 / gl.STREAK_STEPS)
                for d in gl.streak_directions(6, 17.0))
    np.testing.assert_allclose(gl._star_buffer(buf, s), alone / 6, rtol=1e-6, atol=1e-9)


def test_strength_zero_and_dim_images_change_nothing(scene540):
    np.testing.assert_array_equal(gl.apply(scene540, {}, strength=0.0), scene540)
    dim = np.clip(scene540, 0, 1)
    np.testing.assert_array_equal(gl.apply(dim, {}), dim)  # nothing above white


def test_weight_pass_decides_what_glows():
    img = np.full((54, 96, 3), 0.5, np.float32)
    weight = np.zeros((54, 96), np.float32)
    weight[10:14, 70:74] = 4.0  # a "neon sign" in the AOV
    _, g = gl.glare(img, glare_weight=weight, weight_source="aov")
    assert g.sum() > 0
    assert g[:, :40].max() < 1e-3 * g.max()  # the far side stays dark
    _, none = gl.glare(img, glare_weight=np.zeros_like(weight), weight_source="aov")
    assert none.max() == 0.0
    with pytest.raises(ValueError, match="glare_weight"):
        gl.apply(img, {}, weight_source="aov")
    with pytest.raises(ValueError, match="glare_weight"):
        gl.apply(img, {"glare_weight": weight[:-1]}, weight_source="aov")
    with pytest.raises(ValueError, match="alpha"):
        gl.apply(img, {}, weight_source="alpha")


def test_alpha_weight_source_reads_encoded_alpha():
    from addon.core import hdr_alpha

    hdr = np.full((27, 48, 3), 0.4, np.float32)
    hdr[12:15, 20:23] = 6.0
    enc = hdr_alpha.encode(hdr)
    _, g = gl.glare(enc, weight_source="alpha", alpha_scale=hdr_alpha.ENCODE_SCALE,
                    alpha_bias=1.0, threshold=1.0)
    _, g_hdr = gl.glare(hdr, weight_source="aov", glare_weight=np.ones((27, 48), np.float32),
                        threshold=1.0)
    np.testing.assert_allclose(g, g_hdr, rtol=0.02, atol=1e-3 * g_hdr.max())


# ---------------------------------------------------------------- resolution


def test_glare_is_resolution_independent(scene540, scene1080):
    _, small_g = gl.glare(scene540)
    _, big_g = gl.glare(scene1080)
    a = im.area_downsample(small_g, 135, 240)
    b = im.area_downsample(big_g, 135, 240)
    l1 = np.abs(a - b).sum() / np.abs(b).sum()
    peak = np.abs(a - b).max() / b.max()
    print(f"resolution independence: L1 {l1:.4f}, peak {peak:.4f}")
    assert l1 <= RES_L1
    assert peak <= RES_PEAK


# ---------------------------------------------------------------- afterimage


def test_afterimage_accumulates_and_decays():
    state = gl.Afterimage()
    one = np.ones((3, 4, 5), np.float32)
    np.testing.assert_array_equal(state.accumulate(one, 0.5), 1.0)
    np.testing.assert_array_equal(state.accumulate(one * 0, 0.5), 0.5)
    np.testing.assert_array_equal(state.accumulate(one * 0, 0.5), 0.25)
    np.testing.assert_array_equal(state.accumulate(np.ones((3, 2, 2), np.float32), 0.5), 1.0)
    state.reset()
    assert state.buffer is None
    with pytest.raises(ValueError, match="decay"):
        state.accumulate(one, 1.0)


def test_moving_light_leaves_a_decaying_trail():
    # A light jumps 32 px (8 buffer texels) per frame; the glow around each earlier
    # position holds the light's energy times 0.6 per frame since.
    state = gl.Afterimage()
    for x in (16, 48, 80):
        img = np.full((64, 128, 3), 0.2, np.float32)
        img[30:34, x : x + 4] = 50.0
        _, last = gl.glare(img, state=state, afterimage=0.6, streaks=0)
    energy = [last[:, x - 12 : x + 16, 1].sum() for x in (16, 48, 80)]
    assert energy[1] / energy[2] == pytest.approx(0.6, rel=0.05)
    assert energy[0] / energy[2] == pytest.approx(0.36, rel=0.05)
    # Without a state there is no trail.
    _, alone = gl.glare(img, afterimage=0.6, streaks=0)
    assert alone[:, 4:28, 1].sum() < 1e-3 * energy[0]


# ---------------------------------------------------------------- hard cases


HARD_SHAPES = [(1, 1, 3), (1, 9, 4), (9, 1, 3), (7, 13, 4), (0, 4, 3), (4, 0, 4)]


@pytest.mark.parametrize("shape", HARD_SHAPES)
@pytest.mark.parametrize("fill", [np.nan, np.inf, -np.inf, 1e30, 0.0])
def test_hard_inputs_give_finite_output(shape, fill):
    img = np.full(shape, fill, np.float32)
    if img.size:
        img.flat[0] = 5.0
    settings = {"streaks": 6, "streak_angle": 17.0, "buffer_size": 0.01}
    comp, g = gl.glare(img, **settings)
    applied = gl.apply(img, {}, **settings)
    ref_comp, ref_g = gl.reference(img, **settings)
    for out in (comp, g, applied, ref_comp, ref_g):
        assert np.isfinite(out).all()
    assert comp.shape == applied.shape == ref_comp.shape == shape
    assert g.shape == shape[:2] + (3,)
    weight = np.full(shape[:2], fill, np.float32)
    assert np.isfinite(gl.apply(img, {"glare_weight": weight}, weight_source="aov")).all()


def test_one_bad_pixel_does_not_poison_the_glare(scene540):
    img = scene540.copy()
    img[100, 100] = np.nan
    img[200, 300] = np.inf
    comp, g = gl.glare(img)
    assert np.isfinite(comp).all() and np.isfinite(g).all()
    _, clean = gl.glare(scene540)
    far = np.s_[400:, 600:]
    np.testing.assert_allclose(g[far], clean[far], atol=1e-3 * clean.max())


@pytest.mark.parametrize("row", [0, 250, 539])
@pytest.mark.parametrize("bad", [np.nan, -np.inf, 1e30, -1e30])
def test_a_bad_value_in_any_band_gives_the_glare_of_the_sanitised_frame(scene540, row, bad):
    # The bright pass's bands find the bad value as they read the frame (any
    # channel, alpha too); the glare and the composite are then those of the
    # sanitised frame, bit for bit.
    img = np.concatenate([scene540, np.full(scene540.shape[:2] + (1,), 0.5, np.float32)], 2)
    img[row, 77, 1 if row != 250 else 3] = bad
    comp, g = gl.glare(img)
    ref_comp, ref_g = gl.glare(im.sanitize(img))
    np.testing.assert_array_equal(g, ref_g)
    np.testing.assert_array_equal(comp, ref_comp)
    np.testing.assert_array_equal(gl.apply(img, {}), ref_comp)


def test_alpha_zero_and_all_zero():
    img = np.zeros((9, 16, 4), np.float32)
    comp, g = gl.glare(img)
    assert (comp == 0).all() and (g == 0).all()
    img[..., :3] = 3.0  # bright but fully transparent: alpha is not a weight by default
    assert gl.glare(img)[1].max() > 0
    assert gl.glare(img, weight_source="alpha")[1].max() == 0.0


def test_fast_fft_sizes():
    for n in (1, 7, 97, 1000, 1781):
        m = gl._fast_len(n)
        assert m >= n and m < 1.25 * n + 2
        r = m
        for p in (2, 3, 5):
            while r % p == 0:
                r //= p
        assert r == 1


@pytest.mark.parametrize("shape", [(3, 1, 1), (3, 1, 9), (3, 9, 1), (1, 2, 3)])
def test_small_buffers_keep_energy_or_lose_it_only_off_the_edge(shape):
    buf = np.ones(shape, np.float32)
    glow = gl.glow_pass(buf, 2.7)
    np.testing.assert_allclose(glow, 1.0, rtol=1e-6)  # clamp: a constant stays constant
    att = (0.9,) * shape[0]
    out = gl.streak(buf, direction=(0.6, 0.8), attenuation=att, step=0.5)
    assert out.shape == shape and np.isfinite(out).all()
    assert 0.0 < out.sum() <= buf.sum() + SUM_TOL  # black outside: light only leaves
    with pytest.raises(ValueError, match="attenuation"):
        gl.streak(buf, direction=(1.0, 0.0), attenuation=(0.9,) * (shape[0] + 1))
    with pytest.raises(ValueError, match="step"):
        gl.streak(buf, direction=(1.0, 0.0), attenuation=att, step=0.0)


def test_outputs_are_float32():
    rng = np.random.default_rng(12)
    img = rng.random((20, 30, 4), dtype=np.float32) * 5
    weight = rng.random((20, 30), dtype=np.float32)
    outs = [
        *gl.glare(img, streak_angle=13.0),
        gl.apply(img, {}, threshold=0.5, alpha_bias=0.2),
        gl.apply(img, {"glare_weight": weight}, weight_source="aov", alpha_scale=2.0),
        *gl.reference(img),
        gl.bright(img, threshold=1.0),
    ]
    assert all(o.dtype == np.float32 for o in outs)


# ---------------------------------------------------------------- streak strength

#: float32 sums of glow and star in a different order.
SUM_TOL = 1e-5


def test_streak_strength_weighs_the_star_against_the_glow():
    img = scene(54, 96)
    _, glow = gl.glare(img, streaks=0)
    _, one = gl.glare(img)
    _, off = gl.glare(img, streak_strength=0.0)
    _, two = gl.glare(img, streak_strength=2.5)
    star = one - glow
    assert star.max() > 0.01 * one.max()  # there is a star to weigh
    np.testing.assert_allclose(off, glow, atol=SUM_TOL * glow.max())
    np.testing.assert_allclose(two, glow + 2.5 * star, atol=SUM_TOL * two.max())
    # The default is the glare as it was: the star's own weight, bit for bit.
    np.testing.assert_array_equal(gl.glare(img, streak_strength=1.0)[1], one)


def test_streak_strength_of_the_reference_is_linear_too():
    img = scene(27, 48)
    base = gl.streak_reference(img)
    np.testing.assert_allclose(gl.streak_reference(img, streak_strength=3.0), 3.0 * base,
                               rtol=1e-6, atol=1e-9)
    with pytest.raises(ValueError, match=r"streak_strength: must be in \[0.0, 10.0\]"):
        gl.glare(img, streak_strength=-1.0)
