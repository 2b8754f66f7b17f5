"""Depth of field, bokeh quality: the aperture kernels, the highlight sprites' shape and
energy, agreement with the exact reference, and hard inputs."""

import math

import numpy as np
import pytest

from addon.core import dof, dof_bokeh
from addon.dev.bench import dof as bench
from addon.dev.bench.measure import psnr

#: A kernel's weights sum to one to float32 rounding.
SUM_TOL = 1e-5
#: Hexagon inscribed in its circle: area 3 sqrt(3) / (2 pi) of the circle's.
HEXAGON_AREA = 3 * math.sqrt(3) / (2 * math.pi)
#: Coverage integrated on an 8x8 grid per texel: area within 2% at 12 texels radius.
AREA_RTOL = 0.02
#: Bokeh against the exact reference on the benchmark scene at 240x135 (measured
#: 33.8 dB; the fast path measures 26.3 dB there).
REFERENCE_PSNR_DB = 32.5
#: A lone highlight keeps its energy to 1% (the layers' normalisation, sprite splats).
ENERGY_RTOL = 0.01
#: A frame varying along y only: every column within float32 rounding of the middle's.
BORDER_ATOL = 1e-5
#: Tiled against one tile: float32 sums in another order.
TILE_ATOL = 1e-5
#: Inside a blurred near object, the far background shows by less than this.
HIDDEN_ATOL = 1e-4
#: An anamorphic layer's response may miss the exact kernel by this much more (L1 of
#: unit energy) than a round one's at the same radius.
LAYER_L1_SLACK = 0.02

CAMERA = dict(focal_length=50.0, sensor_width=36.0, f_stop=1.0, focus_distance=5.0)
#: A lens that gives the lone light at 50 m a 6 px radius on a 192 px wide frame.
WIDE_OPEN = dict(CAMERA, f_stop=0.2, max_blur=0.25)


def _moments(kern):
    k = kern.shape[0] // 2
    y, x = np.mgrid[-k : k + 1, -k : k + 1].astype(np.float64)
    w = kern / kern.sum()
    return (w * x * x).sum(), (w * y * y).sum(), (w * x).sum(), (w * y).sum()


def test_circle_kernel_is_normalised_round_and_centred():
    kern = dof_bokeh.aperture_kernel(6.3)
    assert kern.sum() == pytest.approx(1.0, abs=SUM_TOL)
    xx, yy, x, y = _moments(kern)
    assert xx == pytest.approx(yy, rel=1e-6) and abs(x) < 1e-9 and abs(y) < 1e-9
    assert xx == pytest.approx(6.3**2 / 4, rel=0.03)  # a uniform disc: R^2 / 4 per axis


def test_polygon_and_anamorphic_kernels_have_the_camera_shape():
    # Raw coverage (before normalisation) is the area; the circle's is pi R^2.
    r = 12.0
    circle = (dof_bokeh.inside_aperture(*_grid(r), 0, 0.0, 1.0)).mean() * (2 * r + 2) ** 2
    hexagon = (dof_bokeh.inside_aperture(*_grid(r), 6, 0.0, 1.0)).mean() * (2 * r + 2) ** 2
    assert circle == pytest.approx(math.pi * r * r, rel=AREA_RTOL)
    assert hexagon / circle == pytest.approx(HEXAGON_AREA, rel=AREA_RTOL)
    xx, yy, _, _ = _moments(dof_bokeh.aperture_kernel(8.0, 0, 0.0, 2.0))
    assert yy / xx == pytest.approx(4.0, rel=0.05)  # ratio 2: half as wide as tall
    # Six blades, rotation 0: a vertex straight up (Cycles' polygon), a flat side at x.
    up = dof_bokeh.inside_aperture(0.0, 0.99, 6, 0.0, 1.0)
    side = dof_bokeh.inside_aperture(0.99, 0.0, 6, 0.0, 1.0)
    assert up and not side


