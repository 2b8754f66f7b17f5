"""Depth of field: thin-lens CoC, the talk's depth-to-blur tables, the level blend fast
path against the disc scatter reference, resolution independence and hard cases."""

import math

import numpy as np
import pytest

from addon.core import dof
from addon.core.image import (
    area_downsample,
    bilinear_upsample,
    double_axis,
    sanitize,
    upsample,
)
from addon.dev.bench import dof as bench

CAMERA = dict(focal_length_mm=50.0, sensor_width_mm=36.0, sensor_fit="AUTO", image_width=1920,
              image_height=1080, f_stop=2.0, focus_distance_m=5.0)

#: float32 CoC against a float64 hand computation.
COC_RTOL = 1e-5
#: The fast path against the exact disc scatter on the benchmark scene at 480x270
#: (measured 32.0 dB; doing nothing gives 19.4 dB).
SCENE_PSNR_DB = 30.0
#: A uniform blur of exactly a level's radius (measured 35.2 dB: Gaussian against disc
#: on HDR dots).
LEVEL_PSNR_DB = 33.0
#: 960x540 against 1920x1080 area-scaled to 960x540, tone-mapped (measured 38.5 dB; the
#: sharp inputs themselves differ by 29.7 dB, sampling their edges differently).
RESOLUTION_PSNR_DB = 36.0


def thin_lens(z_m, *, f=50.0, n=2.0, zf_m=5.0, sensor=36.0, width=1920):
    z, zf = z_m * 1000.0, zf_m * 1000.0
    return (f / n) * f * abs(1.0 / zf - 1.0 / z) / sensor * width  # Cycles' thin lens


def test_coc_matches_thin_lens_at_several_depths():
    depths = np.array([0.5, 1.0, 2.0, 4.9, 5.0, 7.5, 20.0, 300.0], np.float32)
    got = dof.coc_px(depths, **CAMERA)
    want = np.array([thin_lens(float(z)) for z in depths])
    np.testing.assert_allclose(got, want, rtol=COC_RTOL, atol=1e-4)
    assert got[4] == pytest.approx(0.0, abs=1e-3)  # the focus plane is sharp


def test_coc_is_affine_in_inverse_depth_and_signed():
    z = np.geomspace(0.2, 1e4, 50).astype(np.float32)
    c = dof.signed_coc_px(z, **CAMERA).astype(np.float64)
    design = np.stack([np.ones_like(z, np.float64), 1.0 / z], axis=1)
    coef, *_ = np.linalg.lstsq(design, c, rcond=None)
    assert np.abs(design @ coef - c).max() < 1e-3 * np.abs(c).max()
    assert (c[z < 4.99] < 0).all() and (c[z > 5.01] > 0).all()


def test_background_depth_gives_the_far_asymptote_and_zero_the_aperture():
    far = dof.coc_px(np.float32([1e10, np.inf, np.nan]), **CAMERA)
    asymptote = 25.0 * 50.0 / 5000.0 / 36.0 * 1920  # A f / zf
    np.testing.assert_allclose(far, asymptote, rtol=COC_RTOL)
    near = dof.signed_coc_px(np.float32([0.0, -3.0, -np.inf, 1e-30]), **CAMERA)
    # z = f: c = -A (1 - f / zf), nearly the whole aperture
    np.testing.assert_allclose(near, -25.0 * (1 - 50.0 / 5000.0) / 36.0 * 1920, rtol=COC_RTOL)


@pytest.mark.parametrize("focus", [0.0, 1e-9, math.inf])
def test_focus_extremes_are_finite(focus):
    cam = dict(CAMERA, focus_distance_m=focus)
    c = dof.signed_coc_px(np.float32([0.0, 0.01, 1.0, 100.0, 1e10, np.nan]), **cam)
    assert np.isfinite(c).all()
    if math.isinf(focus):  # everything is nearer than the focus: all near, c = -A f / z
        assert (c <= 0).all()
        assert c[3] == pytest.approx(-25.0 * 50.0 / 100000.0 / 36.0 * 1920, rel=COC_RTOL)
    else:  # focused at the lens: everything is far
        assert (c[2:] > 0).all()


@pytest.mark.parametrize("f_stop", [0.5, 1000.0])
def test_f_stop_extremes(f_stop):
    c = dof.coc_px(np.float32([1.0, 1e10]), **dict(CAMERA, f_stop=f_stop))
    np.testing.assert_allclose(c, [thin_lens(1.0, n=f_stop), thin_lens(1e10, n=f_stop)],
                               rtol=COC_RTOL)


