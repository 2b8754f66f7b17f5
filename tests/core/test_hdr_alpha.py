"""HDR alpha: the bright pass with its soft threshold and fallback weight, and the
RGBA8 luminance-in-alpha encoding with its stated range and error bound."""

import numpy as np
import pytest

from addon.core import hdr_alpha as ha
from addon.core.image import luminance

#: Float32 round-off on products and quotients of values up to a few hundred.
REL_TOL = 1e-5
#: Slack on the stated round-trip bound for float32 arithmetic in encode/decode.
BOUND_SLACK = 1e-6
E = ha.ENCODE_SCALE


def grey(value, shape=(1, 1)):
    return np.full(shape + (3,), value, np.float32)


# ---------------------------------------------------------------- bright pass


def test_excess_weight_is_the_part_above_white():
    rng = np.random.default_rng(4)
    img = rng.random((16, 16, 3), dtype=np.float32) * np.float32([8, 3, 5])
    a = ha.excess_weight(img)
    lum = luminance(img)
    assert a.shape == lum.shape and a.min() >= 0.0
    np.testing.assert_allclose(
        luminance(img * a[..., None]), np.maximum(lum - 1.0, 0.0), rtol=REL_TOL, atol=1e-6
    )
    assert ha.excess_weight(grey(1.0))[0, 0] == 0.0
    assert ha.excess_weight(grey(4.0))[0, 0] == pytest.approx(0.75, rel=REL_TOL)


def test_bright_pass_weight_scale_and_bias():
    img = np.float32([[[2.0, 1.0, 0.5]]])
    weight = np.float32([[0.5]])
    out = ha.bright_pass(img, weight=weight, alpha_scale=4.0, alpha_bias=1.0)
    np.testing.assert_allclose(out, img * 3.0, rtol=REL_TOL)  # 4 * 0.5 + 1
    # A negative total weight does not make negative light.
    neg = ha.bright_pass(img, weight=weight, alpha_scale=1.0, alpha_bias=-2.0)
    np.testing.assert_array_equal(neg, 0.0)


def test_soft_threshold_subtracts_luminance_and_keeps_hue():
    rng = np.random.default_rng(5)
    img = rng.random((32, 32, 3), dtype=np.float32) * 6
    weight = np.ones((32, 32), np.float32)
    t = 1.5
    out = ha.bright_pass(img, weight=weight, threshold=t)
    lum = luminance(img)
    np.testing.assert_allclose(luminance(out), np.maximum(lum - t, 0), rtol=1e-4, atol=1e-5)
    lit = lum > t + 0.1
    ratio = out[lit] / img[lit]  # one gain per pixel: hue kept
    np.testing.assert_allclose(ratio, ratio[:, :1].repeat(3, axis=1), rtol=1e-4)


def test_soft_threshold_is_continuous():
    t = 2.0
    lums = np.float32([t - 1e-3, t, t + 1e-3, t + 1e-2])
    img = lums[None, :, None].repeat(3, axis=2)
    out = luminance(ha.bright_pass(img, weight=np.ones((1, 4), np.float32), threshold=t))[0]
    assert out[0] == 0.0 and out[1] == 0.0
    assert out[2] == pytest.approx(1e-3, rel=1e-2) and out[3] == pytest.approx(1e-2, rel=1e-3)


def test_bright_pass_fallback_weight_default():
    out = ha.bright_pass(grey(3.0))
    np.testing.assert_allclose(out, grey(2.0), rtol=REL_TOL)  # 3 * (1 - 1/3)
    np.testing.assert_array_equal(ha.bright_pass(grey(0.9)), 0.0)


def test_bright_pass_bad_arguments_name_themselves():
    img = grey(1.0, (2, 2))
    with pytest.raises(ValueError, match="alpha_scale"):
        ha.bright_pass(img, alpha_scale=-1.0)
    with pytest.raises(ValueError, match="alpha_bias"):
        ha.bright_pass(img, alpha_bias=np.nan)
    with pytest.raises(ValueError, match="threshold"):
        ha.bright_pass(img, threshold=-0.1)
    with pytest.raises(ValueError, match="weight"):
        ha.bright_pass(img, weight=np.ones((3, 2), np.float32))
    with pytest.raises(ValueError, match="image"):
        ha.bright_pass(np.ones((2, 2, 2), np.float32))


def test_bright_pass_does_not_modify_inputs():
    img = grey(5.0, (3, 3))
    w = np.full((3, 3), 2.0, np.float32)
    ha.bright_pass(img, weight=w, alpha_scale=2.0, threshold=1.0)
    assert (img == 5.0).all() and (w == 2.0).all()


# ---------------------------------------------------------------- encoding


def test_encoded_values_are_bytes_in_unit_range():
    rng = np.random.default_rng(6)
    img = rng.random((64, 64, 3), dtype=np.float32) * (1 + E)
    enc = ha.encode(img)
    assert enc.shape == (64, 64, 4) and enc.dtype == np.float32
    assert enc.min() >= 0.0 and enc.max() <= 1.0
    np.testing.assert_allclose(enc * 255, np.round(enc * 255), atol=1e-4)
    np.testing.assert_array_equal(ha.to_uint8(enc).astype(np.float32) / 255, enc)


