"""Water heightfield: stability limit, energy, the analytic dispersion relation,
seamless wrapping, normals and their mips, hard cases."""

import math

import numpy as np
import pytest

from addon.core import water
from addon.core.image import area_downsample
from addon.core.water import Water

#: Amplitude agreement between a simulated Fourier mode and the analytic solution
#: (float32 state, a few hundred steps).
MODE_TOL = 2e-4
#: Relative drift of a conserved quantity (energy, mean height) over a few hundred
#: float32 steps.
FLOAT32_DRIFT = 2e-3
UNIT_TOL = 1e-3


# -- stability -----------------------------------------------------------------


@pytest.mark.parametrize("k", [0.5000001, 0.6, 1.0, 10.0])
def test_k_above_half_is_refused_with_the_stability_limit(k):
    with pytest.raises(ValueError, match=r"k: must be in \(0, 0.5\].*stable only for k <= 1/2"):
        Water(8, 8, k=k)
    with pytest.raises(ValueError, match="k <= 1/2"):
        water.dispersion(k, 30.0, 0.1, 0.2)


@pytest.mark.parametrize("k", [0.0, -0.1, math.nan, math.inf, "0.3", True])
def test_bad_k_is_refused(k):
    with pytest.raises(ValueError, match="k: "):
        Water(8, 8, k=k)


def test_k_half_is_allowed_and_its_checkerboard_grows_linearly_without_damping():
    # The megademo form k = 1/2 sits exactly on the limit: the checkerboard mode has a
    # double root at -1, so from h = pattern, h_prev = 0 its amplitude is (-1)^n (n + 1).
    w = Water(6, 6, k=0.5, half_life=math.inf)
    yy, xx = np.mgrid[0:6, 0:6]
    pattern = ((-1.0) ** (yy + xx)).astype(np.float32)
    w.h = pattern
    w.step(20)
    assert np.allclose(w.h, pattern * 21.0, atol=1e-4)


# -- energy ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "shape, edge",
    [((24, 20), "clamp"), ((17, 9), "wrap"), ((2, 7), "wrap"), ((1, 5), "wrap"), ((3, 1), "clamp")],
)
def test_energy_is_multiplied_by_the_damping_factor_each_step(shape, edge):
    w = Water(*shape, k=0.3, half_life=12.0, edge=edge)
    w.h = np.random.default_rng(2).standard_normal(shape)
    w.step()
    for _ in range(40):
        before = w.energy()
        w.step()
        assert w.energy() == pytest.approx(before * w.damping, rel=1e-4)
        assert w.energy() > 0


def test_energy_is_conserved_without_damping():
    w = Water(20, 20, k=0.4, half_life=math.inf)
    w.add_drop(10, 3, radius=5, amount=1.0)
    w.step()
    start = w.energy()
    w.step(300)
    assert w.energy() == pytest.approx(start, rel=FLOAT32_DRIFT)


def test_random_drops_for_100000_steps_stay_finite_and_energy_never_grows():
    # Drops add energy; a step never does (it multiplies it by d < 1). k = 1/2 is the
    # hardest case: the stability limit.
    w = Water(32, 32, k=0.5, half_life=30.0, edge="wrap")
    energy = w.energy()
    peak = 0.0
    rng = np.random.default_rng(7)
    for _ in range(100_000):
        if rng.random() < 0.05:
            y, x = rng.uniform(0, 32, 2)
            w.add_drop(y, x, radius=3.0, amount=rng.uniform(-1.0, 1.0))
            energy = w.energy()
        w.step()
        after = w.energy()
        assert 0.0 <= after <= energy
        energy, peak = after, max(peak, after)
    assert np.isfinite(w.h).all() and np.isfinite(w.h_prev).all()
    assert np.abs(w.h).max() < 10.0
    assert 0.0 < peak < 1e4


def test_a_long_still_pond_decays_to_zero_without_subnormal_heights():
    # Subnormal float32 values make every step many times slower; they are flushed.
    w = Water(16, 16, k=0.25, half_life=10.0)
    w.add_drop(8, 8, radius=4, amount=1.0)
    w.step(1500)  # 0.5^150: far below the float32 subnormal range
    tiny = np.abs(w.h)
    assert np.count_nonzero(tiny) == 0 and np.count_nonzero(w.h_prev) == 0


