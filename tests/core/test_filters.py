"""Image filters: colour-difference edges, illustration, camera, projector."""

import math

import numpy as np
import pytest

from addon.core import effects, filters
from addon.core.image import LUMA

APPLY = {
    "edges": filters.apply_edges,
    "illustration": filters.apply_illustration,
    "camera": filters.apply_camera,
    "projector": filters.apply_projector,
}

#: float32 rounding of a few chained operations on values in [0, 1].
EPS = 1e-6

#: Equal-luminance green and magenta (lum(G) == lum(M) to 1e-4).
MAGENTA = np.array([1.0, 0.0, 1.0], np.float32)
GREEN = np.array([0.0, float(LUMA[0] + LUMA[2]) / float(LUMA[1]), 0.0], np.float32)


def _step(left, right, height=8, width=200):
    img = np.empty((height, width, 3), np.float32)
    img[:, : width // 2] = left
    img[:, width // 2 :] = right
    return img


def test_effects_are_declared_for_the_pipeline():
    assert [e.name for e in filters.EFFECTS] == list(APPLY)
    for effect in filters.EFFECTS:
        assert effects.REGISTRY.effect(effect.name) is effect
        assert effect.strength == "strength"
        assert effect.param("strength").label == "Strength"


# -- edges ------------------------------------------------------------------------------


def test_green_magenta_edge_is_a_colour_edge_but_not_a_luminance_edge():
    assert float(GREEN @ LUMA) == pytest.approx(float(MAGENTA @ LUMA), abs=1e-4)
    thickness = 2.0 / 200  # o = 1 pixel: the full step difference
    bw = filters.edge_strength(_step(0.0, 1.0), thickness=thickness)
    gm = filters.edge_strength(_step(GREEN, MAGENTA), thickness=thickness)
    assert bw.max() == pytest.approx(3.0, abs=EPS)
    expected = float(np.sum((MAGENTA - GREEN) ** 2))
    assert gm.max() == pytest.approx(expected, abs=EPS)
    assert gm.max() >= 0.5 * bw.max()
    sobel_bw = filters.luminance_sobel(_step(0.0, 1.0)).max()
    sobel_gm = filters.luminance_sobel(_step(GREEN, MAGENTA)).max()
    assert sobel_bw == pytest.approx(1.0, abs=EPS)
    assert sobel_gm < 1e-3 * sobel_bw
    # As drawn lines: full ink for both colour steps.
    out = filters.apply_edges(_step(GREEN, MAGENTA), {}, thickness=thickness, threshold=0.5)
    assert np.abs(out[:, 99:101]).max() == 0.0
    assert np.array_equal(out[:, :98], _step(GREEN, MAGENTA)[:, :98])


def test_edge_line_width_is_a_fraction_of_the_frame():
    widths = []
    for width in (200, 400):
        img = _step(0.0, 1.0, height=4, width=width)
        m = filters.edge_mask(img, thickness=0.01, threshold=0.5)
        widths.append(int(np.sum(m[2] > 0.5)))
    assert widths == [2, 4]


def test_edge_threshold_thickness_and_strength():
    img = _step(0.2, 0.4)  # e = 3 * 0.2^2 = 0.12
    e = filters.edge_strength(img, thickness=2 / 200)
    assert e.max() == pytest.approx(0.12, abs=EPS)
    assert np.array_equal(filters.apply_edges(img, {}, thickness=2 / 200, threshold=0.12), img)
    half = filters.apply_edges(img, {}, thickness=2 / 200, threshold=0.0, strength=0.5)
    assert half[0, 100] == pytest.approx(0.4 * (1 - 0.5 * 0.12), abs=EPS)
    assert np.array_equal(filters.apply_edges(img, {}, thickness=0.0), img)
    assert np.array_equal(filters.apply_edges(img, {}, strength=0.0, threshold=0.0), img)


def test_shifted_is_bilinear_with_repeated_borders():
    row = np.array([[0.0, 1.0, 4.0, 9.0]], np.float32)
    assert np.allclose(filters.shifted(row, 0.25, 1), [[0.25, 1.75, 5.25, 9.0]])
    assert np.allclose(filters.shifted(row, -1.5, 1), [[0.0, 0.0, 0.5, 2.5]])
    assert np.array_equal(filters.shifted(row, 2, 1), [[4.0, 9.0, 9.0, 9.0]])
    assert np.array_equal(filters.shifted(row, 100, 1), [[9.0] * 4])


def test_edge_pairs_equal_two_bilinear_samples_subtracted():
    # The fast whole-pixel blend must equal what two Translate nodes and a Subtract
    # compute, at fractional, whole and larger-than-image offsets.
    c = np.random.default_rng(0).random((37, 41)).astype(np.float32)
    for offset in (0.0, 0.3, 1.0, 1.7, 2.5, 20.2, 40.0):
        for axis in (0, 1):
            two_taps = filters.shifted(c, offset, axis) - filters.shifted(c, -offset, axis)
            fast = filters._pair_difference(c, offset, axis)
            assert np.abs(fast - two_taps).max() < EPS, (offset, axis)
            two_taps = filters.shifted(c, offset, axis) + filters.shifted(c, -offset, axis)
            fast = filters._pair_blend(c, offset, axis, np.add)
            assert np.abs(fast - two_taps).max() < 2 * EPS, (offset, axis)
    assert np.array_equal(filters._pair_blend(c, 0.0, 1, np.add), 2 * c)


# -- illustration -------------------------------------------------------------------------


def test_pale_colours():
    c = np.linspace(0, 1, 11, dtype=np.float32)
    assert np.allclose(filters.pale(c, paleness=0.0), c, atol=EPS)
    assert np.allclose(filters.pale(c, paleness=0.5), 1 - (1 - c) ** 2, atol=EPS)
    assert filters.pale(np.float32(0), paleness=1.0) == 0 and filters.pale(1.0, paleness=1) == 1
    red = np.array([1.0, 0.2, 0.2], np.float32)
    p = filters.pale(red, paleness=1.0)
    assert p[1] == pytest.approx(1 - 0.8**3, abs=EPS)
    assert p.max() - p.min() < red.max() - red.min()  # paler: less saturated
    assert float(p @ LUMA) > float(red @ LUMA)  # and lighter


def test_illustration_is_pale_colour_with_ink_lines():
    img = _step(np.array([0.5, 0.1, 0.1]), np.array([0.1, 0.1, 0.5]))
    out = filters.apply_illustration(img, {}, paleness=0.5, thickness=2 / 200, threshold=0.0)
    assert np.allclose(out[:, :98], 1 - (1 - img[:, :98]) ** 2, atol=EPS)
    e = float(np.sum((img[0, 0] - img[0, -1]) ** 2))
    assert out[0, 99, 0] == pytest.approx((1 - 0.5**2) * (1 - e), abs=EPS)
    plain = filters.apply_illustration(img, {}, paleness=0.0, threshold=6.0)
    assert np.allclose(plain, img, atol=EPS)


# -- camera ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "grey, expected",
    [(0.0, 0.0), (0.25, 0.15625), (0.5, 0.5), (0.75, 0.84375), (1.0, 1.0), (8.0, 1.0)],
)
def test_camera_contrast_curve_on_greys(grey, expected):
    img = np.full((3, 5, 3), grey, np.float32)
    out = filters.apply_camera(img, {}, contrast=1.0, jitter=0.0)
    assert np.allclose(out, expected, atol=EPS)


def test_camera_jitter_taps_are_horizontal_and_a_fraction_of_the_width():
    for width in (200, 400):
        img = np.zeros((5, width, 3), np.float32)
        img[:, width // 2] = 0.9
        out = filters.apply_camera(img, {}, contrast=0.0, jitter=0.01)
        j = round(0.01 * width)
        c = 0.9 / 3
        expected = 2 * c + (float(np.float32(c) * LUMA.sum())) * (c - 2 * c)
        row = out[2, :, 1]
        assert np.allclose(row[[width // 2 - j, width // 2, width // 2 + j]], expected, atol=EPS)
        assert np.count_nonzero(row) == 3
        assert np.array_equal(out[0], out[4])  # nothing spreads vertically


# -- projector ------------------------------------------------------------------------------


def test_projector_shifts_each_channel_by_its_offset():
    img = np.zeros((3, 200, 4), np.float32)
    img[:, 100, :3] = 2.0  # HDR passes through
    img[..., 3] = 0.5
    out = filters.apply_projector(img, {}, red_offset=0.01, green_offset=0.0, blue_offset=-0.015)
    assert np.flatnonzero(out[1, :, 0]).tolist() == [102]
    assert np.flatnonzero(out[1, :, 1]).tolist() == [100]
    assert np.flatnonzero(out[1, :, 2]).tolist() == [97]
    assert out[1, 102, 0] == 2.0 and np.all(out[..., 3] == 0.5)
    half = filters.apply_projector(img, {}, red_offset=0.0025)
    assert half[1, 100, 0] == pytest.approx(1.0) and half[1, 101, 0] == pytest.approx(1.0)


# -- every effect: invariants and hard cases ---------------------------------------------------


@pytest.mark.parametrize("name", list(APPLY))
def test_strength_zero_is_identity_and_inputs_are_untouched(name):
    rng = np.random.default_rng(1)
    img = rng.uniform(0, 2, (9, 13, 4)).astype(np.float32)
    keep = img.copy()
    assert np.array_equal(APPLY[name](img, {}, strength=0.0), img)
    out = APPLY[name](img, {})
    assert np.array_equal(img, keep)
    assert out.shape == img.shape and out.dtype == np.float32
    assert np.array_equal(out[..., 3], img[..., 3])
    assert not np.array_equal(out, img) or name == "edges"


@pytest.mark.parametrize("name", list(APPLY))
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e30, 0.0])
@pytest.mark.parametrize(
    "shape", [(1, 1, 3), (1, 9, 3), (9, 1, 4), (7, 5, 3), (0, 4, 3), (3, 0, 4)]
)
def test_hard_cases_give_finite_output(name, value, shape):
    img = np.full(shape, 0.5, np.float32)
    if img.size:
        img.flat[0] = value
    settings = {"thickness": 0.02, "threshold": 0.0} if name in ("edges", "illustration") else {}
    out = APPLY[name](img, {}, **settings)
    assert out.shape == shape and out.dtype == np.float32
    assert np.isfinite(out).all()
    assert np.abs(out).max(initial=0) <= 65504


@pytest.mark.parametrize("name", list(APPLY))
def test_bad_settings_and_images_raise_named_errors(name):
    img = np.zeros((4, 4, 3), np.float32)
    with pytest.raises(ValueError, match=rf"{name}.strength: must be in \[0.0, 1.0\]"):
        APPLY[name](img, {}, strength=1.5)
    with pytest.raises(ValueError, match=rf"{name}.strength: must be finite"):
        APPLY[name](img, {}, strength=math.nan)
    with pytest.raises(ValueError, match=f"{name}: unknown setting 'radius'"):
        APPLY[name](img, {}, radius=1.0)
    with pytest.raises(ValueError, match="image: expected shape"):
        APPLY[name](np.zeros((4, 4)), {})
    with pytest.raises(ValueError, match="image: expected shape"):
        APPLY[name](np.zeros((4, 4, 2)), {})


def test_sobel_hard_cases():
    assert filters.luminance_sobel(np.zeros((0, 3, 3))).shape == (0, 3)
    assert filters.luminance_sobel(np.full((1, 1, 3), np.nan)).tolist() == [[0.0]]


@pytest.mark.parametrize("strength", [0.7, 1.0])
@pytest.mark.parametrize("name", ["edges", "illustration", "camera", "projector"])
def test_banded_filters_give_the_same_result_for_any_band_size(monkeypatch, name, strength):
    # One band holding the whole frame against bands of 3 rows (the halo of the
    # thick edges then spans several bands), bit for bit, with a NaN and an Inf.
    rng = np.random.default_rng(7)
    image = rng.uniform(-0.2, 1.5, (29, 400, 4)).astype(np.float32)
    image[3, 5, 1], image[20, 7, 0] = np.nan, np.inf
    fn = getattr(filters, "apply_" + name)
    settings = {"thickness": 0.02} if name in ("edges", "illustration") else {}  # 4 px
    settings["strength"] = strength
    monkeypatch.setattr(filters, "BAND_ROWS", 1 << 20)
    whole = fn(image, {}, **settings)
    monkeypatch.setattr(filters, "BAND_ROWS", 3)
    banded = fn(image, {}, **settings)
    assert np.array_equal(banded, whole) and np.isfinite(banded).all()
    assert np.array_equal(banded[..., 3], image[..., 3])