def _grid(r):
    s = np.linspace(-(r + 1), r + 1, 801)
    return s[None, :] / r, s[:, None] / r


def test_odd_blades_turn_by_180_degrees_in_the_near_field():
    far = dof_bokeh.aperture_kernel(7.0, 3, 0.0, 1.0)
    near = dof_bokeh.aperture_kernel(7.0, 3, 0.0, 1.0, flip=True)
    np.testing.assert_allclose(near, far[::-1, ::-1], atol=1e-7)
    assert _moments(far)[2] * _moments(near)[2] < 0  # the centroid moves to the other side


def test_gauge_is_the_radius_on_the_boundary():
    for aperture in ((0, 0.0, 1.0), (6, 0.3, 1.0), (5, 0.0, 2.0)):
        for angle in np.linspace(0, 2 * math.pi, 13):
            x, y = math.cos(angle), math.sin(angle)
            g, slope = dof_bokeh.aperture_gauge(x, y, aperture)
            inside = dof_bokeh.inside_aperture(x / (g * 1.001), y / (g * 1.001), *aperture)
            outside = dof_bokeh.inside_aperture(x / (g * 0.999), y / (g * 0.999), *aperture)
            assert inside and not outside and slope > 0


def _lone_light(h=96, w=192, depth=50.0, value=50.0):
    image = np.full((h, w, 3), 0.0, np.float32)
    image[h // 2, w // 2] = value
    return image, np.full((h, w), depth, np.float32)


def test_a_lone_far_highlight_becomes_a_disc_of_its_radius_with_its_energy():
    image, depth = _lone_light()
    settings = WIDE_OPEN
    out = dof.apply(image, {"depth": depth}, quality="bokeh", **settings)
    want_r = float(dof.signed_radius(depth, dof.EFFECT.settings(settings))[0, 0])
    assert out.sum() == pytest.approx(image.sum(), rel=ENERGY_RTOL)
    lit = out[..., 0] > 0.25 * out[..., 0].max()
    radius = math.sqrt(lit.sum() / math.pi)
    assert radius == pytest.approx(want_r, abs=1.0)
    # Hard-edged: inside the disc the level is flat (a Gaussian would fall by half).
    assert want_r == pytest.approx(6.0, rel=0.01)
    cy, cx = 48, 96
    ring = out[cy, cx + int(0.6 * want_r), 0] / out[cy, cx, 0]
    assert ring > 0.8


@pytest.mark.parametrize("ratio", [1.0, 0.5])
def test_a_frame_that_varies_along_y_only_blurs_the_same_in_every_column(ratio):
    # Past the frame the lens sees what continues there: the border is extended, so
    # the border columns blur like the middle one (renormalising over the part of the
    # disc inside the frame would weigh the rows of a border pixel by half-disc chords);
    # below ratio 1 the aperture is radius / ratio wide, and the extension as wide.
    h, w = 64, 96
    rows = (0.2 + 0.6 * (np.arange(h) // 6 % 2)).astype(np.float32)
    image = np.repeat(np.repeat(rows[:, None, None], w, axis=1), 3, axis=2)
    depth = np.full((h, w), 1e10, np.float32)
    out = dof.apply(image, {"depth": depth}, quality="bokeh", aperture_ratio=ratio,
                    **WIDE_OPEN)
    assert out[:, w // 2].std() > 0.05  # blurred, not flattened
    np.testing.assert_allclose(out, np.repeat(out[:, w // 2 : w // 2 + 1], w, axis=1),
                               atol=BORDER_ATOL)


def test_a_blurred_near_object_hides_the_far_field_behind_it():
    # A near square (radius about -4 px) over a far background (about +11 px): a ray
    # through the lens from a pixel deeper inside the square than its own radius meets
    # the square, so none of the background shows there.
    h, w = 96, 160
    settings = dict(CAMERA, f_stop=0.25, focus_distance=2.0, max_blur=0.25)
    image = np.full((h, w, 3), 0.8, np.float32)
    depth = np.full((h, w), 1e10, np.float32)
    image[28:68, 50:110] = 0.1
    depth[28:68, 50:110] = 1.5
    r = dof.signed_radius(depth, dof.EFFECT.settings(settings))
    assert r[48, 80] == pytest.approx(-3.7, abs=0.1) and r[0, 0] == pytest.approx(11.1, abs=0.1)
    out = dof.apply(image, {"depth": depth}, quality="bokeh", near_blur=1.0, **settings)
    inner = out[34:62, 56:104]  # 6 px and more inside the square
    np.testing.assert_allclose(inner, 0.1, atol=HIDDEN_ATOL)


def test_the_edge_of_an_in_focus_subject_keeps_the_backgrounds_blur():
    settings = dof.EFFECT.settings(dict(CAMERA, f_stop=0.1, max_blur=0.25))
    depth = np.full((20, 60), 40.0, np.float32)
    depth[5:15, 10:20] = 5.0  # at the focus distance: sharp
    depth[2, 2] = 10.0  # a small far light on the farther background
    r = dof.bokeh_radius(depth, settings)
    far = float(dof.signed_radius(depth, settings)[0, 0])
    assert far > 1.0 and r[10, 15] == 0.0
    assert r[10, 9] == pytest.approx(far)  # beside the subject: the background's blur
    assert r[1:4, 1:4] == pytest.approx(np.full((3, 3), r[2, 2]))  # the light's ring


@pytest.mark.parametrize("ratio", [0.25, 1.0, 2.5])
def test_the_tiles_do_not_change_the_result(monkeypatch, ratio):
    # Tiles only skip work: one tile over the whole frame gives the same picture, also
    # when a ratio under 1 makes the aperture wider than its radius (a layer's boxes
    # must reach as far as its blur does).
    image, depth = bench.scene(64, 160)
    depth[20:28, 40:52] = 10.0
    image[20:28, 40:52] = 0.9
    got = []
    for tile in (dof_bokeh.TILE_TEXELS, 4096):
        monkeypatch.setattr(dof_bokeh, "TILE_TEXELS", tile)
        got.append(dof.apply(image, {"depth": depth}, quality="bokeh",
                             aperture_ratio=ratio, **WIDE_OPEN))
    np.testing.assert_allclose(got[0], got[1], atol=TILE_ATOL)


def _layer_impulse_error(radius, ratio):
    """L1 distance of the bokeh quality's response to a dim point (a layer, not a
    sprite) of uniform ``radius`` from the exact aperture kernel (unit energy)."""
    h = w = 128
    image = np.zeros((h, w, 3), np.float32)
    image[64, 64] = 0.5  # under HIGHLIGHT_MIN: no sprite
    signed = np.full((h, w), radius, np.float32)
    out = dof_bokeh.bokeh(image, signed, 1.0, aperture=(0, 0.0, ratio))[..., 0] / 0.5
    kern = dof_bokeh.aperture_kernel(float(radius), 0, 0.0, ratio)[::-1]  # dy up
    k = kern.shape[0] // 2
    want = np.zeros((h, w), np.float32)
    want[64 - k : 64 + k + 1, 64 - k : 64 + k + 1] = kern
    return float(np.abs(out - want).sum())


@pytest.mark.parametrize("ratio", [2.0, 3.0])
def test_an_anamorphic_layer_is_drawn_as_well_as_a_round_one(ratio):
    # A layer's octave comes from the aperture's narrower axis: chosen from its height,
    # a ratio-2 kernel of 10 px is 1.2 texels wide at octave 2, and the area scaling's
    # own blur and the texel grid decide its width (the old error: 0.25-0.45, against
    # the round kernel's 0.16-0.29 at the same radii).
    radii = [r for r in dof_bokeh.bin_radii(30.0) if 7.0 < r < 30.0]
    for r in radii:
        round_err = _layer_impulse_error(r, 1.0)
        assert _layer_impulse_error(r, ratio) <= round_err + LAYER_L1_SLACK, r


@pytest.mark.parametrize("ratio", [0.5, 1.0, 2.0])
def test_octave_kernels_shrink_each_axis_by_what_the_scaling_blurs(ratio):
    # The area scaling to octave o and the bilinear way back blur by (4**o - 1) / 4 px^2
    # per axis: the kernel's two semi-axes (in px) shrink so that adding it gives the
    # aperture's own, R tall and R / ratio wide.
    radius, octave = 16.0, 2
    rho, (_, _, shrunk) = dof_bokeh.octave_kernel(radius, octave, (0, 0.0, ratio))
    n, spread = 2**octave, 4**octave - 1
    assert (rho * n) ** 2 + spread == pytest.approx(radius**2, rel=1e-6)
    assert (rho * n / shrunk) ** 2 + spread == pytest.approx((radius / ratio) ** 2, rel=1e-3)


def test_layer_tiles_make_disjoint_boxes_over_every_marked_tile():
    rng = np.random.default_rng(3)
    marks = rng.random((9, 13)) < 0.3
    marks[4] = False
    covered = np.zeros((9 * 16, 13 * 16 - 5), int)
    for core, box in dof_bokeh._bin_boxes(marks, 16, 7, covered.shape):
        covered[core] += 1
        assert all(b.start <= c.start and c.stop <= b.stop for c, b in zip(core, box, strict=True))
    assert covered.max() == 1
    want = np.kron(marks, np.ones((16, 16), int))[:, : covered.shape[1]]
    assert (covered[want > 0] == 1).all()


def test_bokeh_quality_is_close_to_the_exact_reference():
    image, depth = bench.scene(135, 240)
    passes = {"depth": depth}
    ref = dof.reference(image, passes, **bench.SETTINGS)
    bok = dof.apply(image, passes, quality="bokeh", near_blur=1.0, **bench.SETTINGS)
    fast = dof.apply(image, passes, **bench.SETTINGS)
    assert psnr(bok, ref) > REFERENCE_PSNR_DB
    assert psnr(bok, ref) > psnr(fast, ref) + 2.0


def test_fast_quality_is_the_default_and_unchanged():
    image, depth = bench.scene(45, 80)
    passes = {"depth": depth}
    a = dof.apply(image, passes, **bench.SETTINGS)
    b = dof.apply(image, passes, quality="fast", aperture_blades=6, aperture_ratio=2.0,
                  **bench.SETTINGS)
    np.testing.assert_array_equal(a, b)  # the aperture shapes the bokeh quality only


def test_reference_takes_the_aperture_shape():
    image, depth = _lone_light(value=10.0)
    out = dof.reference(image, {"depth": depth}, aperture_ratio=2.0, **WIDE_OPEN)
    lit = out[..., 0] > 0.25 * out[..., 0].max()
    rows, cols = np.flatnonzero(lit.any(axis=1)), np.flatnonzero(lit.any(axis=0))
    tall, wide = rows[-1] - rows[0] + 1, cols[-1] - cols[0] + 1
    assert tall / wide == pytest.approx(2.0, rel=0.15)
    assert out.sum() == pytest.approx(image.sum(), rel=ENERGY_RTOL)


@pytest.mark.parametrize("shape", [(1, 1, 3), (1, 7, 3), (5, 1, 4), (6, 9, 1), (0, 4, 3)])
def test_tiny_and_empty_frames(shape):
    image = np.full(shape, 2.0, np.float32)
    depth = np.full(shape[:2], 1e10, np.float32)
    out = dof.apply(image, {"depth": depth}, quality="bokeh", **dict(CAMERA, max_blur=0.25))
    assert out.shape == shape and np.isfinite(out).all()
    np.testing.assert_allclose(out, 2.0, rtol=1e-4)  # a flat frame stays flat


def test_hard_depths_and_colours_stay_finite():
    image, depth = bench.scene(40, 64)
    image[0, 0] = np.nan
    image[1, 1] = np.inf
    image[2, 2] = 1e30
    depth[3, :] = np.nan
    depth[4, :] = np.inf
    depth[5, :] = -np.inf
    depth[6, :] = 0.0
    out = dof.apply(image, {"depth": depth}, quality="bokeh", aperture_blades=5,
                    **bench.SETTINGS)
    assert np.isfinite(out).all()


def test_nothing_blurred_returns_the_frame():
    image, depth = bench.scene(30, 50)
    out = dof.apply(image, {"depth": depth}, quality="bokeh", **dict(bench.SETTINGS,
                                                                     max_blur=0.0))
    np.testing.assert_array_equal(out, image)


def test_bad_quality_and_aperture_are_refused():
    image, depth = bench.scene(8, 8)
    with pytest.raises(ValueError, match="quality"):
        dof.apply(image, {"depth": depth}, quality="pretty")
    with pytest.raises(ValueError, match="aperture_ratio"):
        dof.apply(image, {"depth": depth}, quality="bokeh", aperture_ratio=0.0)
    with pytest.raises(ValueError, match="aperture_blades"):
        dof_bokeh.check_aperture(2.5, 0.0, 1.0)


def test_shipped_looks_carry_no_lens_values_the_scene_camera_replaces():
    from addon.presets import files

    lens = {"focal_length", "sensor_width", "f_stop", "focus_distance", "aperture_blades",
            "aperture_rotation", "aperture_ratio"}
    assert lens <= {p.name for p in dof.PARAMS}
    for name in files.library():
        for item in files.load_library(name)["chain"]:
            settings = item.get("settings", {})
            if item["effect"] == "dof" and settings.get("use_camera", True):
                assert not lens & set(settings), name


def test_the_result_does_not_depend_on_the_thread_count(monkeypatch):
    from addon.core import threads

    image, depth = bench.scene(90, 160)
    got = []
    for count in ("1", "3"):
        monkeypatch.setenv(threads.ENV, count)
        got.append(dof.apply(image, {"depth": depth}, quality="bokeh", near_blur=1.0,
                             aperture_blades=6, **bench.SETTINGS))
    np.testing.assert_array_equal(got[0], got[1])


def test_thin_lens_page_states_each_target_from_the_rows():
    from addon.dev.bench import thin_lens

    def row(scene, method, db, seconds):
        return {"scene": scene, "method": method, "error": {"psnr_db": db},
                "seconds": seconds, "path": method, "size": "640x360", "note": ""}

    rows = [row("lights", "defocus", 31.0, 6.0), row("lights", "bokeh", 33.5, 0.5),
            row("lights", "group", 32.0, 0.1), row("close", "defocus", 37.0, 9.0),
            row("close", "bokeh", 38.99, 0.4)]
    timing = [{"method": "fast", "seconds": 0.25, "path": "fast", "size": "", "note": ""},
              {"method": "fast_near", "seconds": 0.5, "path": "fast", "size": "", "note": ""},
              {"method": "bokeh", "seconds": 1.25, "path": "bokeh", "size": "", "note": ""}]
    lines = thin_lens.targets(rows, timing).splitlines()
    assert "bokeh +2.50 dB (met)" in lines[0] and "group +1.00 dB (missed)" in lines[0]
    assert "group time 1/60 of Defocus (met)" in lines[0]
    assert "bokeh +1.99 dB (missed)" in lines[1] and "group: not measured" in lines[1]
    # Like for like (both spreading the near field) 2.5x: met; the plain fast path 5x.
    assert "bokeh 2.5x the wall time" in lines[2] and "(near blur 1; met" in lines[2]
    assert "5.0x the fast path without it (missed)" in lines[2]
    page = thin_lens.page(rows, timing, "test machine")
    assert "| close | - | 37.00 dB, 9 s | - | 38.99 dB, 0.4 s | - | - |" in page