# -- exact reference: the dispersion relation --------------------------------------


def _mode_amplitudes(w, pattern, steps):
    norm = float(np.sum(pattern * pattern))
    amps = []
    for _ in range(steps):
        w.step()
        amps.append(float(np.sum(w.h * pattern)) / norm)
    return np.array(amps)


@pytest.mark.parametrize("half_life", [math.inf, 40.0])
@pytest.mark.parametrize("k", [0.5, 0.25, 0.05])
@pytest.mark.parametrize("m, n", [(3, 5), (1, 0), (16, 8)])
def test_single_fourier_mode_matches_analytic_frequency_and_decay(k, half_life, m, n):
    size_y, size_x = 32, 48
    kx, ky = 2 * np.pi * m / size_x, 2 * np.pi * n / size_y
    omega, decay = water.dispersion(k, half_life, kx, ky)
    yy, xx = np.mgrid[0:size_y, 0:size_x]
    pattern = np.cos(kx * xx + ky * yy).astype(np.float32)
    w = Water(size_y, size_x, k=k, half_life=half_life)
    # A standing mode A_n = decay^n cos(omega n): A_0 = 1, A_-1 = cos(omega) / decay.
    w.h = pattern
    w.h_prev = pattern * np.float32(np.cos(omega) / decay)
    steps = np.arange(1, 201)
    expected = decay**steps * np.cos(omega * steps)
    got = _mode_amplitudes(w, pattern, steps.size)
    assert np.abs(got - expected).max() < MODE_TOL
    # The energy left in every other mode stays at rounding level.
    residual = w.h - np.float32(got[-1]) * pattern
    assert np.abs(residual).max() < MODE_TOL


def test_closed_basin_modes_are_cosines_with_the_same_dispersion():
    size_y, size_x, m = 16, 24, 5
    kx = np.pi * m / size_x
    omega, decay = water.dispersion(0.35, 25.0, kx, 0.0)
    pattern = np.tile(np.cos(kx * (np.arange(size_x) + 0.5)), (size_y, 1)).astype(np.float32)
    w = Water(size_y, size_x, k=0.35, half_life=25.0, edge="clamp")
    w.h = pattern
    w.h_prev = pattern * np.float32(np.cos(omega) / decay)
    steps = np.arange(1, 151)
    got = _mode_amplitudes(w, pattern, steps.size)
    assert np.abs(got - decay**steps * np.cos(omega * steps)).max() < MODE_TOL


def test_dispersion_limits():
    # Undamped long waves travel at c = sqrt(k) texels per step.
    omega, decay = water.dispersion(0.25, math.inf, 1e-3, 0.0)
    assert omega / 1e-3 == pytest.approx(np.sqrt(0.25), rel=1e-5) and decay == 1.0
    # Damping h' *= d makes even the mean level oscillate back to rest, at
    # cos(omega) = sqrt(d), and decays every mode by the same sqrt(d) per step.
    omega, decay = water.dispersion(0.25, 10.0, 0.0, 0.0)
    assert omega == pytest.approx(np.arccos(0.5 ** (1 / 10)), rel=1e-9)
    assert decay == pytest.approx(0.5 ** (1 / 10), rel=1e-12)
    # The checkerboard: a quarter turn per step at k = 1/4, half a turn at k = 1/2.
    omega, decay = water.dispersion(0.25, math.inf, np.pi, np.pi)
    assert omega == pytest.approx(np.pi / 2) and decay == pytest.approx(1.0)
    omega, decay = water.dispersion(0.5, math.inf, np.pi, np.pi)
    assert omega == pytest.approx(np.pi) and decay == pytest.approx(1.0)
    _, decays = water.dispersion(0.5, 7.0, np.linspace(0, np.pi, 9), np.linspace(0, np.pi, 9))
    assert np.allclose(decays, 0.5 ** (1 / 7), rtol=1e-12)
    with pytest.raises(ValueError, match="half_life"):
        water.dispersion(0.25, 0.0, 0.1, 0.1)
    with pytest.raises(ValueError, match="kx, ky"):
        water.dispersion(0.25, 5.0, np.nan, 0.1)


# -- tiling --------------------------------------------------------------------------


