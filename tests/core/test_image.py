"""Image utilities: sanitising, exact area downsample, bilinear upsample, the 4-tap
jittered pass and its variance, buffer sizes."""

import numpy as np
import pytest

from addon.core import image as im

#: Float32 round-off allowed on sums and means of a few thousand values.
SUM_TOL = 1e-5
#: Required tolerance on the impulse variance of the jittered blur.
VARIANCE_TOL = 0.01

HARD_SHAPES = [(1, 1, 3), (1, 7, 3), (7, 1, 4), (5, 9, 3), (0, 4, 3), (4, 0, 4)]


def impulse(size, channels=1):
    img = np.zeros((size, size, channels), np.float32)
    img[size // 2, size // 2] = 1.0
    return img


def variance_per_axis(resp):
    """Per-axis variance (rows, columns) of a non-negative 2-D response."""
    r = resp[..., 0].astype(np.float64)
    total = r.sum()
    y = np.arange(r.shape[0])
    x = np.arange(r.shape[1])
    my = (r.sum(1) * y).sum() / total
    mx = (r.sum(0) * x).sum() / total
    vy = (r.sum(1) * (y - my) ** 2).sum() / total
    vx = (r.sum(0) * (x - mx) ** 2).sum() / total
    return vy, vx


# ---------------------------------------------------------------- sanitize


def test_sanitize_maps_bad_values_and_keeps_good_ones():
    x = np.array([[[np.nan, np.inf, -np.inf], [1e30, -1e30, 0.25]]], np.float32)
    before = x.copy()
    out = im.sanitize(x)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(
        out, [[[0.0, im.CEILING, 0.0], [im.CEILING, -im.CEILING, 0.25]]]
    )
    np.testing.assert_array_equal(np.isnan(x), np.isnan(before))  # input untouched
    assert out is not x


def test_sanitize_custom_ceiling_and_bad_ceiling():
    assert im.sanitize(np.float32([[[5.0, -5.0, 1.0]]]), ceiling=2.0).tolist() == [
        [[2.0, -2.0, 1.0]]
    ]
    for bad in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(ValueError, match="ceiling"):
            im.sanitize(np.zeros((1, 1, 3)), ceiling=bad)


def test_check_image_rejects_wrong_shapes_and_types():
    with pytest.raises(ValueError, match="image"):
        im.check_image(np.zeros((4, 4, 2)))
    with pytest.raises(ValueError, match="image"):
        im.check_image(np.zeros((4, 4)))
    with pytest.raises(ValueError, match="numeric"):
        im.check_image(np.array([["a"]]))
    assert im.check_image(np.zeros((4, 4)), allow_2d=True).dtype == np.float32


def test_luminance_rec709():
    assert im.luminance(np.ones((1, 1, 3))) == pytest.approx(1.0, abs=1e-6)
    green = np.float32([[[0.0, 1.0, 0.0, 0.5]]])
    assert im.luminance(green)[0, 0] == pytest.approx(0.7152, abs=1e-6)


# ---------------------------------------------------------------- resampling


@pytest.mark.parametrize(
    "src, dst", [((37, 53), (7, 11)), ((1080, 1920), (270, 480)), ((9, 9), (9, 2)), ((5, 3), (1, 1))]
)
def test_area_downsample_preserves_mean(src, dst):
    rng = np.random.default_rng(1)
    img = rng.random(src + (3,), dtype=np.float32) * 10
    out = im.area_downsample(img, *dst)
    assert out.shape == dst + (3,) and out.dtype == np.float32
    np.testing.assert_allclose(
        out.mean(axis=(0, 1), dtype=np.float64), img.mean(axis=(0, 1), dtype=np.float64), rtol=SUM_TOL
    )


def test_area_downsample_whole_factor_is_block_mean():
    img = np.arange(4 * 6 * 3, dtype=np.float32).reshape(4, 6, 3)
    out = im.area_downsample(img, 2, 3)
    expect = img.reshape(2, 2, 3, 2, 3).mean(axis=(1, 3))
    np.testing.assert_allclose(out, expect, rtol=1e-6)


def test_area_downsample_fractional_ratio_weights_overlap():
    # 3 -> 2: output 0 covers [0, 1.5): texel 0 whole, texel 1 half.
    row = np.float32([[[0.0], [3.0], [6.0]]])
    out = im.area_downsample(row, 1, 2)
    np.testing.assert_allclose(out[0, :, 0], [(0 + 1.5) / 1.5, (1.5 + 6) / 1.5], rtol=1e-6)


@pytest.mark.parametrize("n_in, n_out", [(1920, 360), (1080, 202), (7, 3), (5, 5), (3, 1), (90, 22)])
def test_area_taps_are_the_area_downsample_weights(n_in, n_out):
    start, weights = im.area_taps(n_in, n_out)
    assert weights.dtype == np.float32 and weights.shape[1] == n_out
    # Every output's weights sum to 1 and no tap reaches past the axis with weight.
    np.testing.assert_allclose(weights.sum(axis=0), 1.0, rtol=1e-6)
    cols = start[None, :] + np.arange(weights.shape[0])[:, None]
    assert not np.any(weights[cols >= n_in])
    x = np.random.default_rng(2).random((n_in, 1, 1), dtype=np.float32) * 100
    taps = sum(w[:, None, None] * x[np.minimum(c, n_in - 1)] for w, c in zip(weights, cols, strict=True))
    np.testing.assert_allclose(taps, im.area_downsample(x, n_out, 1), rtol=1e-6)


def test_constant_arrays_and_clamp():
    small = im.constant((2, 3), 0.5)
    big = im.constant((40, 50), 0.5)  # grows the kept buffer
    assert small.dtype == np.float32 and small.shape == (2, 3) and np.all(small == 0.5)
    assert big.shape == (40, 50) and np.all(big == 0.5) and np.all(im.constant((2, 3), 0.5) == 0.5)
    with pytest.raises(ValueError):
        big[0, 0] = 1.0  # read-only: shared by every caller
    x = np.array([[-1.0, 0.25, 2.0, np.nan]], np.float32)
    got = im.clamp(x, 0.0, 1.0)
    np.testing.assert_array_equal(got, [[0.0, 0.25, 1.0, np.nan]])
    out = np.empty_like(x)
    assert im.clamp(x, -0.5, 0.5, out=out) is out
    np.testing.assert_array_equal(out, np.minimum(np.maximum(x, -0.5), 0.5))


def test_bilinear_upsample_constant_and_ramp():
    const = np.full((3, 4, 3), 2.5, np.float32)
    np.testing.assert_allclose(im.bilinear_upsample(const, 12, 16), 2.5, rtol=1e-6)
    ramp = np.arange(8, dtype=np.float32)[None, :, None]  # value = x index
    out = im.bilinear_upsample(ramp, 1, 32)[0, :, 0]
    # Centres: output x maps to (x + 0.5) / 4 - 0.5, clamped to [0, 7].
    pos = np.clip((np.arange(32) + 0.5) / 4 - 0.5, 0, 7)
    np.testing.assert_allclose(out, pos, atol=1e-5)


def test_bilinear_upsample_never_overshoots():
    rng = np.random.default_rng(2)
    img = rng.random((5, 7, 3), dtype=np.float32)
    out = im.bilinear_upsample(img, 23, 31)
    assert out.min() >= img.min() - 1e-6 and out.max() <= img.max() + 1e-6


def test_resample_mixed_axes():
    img = np.ones((20, 5, 3), np.float32)
    out = im.resample(img, 7, 13)
    assert out.shape == (7, 13, 3)
    np.testing.assert_allclose(out, 1.0, rtol=1e-6)


def test_bad_sizes_raise():
    for bad in ((0, 3), (3, -1), (2.5, 3)):
        with pytest.raises(ValueError, match="height|width"):
            im.area_downsample(np.zeros((4, 4, 3)), *bad)
        with pytest.raises(ValueError, match="height|width"):
            im.bilinear_upsample(np.zeros((4, 4, 3)), *bad)


# ---------------------------------------------------------------- jittered pass


@pytest.mark.parametrize("k", [0, 1, 2, 3, 7])
def test_kawase_pass_variance_and_energy(k):
    img = impulse(41)
    out = im.kawase_pass(img, k, edge="wrap")
    assert out.sum() == pytest.approx(1.0, abs=SUM_TOL)  # energy conserved
    vy, vx = variance_per_axis(out)
    assert vy == pytest.approx(k * k + k + 0.5, rel=1e-5)
    assert vx == pytest.approx(k * k + k + 0.5, rel=1e-5)
    np.testing.assert_allclose(out, out[::-1, ::-1], atol=1e-7)  # symmetric


@pytest.mark.parametrize("passes", [(0, 1, 2, 2, 3), (0, 0, 0), (1, 2, 3, 4), (3,)])
def test_kawase_blur_impulse_variance_is_sum_of_k2_k_half(passes):
    img = impulse(81)
    out = im.kawase_blur(img, passes, edge="wrap")
    expect = sum(k * k + k + 0.5 for k in passes)
    assert im.kawase_variance(passes) == expect
    vy, vx = variance_per_axis(out)
    assert vy == pytest.approx(expect, rel=VARIANCE_TOL)
    assert vx == pytest.approx(expect, rel=VARIANCE_TOL)
    assert out.sum() == pytest.approx(1.0, abs=SUM_TOL)


def test_classic_series_sigma():
    assert np.sqrt(im.kawase_variance((0, 1, 2, 2, 3))) == pytest.approx(5.34, abs=0.005)


def test_kawase_clamp_keeps_constant_and_wrap_tiles():
    const = np.full((6, 5, 3), 3.0, np.float32)
    np.testing.assert_allclose(im.kawase_blur(const, edge="clamp"), 3.0, rtol=1e-6)
    rng = np.random.default_rng(3)
    tile = rng.random((16, 16, 1), dtype=np.float32)
    big = np.tile(tile, (3, 3, 1))
    # Wrapped blur of one tile equals the middle of the blur of the tiled image.
    np.testing.assert_allclose(
        im.kawase_blur(tile, (0, 1, 2), edge="wrap"),
        im.kawase_blur(big, (0, 1, 2), edge="clamp")[16:32, 16:32],
        atol=1e-6,
    )


def test_kawase_bad_arguments():
    with pytest.raises(ValueError, match="k"):
        im.kawase_pass(np.zeros((3, 3, 3)), -1)
    with pytest.raises(ValueError, match="k"):
        im.kawase_pass(np.zeros((3, 3, 3)), 1.5)
    with pytest.raises(ValueError, match="edge"):
        im.kawase_pass(np.zeros((3, 3, 3)), 1, edge="mirror")


def test_buffer_size():
    assert im.buffer_size(1080, 1920, 0.25) == (270, 480)
    assert im.buffer_size(540, 960, 0.25) == (135, 240)
    assert im.buffer_size(1, 1, 0.01) == (1, 1)
    for bad in (0.0, -0.1, 1.5):
        with pytest.raises(ValueError, match="fraction"):
            im.buffer_size(10, 10, bad)


# ---------------------------------------------------------------- hard cases


@pytest.mark.parametrize("shape", HARD_SHAPES)
@pytest.mark.parametrize("fill", [np.nan, np.inf, -np.inf, 1e30, 0.0])
def test_hard_inputs_after_sanitize_stay_finite(shape, fill):
    img = im.sanitize(np.full(shape, fill, np.float32))
    h, w = max(shape[0], 1), max(shape[1], 1)
    results = [
        im.area_downsample(img, max(1, h // 2), max(1, w // 2)),
        im.bilinear_upsample(img, 2 * h + 1, 2 * w + 1),
        im.resample(img, h + 2, max(1, w // 2)),
        im.kawase_pass(img, 2, edge="clamp"),
        im.kawase_pass(img, 2, edge="wrap"),
        im.kawase_blur(img),
        im.luminance(img),
    ]
    for out in results:
        assert np.isfinite(out).all()
    assert im.kawase_blur(img).shape == shape


@pytest.mark.parametrize("edge", ["clamp", "wrap"])
def test_kawase_pass_is_the_same_for_any_band_of_rows(monkeypatch, edge):
    # Whole-image passes (one band) against bands of a few rows, bit for bit; and
    # the pass against its definition with np.roll / edge indices.
    rng = np.random.default_rng(11)
    image = rng.standard_normal((23, 31, 4)).astype(np.float32)
    for k in (0, 1, 3):
        monkeypatch.setattr(im, "KAWASE_BAND_BYTES", 1 << 30)
        whole = im.kawase_pass(image, k, edge=edge)
        monkeypatch.setattr(im, "KAWASE_BAND_BYTES", 1)
        assert np.array_equal(im.kawase_pass(image, k, edge=edge), whole), k
        unscaled = im.kawase_pass(image, k, edge=edge, scale=False)
        assert np.array_equal(unscaled * np.float32(1.0 / 16.0), whole), k  # exactly 16x
        taps = (-k - 1, -k, k, k + 1)
        rows, cols = np.arange(23), np.arange(31)

        def index(i, n, d):
            return (i + d) % n if edge == "wrap" else np.clip(i + d, 0, n - 1)

        v = sum(image[index(rows, 23, d)] for d in taps) * np.float32(0.25)
        expected = sum(v[:, index(cols, 31, d)] for d in taps) * np.float32(0.25)
        # Pairs of taps summed in another order than the definition's: within 2 ulp.
        assert np.allclose(whole, expected, rtol=3e-7, atol=1e-6), k


def test_sample_bilinear_hits_texel_centres_mixes_between_and_clamps_or_wraps():
    img = np.arange(12, dtype=np.float32).reshape(3, 4, 1)  # value = 4 * row + column
    ys, xs = np.mgrid[0:3, 0:4]
    assert np.array_equal(im.sample_bilinear(img, xs, ys)[..., 0], img[..., 0])
    # Linear inside: the value at (x, y) is 4 y + x wherever both are inside the centres.
    x, y = np.array([0.25, 1.5, 2.75]), np.array([0.5, 1.25, 2.0])
    assert np.allclose(im.sample_bilinear(img, x, y)[..., 0], 4 * y + x, atol=1e-6)
    # Clamped to the edge texels' centres; wrapped across the width when asked.
    assert np.allclose(im.sample_bilinear(img, np.array([-3.0, 9.0]), np.array([-1.0, 7.0]))[..., 0],
                       [0.0, 11.0])
    wrapped = im.sample_bilinear(img, np.array([3.5, -0.5]), np.array([0.0, 0.0]), wrap_x=True)
    assert np.allclose(wrapped[..., 0], [1.5, 1.5])  # halfway between columns 3 and 0
