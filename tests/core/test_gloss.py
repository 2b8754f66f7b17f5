"""Gloss-filtered mip maps: the filter's variance, energy per level, the exact
reference, the sphere (longitude wrap, poles), hard inputs, resolution independence
and the temporal test against box mips."""

import math

import numpy as np
import pytest

from addon.core import gloss
from addon.core.image import area_downsample
from addon.dev.bench import gloss as bench

#: float32 sums over a level against float64 (relative to the image's mean).
ENERGY_RTOL = 1e-5
#: Gloss mips against the ideal blur of each level on a random HDR image with a hot
#: spot, relative RMS (measured 0.17, 0.072, 0.031 on levels 1-3; box mips 0.54,
#: 0.52, 0.31 against the same ideal).
GLOSS_REL = (0.22, 0.10, 0.05)
#: The talk's claim, as a margin: box mips are at least this many times further from
#: the ideal gloss blur than gloss mips on levels 1-3 (measured 3.1x, 7.2x, 10x).
BOX_WORSE = 2.5
#: Level n + 1 of an image against level n of the image at half size, relative RMS.
RESOLUTION_REL = 0.03
#: A bright meridian near the poles against the sphere's ideal blur, relative RMS.
POLAR_REL = 0.3
#: Flicker of a blurry reflection (level 3, environment rotating 0.3 texel per frame):
#: gloss mips must flicker at most this fraction of box mips' (measured 0.22).
FLICKER_RATIO = 0.5


