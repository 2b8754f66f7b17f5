"""Fresnel: exact dielectric reflectance, Schlick, the talk's (1 - N.E)^4 s + b, the
fit of s and b, and the error table for water and glass."""

import math

import numpy as np
import pytest

from addon.core import fresnel

#: Textbook values are quoted to 4 decimals.
TEXTBOOK = 5e-5


def test_exact_matches_textbook_values_and_brewster_angle():
    assert fresnel.exact(1.0, ior=1.5) == pytest.approx(0.04, abs=1e-12)
    assert fresnel.exact(1.0, ior=1.33) == pytest.approx((0.33 / 2.33) ** 2, abs=1e-12)
    # Glass at 45 degrees: Rs = 0.0920, Rp = 0.0085, mean 0.0502.
    assert fresnel.exact(math.cos(math.radians(45)), ior=1.5) == pytest.approx(0.0503, abs=1e-4)
    assert fresnel.exact(0.0, ior=1.5) == 1.0
    # At Brewster's angle (tan = n) only the s-polarised half reflects.
    cb = math.cos(math.atan(1.5))
    ct = math.sqrt(1 - (1 - cb * cb) / 1.5**2)
    rs = ((cb - 1.5 * ct) / (cb + 1.5 * ct)) ** 2
    assert fresnel.exact(cb, ior=1.5) == pytest.approx(rs / 2, abs=1e-12)
    c = np.linspace(0, 1, 101)
    r = fresnel.exact(c, ior=1.5)
    assert np.all(np.diff(r) <= 1e-15) and np.all((r >= 0) & (r <= 1))
    assert np.array_equal(fresnel.exact(c, ior=1.0), np.zeros(101))


def test_total_internal_reflection_below_ior_one():
    n = 1 / 1.33  # looking up out of the water
    critical = math.sqrt(1 - n * n)  # cos of the critical angle
    c = np.array([0.0, critical - 1e-6, critical + 1e-3, 1.0])
    r = fresnel.exact(c, ior=n)
    assert r[0] == 1.0 and r[1] == 1.0 and r[2] < 1.0
    assert r[3] == pytest.approx(fresnel.normal_reflectance(1.33), abs=1e-12)
    assert fresnel.schlick(c, ior=n)[:2].tolist() == [1.0, 1.0]


def test_schlick_is_exact_at_both_ends():
    for ior in (1.33, 1.5, 2.4):
        ends = fresnel.schlick(np.array([1.0, 0.0]), ior=ior)
        assert ends == pytest.approx([fresnel.normal_reflectance(ior), 1.0], abs=1e-12)


def test_talk_form_and_blend_never_exceed_the_incident_light():
    c = np.linspace(0, 1, 11)
    r = fresnel.kawase(c, s=0.9, b=0.05)
    assert r == pytest.approx((1 - c) ** 4 * 0.9 + 0.05)
    assert fresnel.kawase(0.0, s=2.0, b=0.5) == 1.0 and fresnel.kawase(1.0, s=1, b=-1) == 0
    spec = np.array([1.0, 0.5, 0.0])
    diff = np.array([0.0, 0.5, 1.0])
    colour = fresnel.blend(c, spec, diff, s=5.0, b=0.3)
    assert colour.shape == (11, 3) and colour.dtype == np.float32
    assert np.all(colour <= np.maximum(spec, diff) + 1e-6)
    assert colour[0] == pytest.approx(spec) and colour[-1] == pytest.approx(0.7 * diff + 0.3 * spec)


# -- the error table ---------------------------------------------------------------

