"""Fresnel reflectance: the talk's approximation ``r = (1 - N.E)^4 * s + b``,
Schlick's, and the exact unpolarised dielectric formula, with a fit of the talk's s
and b to an index of refraction (the talk's slides "反射／フレネル項",
"フレネルによる反射率計算").

All functions take ``cos_theta = N.E`` (scalars or arrays; NaN counts as 0, values
clipped to [0, 1]) and return float64 arrays; ``ior`` is n2 / n1 seen from the eye's
side, in (0, 10]. The model, and the measured errors of each form against
:func:`exact` (:func:`error_table`): ``docs/effects/fresnel.md``.
"""

import math

import numpy as np

#: Samples of N.E in [0, 1] used to fit and to measure errors (uniform in N.E).
SAMPLES = 8193


def _ior(ior):
    if isinstance(ior, bool) or not isinstance(ior, (int, float, np.integer, np.floating)):
        raise ValueError(f"ior: expected a number, got {ior!r}")
    ior = float(ior)
    if not (0.0 < ior <= 10.0):
        raise ValueError(f"ior: must be in (0, 10], got {ior!r}")
    return ior


def _finite(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return value


def _cos(cos_theta):
    c = np.asarray(cos_theta)
    if c.dtype.kind not in "fiub":
        raise ValueError(f"cos_theta: expected numbers, got dtype {c.dtype}")
    c = c.astype(np.float64)
    return np.clip(np.nan_to_num(c, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)


def normal_reflectance(ior):
    """Reflectance at normal incidence, ``F0 = ((n - 1) / (n + 1))^2``."""
    ior = _ior(ior)
    return ((ior - 1.0) / (ior + 1.0)) ** 2


def kawase(cos_theta, *, s, b):
    """The talk's ``r = (1 - N.E)^4 * s + b``, clamped to [0, 1].

    s: Fresnel strength (finite; about 1 - b for a dielectric). b: reflectance at
    normal incidence (finite; 0.02 water, 0.04 glass).
    """
    s, b = _finite("s", s), _finite("b", b)
    return np.clip((1.0 - _cos(cos_theta)) ** 4 * s + b, 0.0, 1.0)


def blend(cos_theta, specular, diffuse, *, s, b):
    """The talk's colour ``r * S + (1 - r) * D`` with r from :func:`kawase`.

    specular, diffuse: colours broadcastable against ``cos_theta[..., None]`` (e.g.
    ``(..., 3)`` arrays). Returns float32.
    """
    r = kawase(cos_theta, s=s, b=b)[..., None]
    spec = np.asarray(specular, dtype=np.float64)
    diff = np.asarray(diffuse, dtype=np.float64)
    return (r * spec + (1.0 - r) * diff).astype(np.float32)


def schlick(cos_theta, *, ior):
    """Schlick's approximation ``F0 + (1 - F0) (1 - N.E)^5`` (for ior < 1 the
    cosine is the transmitted one, so total internal reflection gives 1)."""
    f0 = normal_reflectance(ior)
    c = _cos(cos_theta)
    if ior < 1.0:
        sin2_t = (1.0 - c * c) / (ior * ior)
        c = np.sqrt(np.clip(1.0 - sin2_t, 0.0, 1.0))
        return np.where(sin2_t >= 1.0, 1.0, f0 + (1.0 - f0) * (1.0 - c) ** 5)
    return f0 + (1.0 - f0) * (1.0 - c) ** 5


def exact(cos_theta, *, ior):
    """Exact Fresnel reflectance of unpolarised light at a dielectric boundary:
    the mean of the s- and p-polarised reflectances,

        Rs = ((cos_i - n cos_t) / (cos_i + n cos_t))^2
        Rp = ((cos_t - n cos_i) / (cos_t + n cos_i))^2,   cos_t = sqrt(1 - (1 - cos_i^2) / n^2)

    (1 under total internal reflection, ior < 1)."""
    n = _ior(ior)
    ci = _cos(cos_theta)
    if n == 1.0:
        return np.zeros_like(ci)  # no boundary, nothing reflects (not even at grazing)
    sin2_t = (1.0 - ci * ci) / (n * n)
    ct = np.sqrt(np.clip(1.0 - sin2_t, 0.0, 1.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        rs = ((ci - n * ct) / (ci + n * ct)) ** 2
        rp = ((ct - n * ci) / (ct + n * ci)) ** 2
    r = 0.5 * (rs + rp)
    return np.where((sin2_t >= 1.0) | ~np.isfinite(r), 1.0, r)


def _grid():
    return np.linspace(0.0, 1.0, SAMPLES)


def _spread(residual):
    """Best offset and max error of a residual curve: ``(mid, half range)``."""
    hi, lo = float(residual.max()), float(residual.min())
    return 0.5 * (hi + lo), 0.5 * (hi - lo)


def _golden_min(f, lo, hi, iterations=80):
    """Minimiser of a convex function of one variable on [lo, hi]."""
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - golden * (hi - lo), lo + golden * (hi - lo)
    fa, fb = f(a), f(b)
    for _ in range(iterations):
        if fa <= fb:
            hi, b, fb = b, a, fa
            a = hi - golden * (hi - lo)
            fa = f(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + golden * (hi - lo)
            fb = f(b)
    return 0.5 * (lo + hi)


def fit(ior, *, keep_f0=False):
    """Fit the talk's ``s``, ``b`` to a dielectric of index ``ior``: the minimax
    choice (smallest maximum absolute error against :func:`exact` over N.E in
    [0, 1], sampled at :data:`SAMPLES` points).

    keep_f0: False fits both (b may come out slightly negative: the clamp then
    makes r = 0 near normal incidence, and the curve follows grazing angles
    better); True fixes ``b = F0`` (exact at normal incidence) and fits s only.

    Returns ``(s, b, max_error)``, max_error measured with the clamped r of
    :func:`kawase`. For a fixed s the best b centres the residual, and the max
    error is convex in s, so a golden-section search over s finds the optimum.
    """
    ior = _ior(ior)
    c = _grid()
    target = exact(c, ior=ior)
    basis = (1.0 - c) ** 4
    f0 = normal_reflectance(ior)

    def offset(s):
        return f0 if keep_f0 else _spread(target - s * basis)[0]

    def error(s):
        return float(np.abs(target - s * basis - offset(s)).max())

    s = _golden_min(error, -1.0, 2.0)
    b = offset(s)
    return s, b, float(np.abs(kawase(c, s=s, b=b) - target).max())


def errors(ior):
    """Errors of the approximations against :func:`exact` for ``ior``: a dict
    method -> ``{"max_abs", "mean_abs", "worst_angle_deg", "s", "b"}`` for
    ``"kawase fit"`` (:func:`fit`), ``"kawase fit b=F0"`` (``fit(keep_f0=True)``),
    ``"kawase F0"`` (b = F0, s = 1 - F0: exact at 0 and 90 degrees, no fitting) and
    ``"schlick"``."""
    ior = _ior(ior)
    c = _grid()
    truth = exact(c, ior=ior)
    f0 = normal_reflectance(ior)
    s_fit, b_fit, _ = fit(ior)
    s_f0, _, _ = fit(ior, keep_f0=True)
    curves = {
        "kawase fit": (kawase(c, s=s_fit, b=b_fit), s_fit, b_fit),
        "kawase fit b=F0": (kawase(c, s=s_f0, b=f0), s_f0, f0),
        "kawase F0": (kawase(c, s=1.0 - f0, b=f0), 1.0 - f0, f0),
        "schlick": (schlick(c, ior=ior), math.nan, f0),
    }
    out = {}
    for name, (curve, s, b) in curves.items():
        err = np.abs(curve - truth)
        worst = int(np.argmax(err))
        out[name] = {
            "max_abs": float(err[worst]),
            "mean_abs": float(err.mean()),
            "worst_angle_deg": float(np.degrees(np.arccos(c[worst]))),
            "s": s,
            "b": b,
        }
    return out


def error_table(iors=(1.33, 1.5)):
    """Rows ``{"ior", "method", "max_abs", "mean_abs", "worst_angle_deg", "s", "b"}``
    for each index in ``iors`` and each method of :func:`errors`."""
    rows = []
    for ior in iors:
        for method, row in errors(ior).items():
            rows.append({"ior": float(ior), "method": method, **row})
    return rows