def noisy(h, w, c=3, seed=1):
    rng = np.random.default_rng(seed)
    img = rng.random((h, w, c)).astype(np.float32)
    img[h // 2, w // 3] = 50.0
    return img


def test_level_sizes_halve_down_to_one_pixel():
    assert gloss.level_sizes(64, 128) == [(64, 128), (32, 64), (16, 32), (8, 16), (4, 8),
                                          (2, 4), (1, 2), (1, 1)]
    assert gloss.level_sizes(5, 3) == [(5, 3), (2, 1), (1, 1)]
    assert gloss.level_sizes(64, 128, 3) == [(64, 128), (32, 64), (16, 32)]
    assert gloss.level_sizes(1, 1) == [(1, 1)]


@pytest.mark.parametrize("spread", [0.0, 1.0, 1.5])
@pytest.mark.parametrize("n", [1, 2, 3])
def test_each_level_has_the_variance_it_stands_for(spread, n):
    # A texel's value of (x - c)^2 is the variance of its weights about c.
    x = np.arange(512) + 0.5
    image = np.broadcast_to(((x - 256.0) ** 2)[None, :, None], (4, 512, 1)).astype(np.float32)
    level = gloss.gloss_mips(image, n + 1, spread=spread)[n]
    c = level.shape[1] // 2
    centre = (c + 0.5) * 2**n
    assert float(level[0, c, 0]) - (centre - 256.0) ** 2 == pytest.approx(
        gloss.level_sigma(n, spread) ** 2, rel=1e-5)


def test_spread_one_is_the_talks_four_taps_at_each_block_centre():
    # Level 1 texel (i, j): mean of four bilinear taps at the 2x2 block centre moved one
    # texel up, down, left and right; each tap is then a 2x2 mean of level 0.
    img = noisy(8, 8, 1)[..., 0].astype(np.float64)
    got = gloss.gloss_mips(img, 2)[1]
    p = np.pad(img, 1, mode="symmetric")

    def block(y, x):  # mean of the 2x2 block with lower-left texel (y, x) of level 0
        return p[y + 1:y + 3, x + 1:x + 3].mean()

    for i in range(1, 3):
        for j in range(1, 3):
            y, x = 2 * i, 2 * j
            want = (block(y, x - 1) + block(y, x + 1) + block(y - 1, x) + block(y + 1, x)) / 4
            assert got[i, j] == pytest.approx(want, rel=1e-5)


def test_texels_127_and_128_meet_at_level_one_with_gloss_but_only_at_the_end_with_box():
    img = np.zeros((1, 256), np.float32)
    img[0, 127] = 1.0
    box = gloss.box_mips(img)
    glossy = gloss.gloss_mips(img)
    # Texel 128 lies under level-n texel 128 >> n; texel 127 under 127 >> n.
    for n in range(1, 8):
        assert box[n][0, 128 >> n] == 0.0
        assert glossy[n][0, 128 >> n] > 0.0
    assert box[8][0, 0] > 0.0


@pytest.mark.parametrize("environment", [False, True])
@pytest.mark.parametrize("spread", [0.0, 1.0, 2.0])
def test_energy_is_conserved_at_every_level(environment, spread):
    img = noisy(64, 128)
    levels = gloss.gloss_mips(img, spread=spread, environment=environment)
    e0 = gloss.energy(levels[0], environment=environment)
    for level in levels:
        np.testing.assert_allclose(gloss.energy(level, environment=environment), e0,
                                   rtol=ENERGY_RTOL)
    assert levels[-1].shape[:2] == (1, 1)


def test_odd_sizes_conserve_the_mean_on_flat_images():
    img = noisy(7, 13)
    levels = gloss.gloss_mips(img)
    assert [lv.shape[:2] for lv in levels] == [(7, 13), (3, 6), (1, 3), (1, 1)]
    for level in levels:
        np.testing.assert_allclose(level.mean(axis=(0, 1)), img.mean(axis=(0, 1)),
                                   rtol=ENERGY_RTOL)


@pytest.mark.parametrize("environment", [False, True])
def test_constants_stay_constant_and_nothing_goes_negative(environment):
    levels = gloss.gloss_mips(np.full((32, 64, 3), 2.5, np.float32), environment=environment)
    for level in levels:
        np.testing.assert_allclose(level, 2.5, rtol=1e-6)
    spikes = np.zeros((32, 64, 1), np.float32)
    spikes[::7, ::5] = 1e6
    for level in gloss.gloss_mips(spikes, spread=2.0, environment=environment):
        assert level.min() >= 0.0


def test_gloss_mips_follow_the_ideal_blur_and_box_mips_do_not():
    img = noisy(64, 128)
    ref = gloss.reference(img)
    glossy = gloss.gloss_mips(img)
    box = gloss.box_mips(img)
    for n, limit in enumerate(GLOSS_REL, start=1):
        g = bench.rel_rms(glossy[n], ref[n])
        b = bench.rel_rms(box[n], ref[n])
        assert g < limit
        assert b > BOX_WORSE * g


def test_the_sphere_reference_is_the_ideal_blur_of_a_smooth_field():
    # A field linear in z (x = 1 + z) is an eigenfunction of any rotation-invariant
    # blur: the vMF kernel of width s scales its z part by coth(k) - 1/k, k = 1/s^2.
    h, w = 32, 64
    z = gloss.texel_directions(h, w)[..., 2:3]
    img = (1.0 + z).astype(np.float32)
    ref = gloss.reference(img, 3, environment=True)
    for n in (1, 2):
        s = gloss.level_sigma(n) * math.pi / h
        k = 1.0 / (s * s)
        factor = 1.0 / math.tanh(k) - 1.0 / k
        want = 1.0 + factor * gloss.texel_directions(*ref[n].shape[:2])[..., 2:3]
        np.testing.assert_allclose(ref[n], want, atol=2e-3)


def test_environment_levels_wrap_in_longitude():
    # Rotating the environment by whole texels of the last level rotates every level.
    img = noisy(32, 64)
    levels = gloss.gloss_mips(img, 4, environment=True)
    rolled = gloss.gloss_mips(np.roll(img, 16, axis=1), 4, environment=True)
    for n, (a, b) in enumerate(zip(levels, rolled, strict=True)):
        np.testing.assert_allclose(np.roll(a, 16 >> n, axis=1), b, rtol=1e-4, atol=1e-5)


def test_polar_rows_follow_the_sphere_blur_and_keep_no_seam():
    # One bright meridian: near the poles every meridian is close to every other, so
    # the ideal blur spreads it round the polar rings; gloss mips must follow, box mips
    # keep a pinched line (measured polar-band errors 0.25, 0.21, 0.15 on levels 1-3;
    # box 2.5, 2.7, 1.7).
    img = np.zeros((32, 64, 1), np.float32)
    img[:, 10] = 1.0
    ref = gloss.reference(img, 4, environment=True)
    glossy = gloss.gloss_mips(img, 4, environment=True)
    box = gloss.box_mips(img, 4, environment=True)
    for n in (1, 2, 3):
        h = ref[n].shape[0]
        polar = np.r_[0:max(1, h // 8), h - max(1, h // 8):h]
        g = bench.rel_rms(glossy[n][polar], ref[n][polar])
        assert g < POLAR_REL
        assert bench.rel_rms(box[n][polar], ref[n][polar]) > 5.0 * g
        # North-south symmetric input gives symmetric levels.
        np.testing.assert_allclose(glossy[n], glossy[n][::-1], rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("environment", [False, True])
def test_hard_values_stay_finite_and_local(environment):
    img = np.ones((16, 32, 3), np.float32)
    img[3, 4] = np.nan
    img[8, 20] = np.inf
    img[12, 2] = -np.inf
    img[5, 25, 1] = 1e30
    for level in gloss.gloss_mips(img, environment=environment):
        assert np.isfinite(level).all()
    # The NaN pixel counts as 0: the level-1 texel above it stays near 1.
    level1 = gloss.gloss_mips(np.where(np.isnan(img), np.nan, 1.0).astype(np.float32),
                              2, environment=environment)[1]
    assert 0.8 < float(level1[1, 2, 0]) < 1.0


def test_huge_hdr_energy_is_kept():
    img = np.zeros((32, 64, 3), np.float32)
    img[20, 30] = 1e6  # a sun
    levels = gloss.gloss_mips(img, environment=True)
    for level in levels:
        np.testing.assert_allclose(gloss.energy(level, environment=True),
                                   gloss.energy(levels[0], environment=True), rtol=ENERGY_RTOL)


def test_one_pixel_and_grey_images():
    one = gloss.gloss_mips(np.full((1, 1, 3), 4.0, np.float32))
    assert len(one) == 1 and one[0].shape == (1, 1, 3)
    two_d = gloss.gloss_mips(np.ones((8, 16), np.float32), environment=True)
    assert two_d[-1].shape == (1, 1)
    assert gloss.reference(np.ones((1, 1, 3), np.float32))[0].shape == (1, 1, 3)


def test_resolution_independent_levels():
    # The same environment at twice the resolution: its level n + 1 stands for the
    # same blur in angle as level n of the half-size image (sigma 1.98 against 1.94 px
    # of the small image at n = 2), so the two match.
    large = bench.environment(64, 128)
    small = area_downsample(large, 32, 64)
    a = gloss.gloss_mips(small, environment=True)
    b = gloss.gloss_mips(large, environment=True)
    for n in (2, 3):
        assert bench.rel_rms(b[n + 1], a[n], environment=True) < RESOLUTION_REL


def test_gloss_mips_flicker_less_than_box_mips_under_rotation():
    f = bench.flicker(3, frames=4, size=(32, 64), view=(16, 32))
    assert f["gloss"] < FLICKER_RATIO * f["box"]
    assert f["gloss_err"] < f["box_err"]


def test_roughness_level_clamps_at_the_maximum_level():
    h = 256
    levels = gloss.roughness_level(np.array([0.0, 0.1, 0.5, 1.0, np.nan]), h, max_level=8)
    assert levels[0] == 0.0 and levels[-1] == 0.0
    assert levels[2] == pytest.approx(math.log2(0.25 * h / (math.pi * 0.5)))
    assert levels[3] == pytest.approx(math.log2(h / (math.pi * 0.5)))
    assert gloss.roughness_level(1.0, h, max_level=5) == 5.0
    sigma = gloss.level_sigma(levels[2]) * math.pi / h
    assert sigma == pytest.approx(0.25, rel=0.01)


@pytest.mark.parametrize("bad, match", [
    (dict(spread=-1.0), "spread"), (dict(spread=float("nan")), "spread"),
    (dict(levels=0), "levels"), (dict(levels=1.5), "levels"),
])
def test_bad_arguments_name_themselves(bad, match):
    with pytest.raises(ValueError, match=match):
        gloss.gloss_mips(np.ones((4, 8, 3), np.float32), **bad)


def test_bad_images_are_refused():
    with pytest.raises(ValueError, match="image"):
        gloss.gloss_mips(np.ones((0, 4, 3), np.float32))
    with pytest.raises(ValueError, match="2 columns"):
        gloss.gloss_mips(np.ones((4, 1, 3), np.float32), environment=True)
    with pytest.raises(ValueError, match="image"):
        gloss.gloss_mips(np.ones((4, 4, 2), np.float32))