def test_wrap_borders_tile_seamlessly():
    # A drop on the corner evolves exactly as one in the middle, shifted: the wrapped
    # field is translation invariant, so its edge columns continue each other.
    corner = Water(40, 56, k=0.45, half_life=50.0)
    middle = Water(40, 56, k=0.45, half_life=50.0)
    corner.add_drop(1, 2, radius=6, amount=1.0)
    middle.add_drop(21, 30, radius=6, amount=1.0)
    corner.step(60)
    middle.step(60)
    assert np.array_equal(corner.h, np.roll(middle.h, (-20, -28), axis=(0, 1)))
    tiled = np.tile(corner.h, (2, 2))
    seam = np.abs(tiled[:, 56] - tiled[:, 55]).max()
    inner_steps = np.abs(np.diff(corner.h, axis=1)).max()
    assert 0 < seam <= inner_steps
    n = water.normals(corner.h, strength=3.0)
    shifted = water.normals(np.roll(corner.h, 7, axis=1), strength=3.0)
    assert np.array_equal(np.roll(n, 7, axis=1), shifted)


def test_clamp_edge_reflects_and_keeps_the_mean_height():
    w = Water(20, 20, k=0.4, half_life=math.inf, edge="clamp")
    w.add_drop(0, 0, radius=5, amount=1.0)
    w.h_prev = w.h
    start = float(w.h.sum())
    w.step(200)
    assert float(w.h.sum()) == pytest.approx(start, rel=FLOAT32_DRIFT)


def test_fast_path_matches_the_roll_reference_bit_for_bit(monkeypatch):
    # Bands of 64 KiB: the wide grids below span several bands, the last one partial.
    monkeypatch.setattr(water, "BAND_BYTES", 64 * 1024)
    rng = np.random.default_rng(3)
    for edge in ("wrap", "clamp"):
        for shape in [(3, 3), (5, 7), (33, 17), (4, 64), (100, 1024), (97, 3000)]:
            w = Water(*shape, k=0.3, half_life=9.0, edge=edge)
            w.h = rng.standard_normal(shape)
            h, p = w.h.copy(), w.h_prev.copy()
            w.step()
            scale = np.float32((2 - 4 * 0.3) / 0.3)
            t = water._neighbour_sum_reference(h, edge, scale)
            expected = t * np.float32(w.damping * 0.3) - p * np.float32(w.damping)
            assert np.array_equal(w.h, expected), (edge, shape)


@pytest.mark.parametrize("threads", ["1", "3"])
def test_flush_within_the_banded_step_is_the_flush_after_it(monkeypatch, threads):
    # Eight steps (the eighth flushes) in bands of 1, 3 and many rows, on 1 and 3
    # threads, against the reference steps and a flush of the whole field after the
    # eighth, bit for bit; the field holds heights on both sides of FLUSH_BELOW.
    monkeypatch.setenv("RTFX_THREADS", threads)
    rng = np.random.default_rng(8)
    for edge in ("wrap", "clamp"):
        for shape in [(30, 3), (33, 17), (64, 40)]:
            # Heights of order 1 in the first rows, 1e-24 elsewhere: the rows more
            # than eight steps away from the first ones stay below FLUSH_BELOW.
            h0, p0 = rng.standard_normal((2,) + shape) * 1e-24
            h0[:3], p0[:3] = rng.standard_normal((2, 3, shape[1]))
            h0, p0 = h0.astype(np.float32), p0.astype(np.float32)
            h, p = h0.copy(), p0.copy()
            w0 = Water(*shape, k=0.3, half_life=9.0, edge=edge)
            scale = w0._scale()
            for _ in range(water.FLUSH_EVERY):
                t = water._neighbour_sum_reference(h, edge, scale)
                h, p = t * np.float32(w0.damping * 0.3) - p * np.float32(w0.damping), h
            tiny = (np.abs(h) < water.FLUSH_BELOW) & (h != 0)
            assert tiny.sum() > 5 * shape[1] and (np.abs(h) >= water.FLUSH_BELOW).sum() > 5
            h[np.abs(h) < water.FLUSH_BELOW] = 0.0
            p[np.abs(p) < water.FLUSH_BELOW] = 0.0
            for band_rows in (1, 3, 1 << 20):
                monkeypatch.setattr(water, "BAND_BYTES", 4 * shape[1] * band_rows)
                w = Water(*shape, k=0.3, half_life=9.0, edge=edge)
                w.h, w.h_prev = h0, p0
                w.step(water.FLUSH_EVERY)
                assert np.array_equal(w.h, h) and np.array_equal(w.h_prev, p), (edge, shape)


