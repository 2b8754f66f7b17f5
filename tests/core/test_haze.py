"""Heat haze: the recipe's invariants (no-ops, the blurred copy, the shift's size),
time, resolution independence and hard inputs."""

import numpy as np
import pytest

from addon.core import haze, pipeline
from addon.core.image import area_downsample, kawase_pass

#: float32 fast path against the float64 recipe.
REF_TOL = 1e-4
#: A smooth frame hazed at 2x resolution and area-averaged back, against the same
#: frame hazed at 1x (relative mean difference of what the haze changes).
RESOLUTION_REL = 0.1

SETTINGS = dict(amount=1.0, offset=0.01, scale=0.1, speed=0.2, time=3.0, blur=1.0)


def frame(h=36, w=64, seed=4):
    rng = np.random.default_rng(seed)
    img = rng.random((h, w, 4)).astype(np.float32)
    img[..., 3] = 0.5
    return img


def test_zero_amount_mask_or_offset_and_blur_change_nothing():
    img = frame()
    np.testing.assert_array_equal(haze.heat_haze(img, amount=0.0), img)
    np.testing.assert_array_equal(haze.heat_haze(img, np.zeros(img.shape[:2]), **SETTINGS), img)
    same = haze.heat_haze(img, **dict(SETTINGS, offset=0.0, blur=0.0))
    np.testing.assert_allclose(same, img, atol=1e-6)
    assert not haze.EFFECT.is_active({"amount": 0.0})


def test_without_offset_it_is_the_soften_passes_in_the_mask():
    img = frame()
    mask = np.zeros(img.shape[:2], np.float32)
    mask[:, 32:] = 1.0
    out = haze.heat_haze(img, mask, **dict(SETTINGS, offset=0.0, blur=2.0))
    want = kawase_pass(kawase_pass(img[..., :3], 0), 0)
    np.testing.assert_allclose(out[:, 32:, :3], want[:, 32:], atol=1e-6)
    np.testing.assert_array_equal(out[:, :32], img[:, :32])
    np.testing.assert_array_equal(out[..., 3], img[..., 3])  # alpha passes through
    half = haze.heat_haze(img, **dict(SETTINGS, offset=0.0, blur=0.5))
    np.testing.assert_allclose(half[..., :3], img[..., :3] + 0.5 * (
        kawase_pass(img[..., :3], 0) - img[..., :3]), atol=1e-6)


def test_the_shift_is_at_most_offset_and_moves_with_time():
    dx, dy = haze.shift_px(90, 160, offset=0.01, scale=0.1, speed=0.2, time=0.0)
    assert np.abs(dx).max() <= 1.6 + 1e-9 and np.abs(dy).max() <= 1.6 + 1e-9
    assert np.abs(dx).max() > 0.8  # three waves add up to most of the bound somewhere
    later = haze.shift_px(90, 160, offset=0.01, scale=0.1, speed=0.2, time=2.0)
    assert np.abs(later[0] - dx).mean() > 0.1
    still = haze.shift_px(90, 160, offset=0.01, scale=0.1, speed=0.0, time=2.0)
    np.testing.assert_array_equal(still[0], dx)


def test_fast_path_matches_the_float64_recipe():
    img = frame()
    img[5, 5, :3] = 40.0
    mask = np.linspace(0, 1, img.shape[1], dtype=np.float32)[None, :].repeat(img.shape[0], 0)
    np.testing.assert_allclose(haze.heat_haze(img, mask, **SETTINGS),
                               haze.reference(img, mask, **SETTINGS), atol=REF_TOL)


def test_resolution_independent():
    y, x = np.mgrid[0:72, 0:128]
    big = np.stack([np.sin(x / 9.0), np.cos(y / 7.0), np.sin((x + y) / 11.0), np.ones_like(x)],
                   -1).astype(np.float32) + 1.5
    small = area_downsample(big, 36, 64)
    s = dict(SETTINGS, blur=0.0, offset=0.02)
    a = haze.heat_haze(small, **s)
    b = area_downsample(haze.heat_haze(big, **s), 36, 64)
    change = np.abs(a - small)[..., :3].mean()
    assert change > 0.05
    assert np.abs(a - b)[..., :3].mean() < RESOLUTION_REL * change


def test_hard_inputs():
    img = frame(8, 8)
    img[2, 3] = np.nan
    img[4, 4, 0] = np.inf
    img[6, 1, 1] = -np.inf
    mask = np.ones((8, 8), np.float32)
    mask[0, 0] = np.nan
    out = haze.heat_haze(img, mask, **SETTINGS)
    assert np.isfinite(out).all() and out.max() <= 65504.0
    one = haze.heat_haze(np.full((1, 1, 3), 2.0, np.float32), **SETTINGS)
    np.testing.assert_allclose(one, 2.0)
    assert haze.heat_haze(np.zeros((0, 4, 3), np.float32), **SETTINGS).shape == (0, 4, 3)
    with pytest.raises(ValueError, match="mask"):
        haze.heat_haze(frame(), np.ones((3, 3)), **SETTINGS)
    with pytest.raises(ValueError, match="offset"):
        haze.heat_haze(frame(), offset=1.0)


def test_in_the_chain_with_set():
    chain = pipeline.parse_set(["heat_haze.time=12", "heat_haze.offset=0.02"],
                               [("heat_haze", {})])
    img = frame()
    out = pipeline.run(chain, {"image": img})
    np.testing.assert_allclose(out, haze.heat_haze(img, time=12.0, offset=0.02), atol=1e-6)