#: Upper bounds on the max absolute reflectance error over N.E in [0, 1], just above
#: what this module measures (docs/effects/fresnel.md); lower bounds make sure the
#: comparison really is against a different curve.
BOUNDS = {
    (1.33, "schlick"): (0.05, 0.065),
    (1.5, "schlick"): (0.03, 0.04),
    (1.33, "kawase fit"): (0.06, 0.07),
    (1.5, "kawase fit"): (0.045, 0.055),
    (1.33, "kawase fit b=F0"): (0.08, 0.095),
    (1.5, "kawase fit b=F0"): (0.06, 0.075),
    (1.33, "kawase F0"): (0.12, 0.14),
    (1.5, "kawase F0"): (0.09, 0.11),
}


def test_error_table_for_water_and_glass():
    rows = fresnel.error_table((1.33, 1.5))
    assert len(rows) == len(BOUNDS)
    for row in rows:
        lo, hi = BOUNDS[(row["ior"], row["method"])]
        assert lo < row["max_abs"] < hi, row
        assert 0 < row["mean_abs"] < row["max_abs"]
        assert 75 < row["worst_angle_deg"] <= 90, row
    by = {(r["ior"], r["method"]): r for r in rows}
    for ior in (1.33, 1.5):
        # Fitting both parameters beats fixing b, which beats not fitting at all;
        # Schlick (exponent 5) beats every exponent-4 form for glass.
        fit, f0fit, raw = (
            by[(ior, m)]["max_abs"] for m in ("kawase fit", "kawase fit b=F0", "kawase F0")
        )
        assert fit < f0fit < raw
    assert by[(1.5, "schlick")]["max_abs"] < by[(1.5, "kawase fit")]["max_abs"]


def test_fit_is_minimax():
    c = np.linspace(0, 1, fresnel.SAMPLES)
    for ior in (1.33, 1.5):
        s, b, err = fresnel.fit(ior)
        truth = fresnel.exact(c, ior=ior)
        assert err == pytest.approx(np.abs(fresnel.kawase(c, s=s, b=b) - truth).max())
        for ds in (-0.01, 0.01):
            for db in (-0.005, 0.0, 0.005):
                worse = np.abs(fresnel.kawase(c, s=s + ds, b=b + db) - truth).max()
                assert worse >= err - 1e-9
        s0, b0, err0 = fresnel.fit(ior, keep_f0=True)
        assert b0 == fresnel.normal_reflectance(ior) and err0 >= err
    s, b, err = fresnel.fit(1.0)
    assert abs(s) < 1e-6 and abs(b) < 1e-6 and err < 1e-6


# -- hard cases -------------------------------------------------------------------


@pytest.mark.parametrize("fn", [fresnel.exact, fresnel.schlick])
def test_cosine_hard_cases(fn):
    c = np.array([math.nan, math.inf, -math.inf, 1e30, -1e30, 0.0, -0.5])
    r = fn(c, ior=1.5)
    assert np.isfinite(r).all() and np.all((r >= 0) & (r <= 1))
    assert r[0] == 1.0 and r[1] == pytest.approx(0.04) and r[3] == pytest.approx(0.04)
    assert fn(np.zeros((0, 3)), ior=1.5).shape == (0, 3)
    assert fn(np.ones((1, 1)), ior=1.5).shape == (1, 1)
    assert fresnel.kawase(c, s=1.0, b=0.0)[0] == 1.0


@pytest.mark.parametrize("ior", [0.0, -1.0, math.nan, math.inf, 1e30, "1.5", True])
def test_bad_ior_raises(ior):
    with pytest.raises(ValueError, match="ior: "):
        fresnel.exact(0.5, ior=ior)
    with pytest.raises(ValueError, match="ior: "):
        fresnel.fit(ior)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_bad_s_b_raise(bad):
    with pytest.raises(ValueError, match="s: must be finite"):
        fresnel.kawase(0.5, s=bad, b=0.0)
    with pytest.raises(ValueError, match="b: must be finite"):
        fresnel.blend(0.5, 1.0, 0.0, s=1.0, b=bad)
    with pytest.raises(ValueError, match="cos_theta: expected numbers"):
        fresnel.exact(np.array(["a"]), ior=1.5)