# -- drops, state -----------------------------------------------------------------


def test_drop_shape_and_wrap():
    w = Water(16, 16, edge="wrap")
    w.add_drop(0, 0, radius=4, amount=2.0)
    assert w.h[0, 0] == pytest.approx(2.0)
    assert w.h[0, 2] == pytest.approx(1.0) and w.h[0, -2] == pytest.approx(1.0)
    assert w.h[0, 4] == 0 and w.h[4, 0] == 0
    c = Water(16, 16, edge="clamp").add_drop(0, 0, radius=4, amount=2.0)
    assert np.array_equal(c.h[:4, :4], w.h[:4, :4]) and c.h.sum() == c.h[:4, :4].sum()
    far = Water(8, 8, edge="clamp").add_drop(100, 100, radius=2, amount=1.0)
    assert not far.h.any()


def test_rain_is_deterministic_and_state_round_trips():
    a = Water(24, 24, seed=11)
    b = Water(24, 24, seed=11)
    for _ in range(30):
        a.rain(0.5, size=2.0, amount=0.5).step()
        b.rain(0.5, size=2.0, amount=0.5).step()
    assert np.array_equal(a.h, b.h) and a.h.any()
    c = Water.from_state(a.state())
    d = a.copy()
    for x in (a, c, d):
        x.rain(3.0, size=2.0, amount=0.5).step(5)
    assert np.array_equal(a.h, c.h) and np.array_equal(a.h, d.h) and c.frame == a.frame == 35
    d.h[...] = 0
    assert a.h.any()
    with pytest.raises(ValueError, match="state"):
        Water.from_state({"h": np.zeros((2, 2))})
    as_arrays = {k: np.asarray(v) if k != "rng" else v for k, v in a.state().items()}
    assert np.array_equal(Water.from_state(as_arrays).h, a.h)
    for key, bad in (("frame", 1.5), ("rng", {"state": 1}), ("h", np.zeros(4)), ("k", 0.7)):
        with pytest.raises(ValueError, match="state|k: "):
            Water.from_state({**a.state(), key: bad})


def test_add_height_and_setters_do_not_alias_inputs():
    w = Water(4, 5)
    delta = np.full((4, 5), 0.25, np.float32)
    w.add_height(delta)
    w.h[...] += 1
    assert delta[0, 0] == np.float32(0.25)
    with pytest.raises(ValueError, match=r"delta: expected shape \(4, 5\)"):
        w.add_height(np.zeros((5, 4)))


# -- hard cases ----------------------------------------------------------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e30])
def test_scalar_hard_cases_raise_named_value_errors(bad):
    w = Water(8, 8)
    if bad == 1e30:
        w.add_drop(bad, 1, radius=2, amount=1)  # a drop far off the grid changes nothing
        assert not w.h.any()
    else:
        with pytest.raises(ValueError, match="y: "):
            w.add_drop(bad, 1, radius=2, amount=1)
    with pytest.raises(ValueError, match="amount: "):
        w.add_drop(1, 1, radius=2, amount=bad)
    with pytest.raises(ValueError, match="radius: "):
        w.add_drop(1, 1, radius=bad, amount=1)
    with pytest.raises(ValueError, match="rate: "):
        w.rain(bad, size=2, amount=1)
    with pytest.raises(ValueError, match="strength: "):
        water.normals(np.zeros((3, 3)), strength=bad)


@pytest.mark.parametrize("size", [(0, 4), (4, 0), (-1, 3), (2.5, 3)])
def test_bad_sizes_raise(size):
    with pytest.raises(ValueError, match="height|width"):
        Water(*size)