def test_sensor_fit_and_orthographic():
    portrait = dict(CAMERA, image_width=1080, image_height=1920)
    auto = dof.coc_px(np.float32(1.0), **portrait)
    vertical = dof.coc_px(np.float32(1.0), **dict(portrait, sensor_fit="VERTICAL"))
    horizontal = dof.coc_px(np.float32(1.0), **dict(portrait, sensor_fit="HORIZONTAL"))
    assert auto == pytest.approx(vertical, rel=1e-6)  # AUTO fits the larger side
    assert horizontal == pytest.approx(auto * 1080 / 1920, rel=1e-6)
    assert not dof.coc_px(np.float32([0.1, 1e10]), **CAMERA, ortho=True).any()


@pytest.mark.parametrize("bad", [dict(f_stop=0.0), dict(f_stop=math.nan),
                                 dict(focal_length_mm=-1.0), dict(sensor_fit="DIAGONAL"),
                                 dict(focus_distance_m=-1.0), dict(image_width=1.5)])
def test_bad_camera_raises_naming_the_argument(bad):
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name):
        dof.coc_px(np.float32(1.0), **{**CAMERA, **bad})


# --- the talk's 256-entry tables -------------------------------------------------------


def test_w_linear_table_overblurs_the_far_background_and_z_linear_does_not():
    rng = dict(near_m=0.5, far_m=1000.0)
    w = dof.table_error("w", **rng, **CAMERA)
    z = dof.table_error("z", **rng, **CAMERA)
    assert len(dof.blur_table("w", **rng, **CAMERA)) == 256
    asymptote = dof.coc_px(np.float32(1e10), **CAMERA)
    assert w["far_max_px"] > 10 * asymptote  # the talk's mistake: far blur grows with w
    assert z["far_max_px"] < 1e-3 * asymptote
    assert z["max_px"] < 0.01 * w["max_px"]
    # At depth w the linear-in-w blur is w / zf times the true one.
    table = dof.blur_table("w", **rng, **CAMERA)
    at_50 = dof.table_lookup(table, "w", np.float32(50.0), **rng)
    assert at_50 / dof.coc_px(np.float32(50.0), **CAMERA) == pytest.approx(10.0, rel=0.01)


LENS = dict(focal_length=50.0, sensor_width=36.0, f_stop=2.0, focus_distance=5.0,
            max_blur=0.25, table_near=0.5, table_far=1000.0)
#: The z table against the exact CoC, as blur radius at 1920 wide: linear
#: interpolation between entries even in 1/z is exact except at the focus kink.
Z_TABLE_PX = 0.05


def test_blur_lookup_option_uses_the_talks_tables():
    depth = np.geomspace(0.6, 900.0, 64, dtype=np.float32)[None, :].repeat(2, 0)
    exact = dof.signed_radius(depth, dof.EFFECT.settings(LENS), sensor_fit="AUTO")
    assert exact.shape == depth.shape
    # The radius maps are computed at the depth pass's own size; compare at 1920 wide.
    wide = np.repeat(depth, 30, axis=1)
    ex = dof.signed_radius(wide, dof.EFFECT.settings(LENS))
    z = dof.signed_radius(wide, dof.EFFECT.settings(dict(LENS, blur_lookup="table_z")))
    w = dof.signed_radius(wide, dof.EFFECT.settings(dict(LENS, blur_lookup="table_w")))
    near = wide < 5.0
    assert np.abs(z - ex).max() < Z_TABLE_PX
    assert (np.sign(w[near]) <= 0).all() and (np.sign(w[~near]) >= 0).all()
    far = wide > 50.0
    # Linear in w: the far background's blur w / zf times too large (until Max Blur).
    ratio = w[far] / ex[far]
    assert ratio.min() > 9.0
    frame = np.ones((2, 64 * 30, 3), np.float32)
    for lookup in ("table_z", "table_w"):
        out = dof.apply(frame, {"depth": wide}, **dict(LENS, blur_lookup=lookup))
        np.testing.assert_allclose(out, frame, rtol=1e-5)  # a flat frame stays flat


def test_table_range_and_choices_are_checked():
    depth = np.full((4, 4), 10.0, np.float32)
    image = np.ones((4, 4, 3), np.float32)
    with pytest.raises(ValueError, match="table_far.*table_near"):
        dof.apply(image, {"depth": depth}, **dict(LENS, blur_lookup="table_w",
                                                   table_near=10.0, table_far=5.0))
    # The exact formula ignores the table's range, so a bad range there is no error.
    dof.apply(image, {"depth": depth}, **dict(LENS, table_near=10.0, table_far=5.0))
    with pytest.raises(ValueError, match="table_z"):
        dof.EFFECT.settings({"blur_lookup": "table"})
    assert dof.EFFECT.param("blur_lookup").parse("table_w", effect="dof") == "table_w"


