"""Water offset reflection (EMBM) in screen space: lookup, Fresnel mix, mirror camera."""

import numpy as np
import pytest

from addon.core import fresnel, reflection

#: float32 rounding of a blend of values of order 1.
EXACT = 1e-5
KW = dict(strength=0.03, fresnel_strength=0.98, fresnel_bias=0.02)


def _frame(h=36, w=64, seed=0):
    rng = np.random.default_rng(seed)
    image = rng.uniform(0, 1, (h, w, 4)).astype(np.float32)
    image[..., 3] = 1
    refl = rng.uniform(0, 1, (h, w, 3)).astype(np.float32)
    normal = np.zeros((h, w, 3), np.float32)
    normal[..., 2] = 1
    mask = np.zeros((h, w), np.float32)
    mask[: h // 2] = 1  # the water is the lower half
    return image, refl, normal, mask


def test_flat_water_mirrors_the_reflection_upside_down_by_fresnel():
    image, refl, normal, mask = _frame()
    out = reflection.offset_reflection(image, refl, normal, mask, **KW)
    h, w = mask.shape
    eye = reflection.view_vectors(h, w, right=(1, 0, 0), up=(0, 0, 1), back=(0, -1, 0),
                                  tan_x=0.5, tan_y=0.28125)
    r = fresnel.kawase(eye[..., 2], s=0.98, b=0.02)[..., None]
    want = image[..., :3] + r * (refl[::-1] - image[..., :3])  # v -> 1 - v: rows reversed
    np.testing.assert_allclose(out[: h // 2, :, :3], want[: h // 2], atol=EXACT)
    np.testing.assert_array_equal(out[h // 2:], image[h // 2:])  # not water: untouched
    np.testing.assert_array_equal(out[..., 3], image[..., 3])


def test_tilted_normal_moves_the_lookup_by_strength_of_the_width():
    h, w = 32, 64
    refl = np.zeros((h, w, 3), np.float32)
    refl[:, 40] = 1.0  # one bright column at u = 40.5 / 64
    image = np.zeros((h, w, 3), np.float32)
    normal = np.zeros((h, w, 3), np.float32)
    normal[..., 0], normal[..., 2] = 0.6, 0.8  # tilted towards +x (the camera's right)
    out = reflection.offset_reflection(image, refl, normal, np.ones((h, w)), strength=0.125,
                                       fresnel_strength=0.0, fresnel_bias=1.0)
    # u + 0.125 * 0.6 = 40.5/64  ->  the column shows at pixel 40.5 - 4.8 = 35.7
    row = out[5, :, 0]
    centre = float((row * np.arange(w)).sum() / row.sum())
    assert centre == pytest.approx(40 - 0.075 * w, abs=1e-3)


def test_resolution_independence():
    outs = []
    for h, w in ((36, 64), (72, 128)):
        v, u = np.meshgrid((np.arange(h) + .5) / h, (np.arange(w) + .5) / w, indexing="ij")
        refl = np.stack([np.sin(6 * u), np.cos(5 * v), u * v], -1).astype(np.float32)
        normal = np.stack([0.2 * np.sin(9 * u), 0.2 * np.cos(7 * v), np.ones_like(u)], -1)
        out = reflection.offset_reflection(np.zeros((h, w, 3)), refl, normal, np.ones((h, w)),
                                           **KW)
        outs.append(out)
    small = outs[1].reshape(36, 2, 64, 2, 3).mean(axis=(1, 3))
    # Box-averaging a non-linear lookup is not point sampling it: a small mean
    # difference (6e-4 measured) and no drift.
    diff = small - outs[0]
    assert float(np.abs(diff).mean()) < 2e-3
    assert abs(float(diff.mean())) < 5e-4


def test_hard_inputs():
    image, refl, normal, mask = _frame(8, 8)
    refl[2, 2] = [np.nan, np.inf, 1e30]
    image[1, 1, :3] = np.inf
    normal[3, 3] = [np.nan, 0, 0]
    normal[4, 4] = 0  # zero normal: flat water
    normal[5, 5] = [0, 0, 1e30]
    mask[0, 0], mask[0, 1] = np.nan, 7
    out = reflection.offset_reflection(image, refl, normal, mask, **KW)
    assert np.all(np.isfinite(out)) and float(np.abs(out).max()) <= 65504
    # 1x1, looking straight down on flat water: r = b, the image keeps 1 - b
    one = reflection.offset_reflection(np.ones((1, 1, 3)), np.zeros((1, 1, 3)),
                                       np.array([[[0, 0, 1.0]]]), np.ones((1, 1)),
                                       right=(1, 0, 0), up=(0, 1, 0), back=(0, 0, 1), **KW)
    np.testing.assert_allclose(one, 0.98, atol=EXACT)


def test_mirror_camera_reflects_position_and_keeps_a_rotation():
    m = np.eye(4)
    m[:3, 3] = (1.0, -5.0, 3.0)
    c, s = np.cos(1.2), np.sin(1.2)  # tilted down: rotation about x
    m[:3, :3] = [[1, 0, 0], [0, c, -s], [0, s, c]]
    got = reflection.mirror_camera(m, 0.5)
    np.testing.assert_allclose(got[:3, 3], (1.0, -5.0, -2.0))
    assert np.linalg.det(got[:3, :3]) == pytest.approx(1.0)
    # It looks up as much as the camera looks down (back axis z mirrored).
    assert got[2, 2] == pytest.approx(-m[2, 2])


def test_horizon_row_of_a_level_and_a_tilted_camera():
    assert reflection.horizon_row(up=(0, 0, 1), back=(0, -1, 0), tan_y=0.3) == pytest.approx(0.5)
    a = 0.1  # looking down by 0.1 rad: the horizon rises by tan(a) / tan_y / 2
    up = (0, np.sin(a), np.cos(a))
    back = (0, -np.cos(a), np.sin(a))
    got = reflection.horizon_row(up=up, back=back, tan_y=0.3)
    assert got == pytest.approx(0.5 + 0.5 * np.tan(a) / 0.3)
    with pytest.raises(ValueError, match="straight"):
        reflection.horizon_row(up=(0, 1, 0), back=(0, 0, 1), tan_y=0.3)


def test_bad_arguments():
    image, refl, normal, mask = _frame(8, 8)
    with pytest.raises(ValueError, match="strength"):
        reflection.offset_reflection(image, refl, normal, mask, **{**KW, "strength": -1})
    with pytest.raises(ValueError, match="mask"):
        reflection.offset_reflection(image, refl, normal, mask[:4], **KW)
    with pytest.raises(ValueError, match="normal"):
        reflection.offset_reflection(image, refl, normal[:4], mask, **KW)
    with pytest.raises(ValueError, match="right"):
        reflection.offset_reflection(image, refl, normal, mask, right=(1, 0), **KW)


def test_exact_fresnel_option_follows_the_dielectric_curve():
    image, refl, normal, mask = _frame(12, 16)
    h, w = mask.shape
    out = reflection.offset_reflection(image, refl, normal, mask, ior=1.33, **KW)
    eye = reflection.view_vectors(h, w, right=(1, 0, 0), up=(0, 0, 1), back=(0, -1, 0),
                                  tan_x=0.5, tan_y=0.28125)
    r = fresnel.exact(eye[..., 2], ior=1.33)[..., None]
    want = image[..., :3] + r * (refl[::-1] - image[..., :3])
    np.testing.assert_allclose(out[: h // 2, :, :3], want[: h // 2], atol=EXACT)
    assert reflection.SETTINGS.param("fresnel_strength").default == pytest.approx(0.891, abs=1e-3)