def test_in_range_pixels_have_zero_alpha():
    rng = np.random.default_rng(7)
    img = rng.random((32, 32, 3), dtype=np.float32)
    enc = ha.encode(img)
    assert (enc[..., 3] == 0).all()
    np.testing.assert_allclose(enc[..., :3], np.round(img * 255) / 255, atol=1e-7)


@pytest.mark.parametrize("scale", [E, 1.0, 30.0])
def test_roundtrip_error_within_stated_bound(scale):
    rng = np.random.default_rng(8)
    # Random colours whose largest channel sweeps the whole range [0, 1 + scale].
    top = np.linspace(0, 1 + scale, 4096, dtype=np.float32)
    img = rng.random((4096, 3), dtype=np.float32)
    img /= np.maximum(img.max(axis=1, keepdims=True), 1e-6)
    img = (img * top[:, None]).reshape(64, 64, 3)
    back = ha.decode(ha.encode(img, scale=scale), scale=scale)
    err = np.abs(back - img).max(axis=2)
    bound = ha.roundtrip_bound(img, scale=scale)
    assert (err <= bound * (1 + BOUND_SLACK) + BOUND_SLACK).all()
    # The bound is tight: the worst case uses at least 60 % of it.
    assert (err / bound).max() > 0.6
    # Stated form: half an 8-bit step of the value range in use.
    v = np.maximum(img.max(axis=2), 1.0)
    np.testing.assert_allclose(bound, (v + scale / 255) / 510, rtol=1e-6)


def test_bound_figures_on_the_docs_page():
    assert ha.roundtrip_bound(grey(0.5))[0, 0] == pytest.approx((1 + E / 255) / 510, rel=1e-6)
    assert (1 + E / 255) / 510 == pytest.approx(0.00202, abs=1e-5)
    assert (8 + E / 255) / 510 / 8 == pytest.approx(0.00197, abs=1e-5)


def test_beyond_range_clips_value_and_keeps_hue():
    img = np.float32([[[40.0, 20.0, 10.0]]])
    back = ha.decode(ha.encode(img))
    np.testing.assert_allclose(back.max(), 1 + E, rtol=1e-6)
    np.testing.assert_allclose(back[0, 0] / back[0, 0, 0], [1.0, 0.5, 0.25], atol=0.01)


def test_decode_is_the_bright_pass_with_alpha_weight():
    rng = np.random.default_rng(9)
    img = rng.random((16, 16, 3), dtype=np.float32) * 6
    enc = ha.encode(img)
    as_bright = ha.bright_pass(enc, weight=enc[..., 3], alpha_scale=E, alpha_bias=1.0)
    np.testing.assert_allclose(as_bright, ha.decode(enc), rtol=REL_TOL, atol=1e-6)


def test_decode_accepts_bytes():
    rng = np.random.default_rng(10)
    enc = ha.encode(rng.random((8, 8, 3), dtype=np.float32) * 4)
    np.testing.assert_allclose(ha.decode(ha.to_uint8(enc)), ha.decode(enc), rtol=1e-6)


def test_encoding_bad_arguments():
    with pytest.raises(ValueError, match="scale"):
        ha.encode(grey(1.0), scale=0.0)
    with pytest.raises(ValueError, match="scale"):
        ha.decode(np.zeros((1, 1, 4)), scale=np.inf)
    with pytest.raises(ValueError, match="rgba"):
        ha.decode(np.zeros((1, 1, 3)))
    with pytest.raises(ValueError, match="image"):
        ha.encode(np.zeros((2, 2)))


# ---------------------------------------------------------------- hard cases


@pytest.mark.parametrize("shape", [(1, 1, 3), (1, 9, 4), (9, 1, 3), (5, 7, 4), (0, 3, 3), (3, 0, 4)])
@pytest.mark.parametrize("fill", [np.nan, np.inf, -np.inf, 1e30, -1e30, 0.0])
def test_hard_inputs_give_finite_output(shape, fill):
    img = np.full(shape, fill, np.float32)
    if img.size:
        img.flat[0] = 2.0  # one ordinary pixel among the bad ones
    weight = np.full(shape[:2], fill, np.float32)
    outs = [
        ha.excess_weight(img),
        ha.bright_pass(img),
        ha.bright_pass(img, weight=weight, alpha_scale=3.0, threshold=0.5),
        ha.encode(img),
        ha.decode(ha.encode(img)),
        ha.decode(np.full(shape[:2] + (4,), fill, np.float32)),
        ha.roundtrip_bound(img),
    ]
    for out in outs:
        assert np.isfinite(out).all()
        assert out.shape[:2] == shape[:2]


def test_alpha_zero_and_all_zero():
    img = np.zeros((4, 4, 4), np.float32)
    assert (ha.bright_pass(img) == 0).all()
    assert (ha.encode(img) == 0).all()
    assert (ha.decode(ha.encode(img)) == 0).all()