def test_notes_state_the_tables_error():
    assert dof.notes(LENS, width=1920, height=1080) == []
    z = dof.notes(dict(LENS, blur_lookup="table_z"), width=1920, height=1080)
    w = dof.notes(dict(LENS, blur_lookup="table_w"), width=1920, height=1080)
    assert len(z) == 1 and "256-entry z table" in z[0]
    assert len(w) == 2 and "mistake" in w[1]
    far_w = float(w[0].split("far background ")[1].split(" px")[0])
    err = dof.table_error("w", near_m=0.5, far_m=1000.0, focal_length_mm=50.0,
                          sensor_width_mm=36.0, image_width=1920, image_height=1080,
                          f_stop=2.0, focus_distance_m=5.0)
    assert far_w == pytest.approx(err["far_max_px"] / 2, rel=0.01)


def test_z_table_depths_are_even_in_the_z_buffer():
    z = dof.table_depths("z", near_m=1.0, far_m=100.0, entries=5)
    d = 100.0 * (1 - 1.0 / z) / 99.0
    np.testing.assert_allclose(d, np.linspace(0, 1, 5), atol=1e-12)
    with pytest.raises(ValueError, match="parameterisation"):
        dof.table_depths("x", near_m=1.0, far_m=2.0)
    with pytest.raises(ValueError, match="far_m"):
        dof.table_depths("z", near_m=2.0, far_m=1.0)


def test_artist_curve_is_linear_in_inverse_depth():
    points = [(2.0, -0.5), (5.0, 0.0), (50.0, 0.9)]
    a = dof.curve_amount(np.float32([1.0, 2.0, 1 / (0.5 / 2 + 0.5 / 5), 5.0, 1e10]), points)
    np.testing.assert_allclose(a, [-0.5, -0.5, -0.25, 0.0, 0.9], atol=1e-6)
    image = np.full((9, 16, 3), 0.5, np.float32)
    out = dof.apply(image, {"depth": np.full((9, 16), 50.0, np.float32)}, curve=points)
    np.testing.assert_allclose(out, image, atol=1e-6)  # a flat field stays flat
    for bad in ([(1.0, 0.0)], [(2.0, 0.0), (1.0, 0.5)], [(1.0, 0.0), (2.0, 1.5)]):
        with pytest.raises(ValueError, match="curve"):
            dof.apply(image, {"depth": np.ones((9, 16), np.float32)}, curve=bad)


# --- fast path against the reference ---------------------------------------------------


@pytest.fixture(scope="module")
def small_scene():
    image, depth = bench.scene(270, 480)
    passes = {"depth": depth}
    return image, passes, dof.reference(image, passes, **bench.SETTINGS)


def test_fast_path_against_reference_on_depth_ramp_scene(small_scene):
    image, passes, ref = small_scene
    fast = dof.apply(image, passes, **bench.SETTINGS)
    assert bench.psnr(fast, ref) >= SCENE_PSNR_DB
    assert bench.psnr(fast, ref) >= bench.psnr(image, ref) + 10.0


def test_a_level_radius_matches_the_disc_of_that_radius():
    image, _ = bench.scene(270, 480)
    radius = np.full(image.shape[:2], dof.level_radius(2), np.float32)
    ref = dof.reference_gather(image, np.ones(image.shape[:2], np.float32), radius)
    fast = dof.blend_levels(image, radius)
    inner = (slice(30, -30), slice(30, -30))
    assert bench.psnr(fast[inner], ref[inner]) >= LEVEL_PSNR_DB


