"""The reduced-resolution translucent buffer: blend, alpha correction, upsample."""

import numpy as np
import pytest

from addon.core import reduced
from addon.core.image import area_downsample

#: float32 rounding of a blend of values of order 1.
EXACT = 1e-6


def _scene(h=48, w=64, seed=0):
    """A background, an occluder (near) on the left half, smoke alpha everywhere
    behind it, and the full-resolution layer with the occluder cut out."""
    rng = np.random.default_rng(seed)
    image = np.ones((h, w, 4), np.float32)
    image[..., :3] = rng.uniform(0.1, 0.9, (h, w, 3))
    depth = np.full((h, w), 20.0, np.float32)
    depth[:, : w // 2] = 2.0
    y, x = np.mgrid[0:h, 0:w]
    alpha = (0.6 * np.exp(-(((x - w * 0.6) / (w * 0.25)) ** 2 + ((y - h / 2) / (h * 0.3)) ** 2)))
    alpha[:, : w // 2] = 0.0  # the smoke is behind the occluder
    layer = np.zeros((h, w, 4), np.float32)
    layer[..., :3] = alpha[..., None] * np.array([0.7, 0.7, 0.75])
    layer[..., 3] = alpha
    return image, layer, depth


def test_correct_alpha_values_and_hard_inputs():
    a = np.array([0.0, 0.25, 0.5, 1.0, np.nan, -3.0, np.inf, 1e30], np.float32)
    got = reduced.correct_alpha(a)
    np.testing.assert_allclose(got, [0, 0.4375, 0.75, 1, 0, 0, 1, 1], atol=EXACT)
    assert np.all(got >= np.nan_to_num(np.clip(a, 0, 1)))  # never lowers alpha


def test_full_size_over_is_the_exact_reference():
    image, layer, depth = _scene()
    for method in reduced.UPSAMPLES:
        got = reduced.composite(image, layer, upsample_method=method, depth=depth)
        want = layer[..., :3] + (1 - layer[..., 3:]) * image[..., :3]
        np.testing.assert_allclose(got[..., :3], want, atol=EXACT)
        np.testing.assert_allclose(got[..., 3], 1.0, atol=EXACT)
    np.testing.assert_allclose(reduced.over(layer, image), got, atol=EXACT)


def test_talk_blend_thins_and_correction_restores_dense_coverage():
    image = np.zeros((4, 4, 3), np.float32)
    layer = np.zeros((4, 4, 4), np.float32)
    layer[..., :3], layer[..., 3] = 0.5, 0.5  # grey 1.0 at alpha 0.5, premultiplied
    exact = reduced.composite(image, layer)
    talk = reduced.composite(image, layer, blend="talk")
    talk_fixed = reduced.composite(image, layer, blend="talk", alpha_correction=True)
    np.testing.assert_allclose(exact, 0.5, atol=EXACT)
    np.testing.assert_allclose(talk, 0.25, atol=EXACT)  # a * (a * c): thinner
    np.testing.assert_allclose(talk_fixed, 0.75 * 0.5, atol=EXACT)  # a' * (a * c)
    over_fixed = reduced.composite(image, layer, alpha_correction=True)
    np.testing.assert_allclose(over_fixed, 0.75, atol=EXACT)  # straight colour 1 at a' = 0.75


def test_constant_layer_is_exact_at_any_scale():
    image, _, depth = _scene()
    small = np.zeros((3, 5, 4), np.float32)
    small[..., :3], small[..., 3] = 0.2, 0.4
    full = np.broadcast_to(small[:1, :1], image.shape).copy()
    want = reduced.over(full, image)
    for method in reduced.UPSAMPLES:
        got = reduced.composite(image, small, upsample_method=method, depth=depth)
        np.testing.assert_allclose(got, want, atol=EXACT)


def test_bilinear_upsample_keeps_the_mean_of_an_integer_scale():
    rng = np.random.default_rng(1)
    small = rng.uniform(0, 1, (12, 16, 4)).astype(np.float32)
    big = reduced.upsample(small, 48, 64)
    # Clamped edges shift a little weight; the area average of the grown layer
    # comes back to the small one to within a few percent, exactly in the interior.
    back = area_downsample(big, 12, 16)
    np.testing.assert_allclose(back[2:-2, 2:-2].mean(), small[2:-2, 2:-2].mean(), rtol=1e-2)


def test_depth_upsample_removes_the_halo_on_the_occluder():
    image, layer, depth = _scene(96, 128)
    small = area_downsample(layer, 24, 32)  # what a 1/4 render of the layer holds
    exact = reduced.over(layer, image)
    near = depth < 10
    errors = {}
    for method in reduced.UPSAMPLES:
        got = reduced.composite(image, small, upsample_method=method, depth=depth)
        errors[method] = float(np.abs(got - exact)[near].max())
    # Bilinear smears smoke onto the occluder; the depth-aware one keeps it off.
    assert errors["bilinear"] > 0.02
    assert errors["depth"] < 0.25 * errors["bilinear"]


def test_resolution_independence():
    """The same scene at two frame sizes and the same buffer fraction gives the same
    picture once both are brought to one size."""
    outs = []
    for h, w in ((48, 64), (96, 128)):
        image, layer, depth = _scene(h, w)
        image[...] = 0.5
        small = area_downsample(layer, h // 4, w // 4)
        got = reduced.composite(image, small, upsample_method="depth", depth=depth)
        outs.append(area_downsample(got, 12, 16))
    assert float(np.abs(outs[0] - outs[1]).max()) < 0.02


def test_hard_inputs_stay_local_and_finite():
    image, layer, depth = _scene(16, 16)
    small = area_downsample(layer, 4, 4)
    small[1, 1] = [np.nan, np.inf, 1e30, np.nan]
    small[2, 2, 3] = 7.0  # alpha out of range
    depth[0, 0], depth[0, 1], depth[0, 2], depth[0, 3] = np.nan, np.inf, 0.0, 1e10
    image[5, 5] = np.inf
    for method in reduced.UPSAMPLES:
        got = reduced.composite(image, small, upsample_method=method, depth=depth,
                                alpha_correction=True)
        assert np.all(np.isfinite(got))
        assert float(np.abs(got).max()) <= 65504.0
        assert float(got[..., 3].min()) >= 0.0 and float(got[..., 3].max()) <= 1.0


def test_one_pixel_buffer_and_frame():
    image = np.full((1, 1, 3), 0.5, np.float32)
    layer = np.array([[[0.1, 0.2, 0.3, 0.5]]], np.float32)
    got = reduced.composite(image, layer, upsample_method="depth", depth=np.ones((1, 1)))
    np.testing.assert_allclose(got[0, 0], [0.35, 0.45, 0.55], atol=EXACT)
    big = reduced.composite(np.zeros((9, 7, 4), np.float32), layer, depth=np.ones((9, 7)),
                            upsample_method="depth")
    np.testing.assert_allclose(big[..., :3], np.broadcast_to(layer[0, 0, :3], (9, 7, 3)),
                               atol=EXACT)


def test_background_depth_counts_as_one_surface():
    """Blender's 1e10 background against Inf and zero depth: all 'nothing hit'."""
    z = np.array([[1e10, np.inf], [0.0, np.nan]], np.float32)
    np.testing.assert_array_equal(reduced.shrink_depth(z, 2, 2), np.full((2, 2), 1e10))


def test_bad_arguments_name_what_is_wrong():
    image, layer, depth = _scene(8, 8)
    with pytest.raises(ValueError, match="blend"):
        reduced.composite(image, layer, blend="add")
    with pytest.raises(ValueError, match="method"):
        reduced.composite(image, layer[:4, :4], upsample_method="cubic")
    with pytest.raises(ValueError, match="depth"):
        reduced.composite(image, layer[:4, :4], upsample_method="depth")
    with pytest.raises(ValueError, match="depth"):
        reduced.composite(image, layer[:4, :4], upsample_method="depth", depth=depth[:4])
    with pytest.raises(ValueError, match="layer"):
        reduced.composite(image, layer[..., :3])
    with pytest.raises(ValueError, match="depth_tolerance"):
        reduced.upsample(layer, 8, 8, depth_tolerance=0.0)
    with pytest.raises(ValueError, match="alpha_correction"):
        reduced.composite(image, layer, alpha_correction="yes")


def test_settings_table():
    s = reduced.SETTINGS.settings({"scale": 0.125})
    assert s == {"scale": 0.125, "alpha_correction": False, "upsample": "depth",
                 "blend": "over", "depth_tolerance": 0.05}
    with pytest.raises(ValueError, match="reduced.scale"):
        reduced.SETTINGS.settings({"scale": 0.0})