def test_bad_options_raise():
    with pytest.raises(ValueError, match="edge: "):
        Water(4, 4, edge="mirror")
    with pytest.raises(ValueError, match="half_life: "):
        Water(4, 4, half_life=-1)
    with pytest.raises(ValueError, match="n: "):
        Water(4, 4).step(-1)
    with pytest.raises(ValueError, match="h: expected a heightfield"):
        water.normals(np.zeros((3, 3, 1)))
    with pytest.raises(ValueError, match="normals: "):
        water.normal_mips(np.zeros((3, 3)))


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e30, 0.0])
@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (7, 1), (2, 2), (5, 3), (9, 12)])
def test_nonfinite_heights_give_finite_simulation_and_unit_normals(value, shape):
    for edge in water.EDGES:
        w = Water(*shape, k=0.5, edge=edge)
        field = np.zeros(shape, np.float32)
        field.flat[0] = value
        w.add_height(field)
        w.h_prev = field
        w.step(50)
        assert np.isfinite(w.h).all()
        n = water.normals(field, strength=2.0, edge=edge)
        assert n.shape == shape + (3,) and n.dtype == np.float32
        assert np.isfinite(n).all()
        assert np.abs(np.linalg.norm(n, axis=-1) - 1).max() < UNIT_TOL
        for level in water.normal_mips(n):
            assert np.abs(np.linalg.norm(level, axis=-1) - 1).max() < UNIT_TOL
        enc = water.encode_normals(n)
        assert enc.min() >= 0 and enc.max() <= 1


def test_empty_heightfield():
    assert water.normals(np.zeros((0, 5))).shape == (0, 5, 3)
    assert water.normal_mips(np.zeros((0, 5, 3)))[0].shape == (0, 5, 3)
    assert water.encode_normals(np.zeros((3, 0, 3))).shape == (3, 0, 3)


# -- normals ---------------------------------------------------------------------


def test_normals_of_a_slope_and_their_orientation():
    yy, xx = np.mgrid[0:6, 0:9].astype(np.float32)
    n = water.normals(0.5 * xx + 0.25 * yy, edge="clamp")
    expected = np.array([-0.5, -0.25, 1.0]) / np.linalg.norm([-0.5, -0.25, 1.0])
    assert np.allclose(n[2:-2, 2:-2], expected, atol=1e-6)
    flat = water.normals(np.zeros((4, 4)))
    assert np.array_equal(flat[..., 2], np.ones((4, 4), np.float32))
    assert np.allclose(water.encode_normals(flat), [0.5, 0.5, 1.0])


def test_normals_are_the_same_for_any_band_size(monkeypatch):
    # The banded normals against one band holding the whole grid (the plain
    # whole-array central differences), bit for bit, wrapped and clamped, with
    # a last band that is partial and bands of a single row.
    rng = np.random.default_rng(5)
    h = rng.standard_normal((37, 23)).astype(np.float32)
    for edge in ("wrap", "clamp"):
        monkeypatch.setattr(water, "NORMAL_BAND_BYTES", 1 << 30)
        whole = water.normals(h, strength=3.0, edge=edge)
        for band_bytes in (4 * 23 * 5, 1):
            monkeypatch.setattr(water, "NORMAL_BAND_BYTES", band_bytes)
            assert np.array_equal(water.normals(h, strength=3.0, edge=edge), whole), edge
        gx = (np.roll(h, -1, 1) - np.roll(h, 1, 1)) * np.float32(-1.5)
        if edge == "wrap":
            assert np.allclose(whole[..., 0], gx / np.sqrt(1 + gx**2 + (
                (np.roll(h, -1, 0) - np.roll(h, 1, 0)) * 1.5) ** 2), atol=1e-6)


def test_normal_mips_are_renormalised_unit_vectors():
    rng = np.random.default_rng(5)
    n = water.normals(rng.standard_normal((37, 20)).astype(np.float32), strength=3.0)
    mips = water.normal_mips(n)
    assert [m.shape[:2] for m in mips] == [(37, 20), (18, 10), (9, 5), (4, 2), (2, 1), (1, 1)]
    for m in mips:
        assert m.dtype == np.float32
        assert np.abs(np.linalg.norm(m, axis=-1) - 1).max() < UNIT_TOL
    # Box filtering alone would shorten them a lot: renormalising is what matters.
    box = area_downsample(n, 18, 10)
    assert np.linalg.norm(box, axis=-1).min() < 0.9
    assert np.allclose(mips[1], box / np.linalg.norm(box, axis=-1, keepdims=True), atol=1e-6)
    assert np.allclose(mips[0], n, atol=1e-6)