def test_in_focus_region_is_unchanged(small_scene):
    image, passes, ref = small_scene
    fast = dof.apply(image, passes, **bench.SETTINGS)
    h, w = image.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    margin = bench.SETTINGS["max_blur"] * w + 2  # the board's border can receive blur
    inner = (np.abs(xx / w - 0.3) < 0.08 - margin / w) & (np.abs(yy / h - 0.55) < 0.2 - margin / h)
    assert inner.sum() > 500
    np.testing.assert_allclose(fast[inner], image[inner], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(ref[inner], image[inner], rtol=1e-4, atol=1e-5)


def test_resolution_independence():
    big_image, big_depth = bench.scene(1080, 1920)
    small_image, small_depth = bench.scene(540, 960)
    big = dof.apply(big_image, {"depth": big_depth}, **bench.SETTINGS)
    small = dof.apply(small_image, {"depth": small_depth}, **bench.SETTINGS)
    assert bench.psnr(area_downsample(big, 540, 960), small) >= RESOLUTION_PSNR_DB


def test_only_the_levels_the_largest_blur_needs_are_built(monkeypatch):
    calls = []
    for name in ("kawase_pass", "kawase_planes"):  # one call per pass, however many planes
        real = getattr(dof, name)
        monkeypatch.setattr(dof, name, lambda img, k, real=real, **kw: calls.append(k)
                            or real(img, k, **kw))
    image = np.random.default_rng(1).random((64, 96, 3), dtype=np.float32)
    below = [dof.level_radius(i) - 1e-3 for i in (1, 2, 3, 4)]
    for largest, passes in zip(below, (1, 3, 5, 7), strict=True):
        calls.clear()
        radius = np.zeros((64, 96), np.float32)
        radius[10, 10] = largest
        dof.blend_levels(image, radius)
        assert len(calls) == passes
    assert dof.levels_needed(0.0) == 0
    assert dof.levels_needed(32.0) == 7 and dof.levels_needed(64.0) == 9


def test_sharp_frame_keeps_a_floor_weight():
    image = np.zeros((96, 96, 3), np.float32)
    image[48, 48] = 1000.0
    out = dof.blend_levels(image, np.full((96, 96), 12.0, np.float32))
    assert out[48, 48, 0] >= dof.SHARP_FLOOR * 1000.0
    spike = out[48, 48, 0] - out[48, 47, 0]  # the sharp frame's share stands out
    assert spike == pytest.approx(dof.SHARP_FLOOR * 1000.0, rel=0.1)
    assert out.sum() == pytest.approx(image.sum(), rel=1e-4)  # every level keeps energy


def test_sharp_highlight_does_not_halo_over_the_blurred_background():
    image = np.full((64, 64, 3), 0.2, np.float32)
    image[31:34, 31:34] = 100.0  # an in-focus highlight
    radius = np.full((64, 64), 10.0, np.float32)
    radius[31:34, 31:34] = 0.0
    out = dof.blend_levels(image, radius)
    ring = out[32, 38:44]  # 5-11 px away: the background, blurred, without the highlight
    np.testing.assert_allclose(ring, 0.2, atol=0.02)
    np.testing.assert_array_equal(out[32, 32], image[32, 32])
    # A plain blur of the same radius spreads the highlight there (0.65 to 2.96).
    assert dof.blend_levels(image, np.full((64, 64), 10.0, np.float32))[32, 38:44].min() > 0.5


def test_near_blur_spreads_the_foreground_over_a_sharp_background():
    h, w = 96, 160
    image = np.full((h, w, 3), 0.2, np.float32)
    depth = np.full((h, w), 5.0, np.float32)  # in focus
    depth[:, :60] = 1.0  # a near, blurred foreground
    image[:, :60] = 2.0
    settings = dict(bench.SETTINGS, max_blur=0.05)
    off = dof.apply(image, {"depth": depth}, **settings)
    on = dof.apply(image, {"depth": depth}, **settings, near_blur=1.0)
    np.testing.assert_array_equal(off[:, 70:], image[:, 70:])  # the talk: a hard silhouette
    radius = -dof.signed_radius(depth, dof.EFFECT.settings(settings))[0, 0]  # 4.5 px
    assert radius > 4.0
    row = on[48, 60:66, 0]  # the foreground's blur now covers the background next to it
    assert row[1] > 0.5 and (np.diff(row) < 0).all() and row[-1] > 0.2
    np.testing.assert_allclose(on[:, 120:], image[:, 120:], atol=1e-6)  # only nearby


def test_near_blur_over_its_box_matches_the_whole_frame(monkeypatch):
    image, _ = bench.scene(128, 240)  # sizes that halve exactly, as the box does
    depth = np.full((128, 240), 5.0, np.float32)
    depth[60:80, 100:130] = 1.0  # a small near object
    settings = dict(bench.SETTINGS, max_blur=0.05, near_blur=1.0)
    boxed = dof.apply(image, {"depth": depth}, **settings)
    assert dof._near_box(np.maximum(-dof.signed_radius(depth, dof.EFFECT.settings(settings)),
                                    0.0), 2)[0].stop < 128
    monkeypatch.setattr(dof, "_near_box", lambda near, n: (slice(None), slice(None)))
    whole = dof.apply(image, {"depth": depth}, **settings)
    np.testing.assert_allclose(boxed, whole, rtol=1e-4, atol=1e-4)


def test_debug_view_tints_near_purple_and_far_green():
    image = np.full((32, 64, 3), 0.5, np.float32)
    depth = np.full((32, 64), 5.0, np.float32)
    depth[:, :20], depth[:, 44:] = 1.0, 1e10
    out = dof.apply(image, {"depth": depth}, **bench.SETTINGS, debug_view=True)
    near, focus, far = out[16, 5], out[16, 32], out[16, 60]
    assert near[0] > 0.5 and near[2] > 0.5 and near[1] < 0.5
    assert far[1] > 0.5 and far[0] < 0.5 and far[2] < 0.5
    np.testing.assert_allclose(focus, 0.5, atol=1e-6)


def test_reference_scatters_unit_energy_discs_and_keeps_sharp_foreground():
    image = np.zeros((41, 41, 3), np.float32)
    image[20, 20] = 1.0
    radius = np.full((41, 41), 6.0, np.float32)
    out = dof.reference_gather(image, np.ones((41, 41), np.float32), radius)
    assert out.sum() == pytest.approx(3.0, rel=1e-3)
    yy, xx = np.mgrid[0:41, 0:41]
    dist = np.hypot(yy - 20, xx - 20)
    assert not out[dist > 7.0].any() and out[dist < 5.0, 0].min() > 0
    np.testing.assert_allclose(out, out[::-1, ::-1], atol=1e-7)  # symmetric disc
    # A sharp foreground in front of a blurred background is not overdrawn.
    bg = np.random.default_rng(2).random((41, 41, 3), dtype=np.float32) * 4
    depth = np.full((41, 41), 50.0, np.float32)
    depth[10:30, 10:30] = 5.0
    radius = np.where(depth > 10, 8.0, 0.0).astype(np.float32)
    out = dof.reference_gather(bg, depth, radius)
    np.testing.assert_allclose(out[10:30, 10:30], bg[10:30, 10:30], rtol=1e-5)


#: The reference's lone point (analytic anti-aliased coverage) against the aperture
#: kernel integrated on an 8x8 grid per texel, at 7.3 px: L1 of unit energy (measured
#: 0.007-0.016 for circle, hexagon, ellipses and a rotated pentagon).
DISC_L1 = 0.02
#: Sums of float32 weights over a disc.
ENERGY_RTOL = 1e-5
APERTURES = [(0, 0.0, 1.0), (6, math.radians(15.0), 1.0), (0, 0.0, 2.0), (5, 0.3, 0.5),
             (6, math.radians(15.0), 2.0)]


@pytest.mark.parametrize("aperture", APERTURES)
def test_reference_point_far_from_the_border_is_the_apertures_disc(aperture):
    from addon.core import dof_bokeh

    n, r = 81, 7.3
    image = np.zeros((n, n, 3), np.float32)
    image[40, 40] = 1.0
    radius = np.full((n, n), r, np.float32)
    depth = np.ones((n, n), np.float32)
    far = dof.reference_gather(image, depth, radius, aperture=aperture)[..., 0]
    near = dof.reference_gather(image, depth, radius, aperture=aperture,
                                near=np.ones((n, n), bool))[..., 0]
    assert far.sum() == pytest.approx(1.0, rel=ENERGY_RTOL)  # all its energy, in the frame
    kern = dof_bokeh.aperture_kernel(r, *aperture)  # [k + dy, k + dx], as the frame's rows
    k = kern.shape[0] // 2
    want = np.zeros((n, n), np.float32)
    want[40 - k : 41 + k, 40 - k : 41 + k] = kern
    assert np.abs(far - want).sum() <= DISC_L1
    # In front of the focus plane the same shape turned by 180 degrees.
    np.testing.assert_allclose(near, far[::-1, ::-1], atol=1e-7)


@pytest.mark.parametrize("aperture", [(0, 0.0, 1.0), (0, 0.0, 2.0), (6, 0.0, 0.5)])
def test_reference_extends_the_frame_by_its_edge_pixels(aperture):
    # A frame varying along y only: past its left and right borders the lens sees
    # what continues there, so every column blurs like the middle one, up to the
    # border (renormalised over the part of each disc inside the frame, the border
    # columns weighed the rows by half-disc chords: 0.02 off).
    h, w = 48, 64
    rows = (0.2 + 0.6 * (np.arange(h) // 5 % 2)).astype(np.float32)
    image = np.repeat(np.repeat(rows[:, None, None], w, axis=1), 3, axis=2)
    depth = np.ones((h, w), np.float32)
    radius = np.linspace(3.0, 9.0, h, dtype=np.float32)[:, None].repeat(w, axis=1)
    out = dof.reference_gather(image, depth, radius, aperture=aperture)
    assert out[:, w // 2].std() > 0.05  # blurred, not flattened
    np.testing.assert_allclose(out, np.repeat(out[:, w // 2 : w // 2 + 1], w, axis=1),
                               atol=1e-6)


def test_reference_keeps_a_flat_frame_flat_and_mirrors_with_its_input():
    rng = np.random.default_rng(5)
    h, w = 40, 56
    depth = rng.uniform(1.0, 30.0, (h, w)).astype(np.float32)
    radius = rng.uniform(0.0, 8.0, (h, w)).astype(np.float32)
    near = rng.random((h, w)) < 0.3
    flat = np.full((h, w, 3), 0.7, np.float32)
    out = dof.reference_gather(flat, depth, radius, aperture=(0, 0.0, 2.0), near=near)
    np.testing.assert_allclose(out, 0.7, rtol=1e-5)  # up to the border, whatever the depths
    # An ellipse is its own mirror image: mirroring the frame mirrors the result, the
    # border included.
    image = rng.random((h, w, 3), dtype=np.float32)
    ap = (0, 0.0, 2.0)
    a = dof.reference_gather(image, depth, radius, aperture=ap, near=near)
    b = dof.reference_gather(image[:, ::-1], depth[:, ::-1], radius[:, ::-1], aperture=ap,
                             near=near[:, ::-1])
    np.testing.assert_allclose(b, a[:, ::-1], atol=1e-6)
    c = dof.reference_gather(image[::-1], depth[::-1], radius[::-1], aperture=ap,
                             near=near[::-1])
    np.testing.assert_allclose(c, a[::-1], atol=1e-6)


# --- parameters and hard cases ---------------------------------------------------------


def test_effect_declares_its_passes_and_strength():
    assert dof.EFFECT.name == "dof" and dof.EFFECT.passes == ("depth",)
    # The render path's own settings are not inputs of the node group.
    sockets = {r.name for r in dof.EFFECT.sockets()}
    assert not sockets & {"blur_lookup", "table_near", "table_far", "use_camera", "quality"}
    image, depth = bench.scene(27, 48)
    out = dof.apply(image, {"depth": depth}, **dict(bench.SETTINGS, max_blur=0.0))
    np.testing.assert_array_equal(out, image)
    assert not dof.EFFECT.is_active({"max_blur": 0.0})


def _finite(image, depth, **settings):
    before = (image.copy(), depth.copy())
    out = dof.apply(image, {"depth": depth}, **{**bench.SETTINGS, **settings})
    assert out.shape == image.shape and out.dtype == np.float32
    assert np.isfinite(out).all()
    np.testing.assert_array_equal(image, before[0])  # inputs untouched
    np.testing.assert_array_equal(depth, before[1])
    return out


def test_bad_image_and_depth_values_give_finite_output():
    image, depth = bench.scene(45, 80)
    image = image.copy()
    image[3, 3], image[5, 5], image[7, 7], image[9, 9] = np.nan, np.inf, -np.inf, 1e30
    depth = depth.copy()
    depth[20, 1:7] = [np.nan, np.inf, -np.inf, 0.0, -5.0, 1e30]
    out = _finite(image, depth)
    assert out.max() <= 65504.0
    _finite(image, depth, near_blur=1.0, debug_view=True)


@pytest.mark.parametrize("shape", [(48, 80), (45, 80), (48, 81)])
@pytest.mark.parametrize("row", [0, 17, -1])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1e30, -70000.0])
def test_a_bad_value_anywhere_gives_the_sanitised_frames_result(shape, row, bad):
    # Where the frame halves exactly it is checked in the bands of its first halving.
    image, depth = bench.scene(*shape)
    image = np.concatenate([image, np.ones(shape + (1,), np.float32)], axis=2)
    image[row, 5, 3] = bad
    got = dof.apply(image, {"depth": depth}, **bench.SETTINGS)
    want = dof.apply(sanitize(image), {"depth": depth}, **bench.SETTINGS)
    np.testing.assert_array_equal(got, want)
    assert np.isfinite(got).all()


@pytest.mark.parametrize("settings", [dict(focus_distance=0.0), dict(focus_distance=1e10),
                                      dict(f_stop=0.5, max_blur=0.25), dict(f_stop=1000.0),
                                      dict(focal_length=5000.0, focus_distance=1.0)])
def test_camera_extremes_give_finite_output(settings):
    image, depth = bench.scene(45, 80)
    _finite(image, depth, **settings)


@pytest.mark.parametrize("shape", [(1, 1), (1, 17), (17, 1), (37, 53), (2, 3)])
def test_small_and_odd_sizes(shape):
    image = np.random.default_rng(3).random(shape + (4,), dtype=np.float32)
    depth = np.geomspace(0.3, 1e10, shape[0] * shape[1]).reshape(shape).astype(np.float32)
    _finite(image, depth, max_blur=0.25, near_blur=1.0)
    single = _finite(image[..., :1], depth, max_blur=0.25, near_blur=1.0, debug_view=True)
    assert single.shape == shape + (1,)
    assert np.isfinite(dof.reference(image, {"depth": depth}, **bench.SETTINGS)).all()


def test_orthographic_camera_leaves_the_frame_sharp():
    image, depth = bench.scene(45, 80)
    out = dof.apply(image, {"depth": depth}, ortho=True, near_blur=1.0, **bench.SETTINGS)
    np.testing.assert_array_equal(out, image)


def test_empty_image():
    for shape in ((0, 5, 3), (4, 0, 3)):
        out = dof.apply(np.zeros(shape, np.float32), {"depth": np.zeros(shape[:2])})
        assert out.shape == shape


@pytest.mark.parametrize("call,match", [
    (lambda: dof.apply(np.zeros((4, 4, 3)), {}), "depth"),
    (lambda: dof.apply(np.zeros((4, 4, 3)), {"depth": np.zeros((4, 5))}), "depth"),
    (lambda: dof.apply(np.zeros((4, 4, 2)), {"depth": np.zeros((4, 4))}), "image"),
    (lambda: dof.apply(np.zeros((4, 4, 3)), {"depth": np.zeros((4, 4))}, f_stop=0.0), "f_stop"),
    (lambda: dof.apply(np.zeros((4, 4, 3)), {"depth": np.zeros((4, 4))}, max_blur=math.nan),
     "max_blur"),
    (lambda: dof.apply(np.zeros((4, 4, 3)), {"depth": np.zeros((4, 4))}, sensor_fit="X"),
     "sensor_fit"),
    (lambda: dof.apply(np.zeros((4, 4, 3)), {"depth": np.zeros((4, 4))}, blur=1.0), "blur"),
])
def test_bad_arguments_raise_clear_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_benchmark_rows_quick():
    rows = bench.run(quick=True)
    fast = next(r for r in rows if r["path"] == "fast")
    assert fast["size"] == "240x135" and fast["error"]["psnr_db"] > 20.0
    assert {"effect", "path", "seconds", "size", "error", "note"} <= set(fast)


def test_full_resolution_tail_is_the_plain_doubling_and_mix(monkeypatch):
    # The unfused tail against the bilinear doubling and mix written out.
    rng = np.random.default_rng(13)
    sharp = rng.uniform(0.0, 4.0, (22, 30, 4)).astype(np.float32)
    blend = rng.uniform(0.0, 4.0, (11, 15, 4)).astype(np.float32)
    radius = rng.uniform(0.0, 6.0, (22, 30)).astype(np.float32)
    t = np.clip(radius * np.float32((1.0 - dof.SHARP_FLOOR) / dof.level_radius(1)),
                0.0, 1.0 - dof.SHARP_FLOOR)
    up = upsample(blend, 22, 30)
    expected = sharp + (up - sharp) * t[..., None]
    assert np.allclose(dof._sharp_mix(blend, sharp, radius), expected, rtol=1e-6, atol=1e-6)
    assert np.allclose(up, bilinear_upsample(blend, 22, 30), atol=1e-6)
    for rows in (1, 2, 3, 11):
        for i0 in range(0, 11 - rows + 1):
            got = dof._double_rows(blend, i0, i0 + rows, np.empty((2 * rows, 15, 4), np.float32))
            assert np.array_equal(got, double_axis(blend, 0)[2 * i0 : 2 * i0 + 2 * rows])


@pytest.mark.parametrize(("shape", "largest"), [
    ((48, 64, 4), 3.0), ((48, 64, 4), 5.0), ((48, 64, 3), 9.0), ((48, 64, 4), 30.0), ((40, 56, 1), 13.0),
    ((4, 6, 4), 20.0), ((45, 61, 4), 30.0), ((46, 62, 3), 9.0)])
def test_octave_one_and_the_tail_in_bands_are_the_stored_blend_bit_for_bit(
        monkeypatch, shape, largest):
    # Octave 1 and the tail made band by band (levels never stored whole) against the
    # blend built level by level and doubled whole, for any band size.
    rng = np.random.default_rng(5)
    image = rng.uniform(0.0, 8.0, shape).astype(np.float32)
    radius = rng.uniform(0.0, largest, shape[:2]).astype(np.float32)
    radius[0, 0] = largest
    n = dof.levels_needed(largest)
    top = dof.level_spec(n)[0]
    sizes, scaled = dof._pyramid(image, top)
    _, radii = dof._pyramid(radius, top)
    levels = dof._Levels(scaled, dof._min_pyramid(radius, top))
    blend = dof._interleaved(dof._blend_down(levels, radii, sizes, n, 1))
    expected = dof._sharp_mix(blend, image, radius)
    for band in (2, 4, 6, 1 << 20):
        monkeypatch.setattr(dof, "TAIL_BAND", band)
        assert np.array_equal(dof.blend_levels(image, radius), expected), band


@pytest.mark.parametrize("shape", [(48, 64, 4), (48, 64, 3), (40, 56, 1), (46, 62, 4)])
def test_near_layer_in_bands_is_the_whole_layer_bit_for_bit(monkeypatch, shape):
    # The near layer doubled and mixed band by band against the layer upsampled whole
    # and mixed by the formula written out, for any band size.
    rng = np.random.default_rng(8)
    sharp = rng.uniform(0.0, 8.0, shape).astype(np.float32)
    near = rng.uniform(0.0, 12.0, shape[:2]).astype(np.float32)
    near[near < 4.0] = 0.0
    n = dof.levels_needed(float(near.max()))
    pyramid = dof._pyramid(sharp, dof.level_spec(n)[0])
    base = rng.uniform(0.0, 8.0, shape).astype(np.float32)
    layer = dof._near_layer(near, *pyramid)
    colour, coverage = np.moveaxis(layer[:-1], 0, 2), layer[-1]
    excess = np.clip(coverage - (1.0 - dof.hat_weight(near, 0, n)), 0.0, 1.0) * np.float32(0.7)
    layer = colour / np.maximum(coverage, np.float32(1e-6))[..., None]
    expected = base + (layer - base) * excess[..., None]
    for band in (2, 4, 6, 1 << 20):
        monkeypatch.setattr(dof, "NEAR_BAND", band)
        got = base.copy()
        dof._near_tail(got, dof._near_sums(near, *pyramid), near, n, 0.7)
        assert np.array_equal(got, expected), band


def test_blur_lookup_is_a_set_option_and_a_preset_setting(tmp_path):
    from addon import presets
    from addon.core import pipeline

    chain = pipeline.parse_set(["dof.blur_lookup=table_w", "dof.table_far=300"],
                               [("dof", {})])
    assert pipeline.normalise(chain)[0][1]["blur_lookup"] == "table_w"
    with pytest.raises(ValueError, match="blur_lookup"):
        pipeline.parse_set(["dof.blur_lookup=w"], [("dof", {})])
    path = presets.export_chain(str(tmp_path / "look.json"), chain, name="look")
    back = presets.import_chain(path)
    assert back[0][1]["blur_lookup"] == "table_w" and back[0][1]["table_far"] == 300.0


def test_banded_coc_and_halving_do_not_depend_on_the_band(monkeypatch):
    rng = np.random.default_rng(21)
    depth = rng.uniform(0.01, 40.0, (17, 23)).astype(np.float32)
    depth[3, 4], depth[5, 6], depth[7, 8] = np.nan, -np.inf, 1e10
    image = rng.uniform(0.0, 9.0, (18, 24, 4)).astype(np.float32)
    camera = dict(focal_length_mm=50.0, sensor_width_mm=36.0, image_width=23,
                  image_height=17, f_stop=1.4, focus_distance_m=3.0)
    results = []
    for coc_band, halve_band in ((1, 1), (1 << 30, 1 << 20)):
        monkeypatch.setattr(dof, "COC_BAND_BYTES", coc_band)
        monkeypatch.setattr(dof, "HALVE_BAND", halve_band)
        results.append((dof.signed_coc_px(depth, **camera), dof._downsample(image, 9, 12)))
    for a, b in zip(*results, strict=True):
        assert np.array_equal(a, b)
    coc, half = results[0]
    assert coc[3, 4] == pytest.approx(dof.signed_coc_px(1e10, **camera))  # NaN: background
    for empty in ((0, 5), (5, 0), (0,)):
        assert dof.signed_coc_px(np.zeros(empty), **camera).shape == empty
    # Rows summed first: within 1 ulp of the box average's own order of sums.
    np.testing.assert_allclose(half, area_downsample(image, 9, 12), rtol=2.5e-7, atol=0)
