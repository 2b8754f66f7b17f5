"""Heat haze (the talk's refraction effects "陽炎等の屈折エフェクト", drawn from its
depth-of-field blur image, slide "ぼやけ量からブレンド(2)"): a blurred copy of the
frame, looked up at positions shifted by an animated noise, replaces the frame inside
a mask.

Entry point: :func:`apply` (``apply(image, passes, **settings)``, the chain's form:
without a mask pass the whole frame shimmers) and :func:`heat_haze` (with a mask);
:func:`reference` is the same sum evaluated in float64 with an exact per-pixel
bilinear gather, for the node group's consistency test. The recipe step by step
(blurred copy, travelling sine waves, shift, mix) and the settings:
``docs/effects/haze.md``.
"""

import math

import numpy as np

from .image import check_image, kawase_pass, sample_bilinear, sanitize
from .params import Effect, Param, Port

#: Wave lengths of the three waves, in units of ``scale``.
WAVELENGTHS = (1.0, 0.71, 0.53)
#: Phase rates of the three waves per unit of ``speed * time``.
RATES = (1.0, 1.37, 1.83)
#: Directions in degrees of the waves of the x and y shifts.
ANGLES_X = (20.0, 137.0, 251.0)
ANGLES_Y = (84.0, 101.0, 77.0)
#: Phases in radians of the waves of the x and y shifts.
PHASES_X = (0.0, 1.9, 4.1)
PHASES_Y = (0.7, 3.3, 5.4)

#: Most Soften passes (the group chains this many filters, each gated by Blur).
MAX_BLUR = 4

PARAMS = (
    Param("amount", "float", 1.0, 0.0, 1.0, "",
          "How much of the shimmering copy replaces the frame in the mask; 0 turns the "
          "effect off"),
    Param("offset", "float", 0.003, 0.0, 0.05, "fraction of frame width",
          "Largest shift of the refracted copy"),
    Param("scale", "float", 0.03, 0.001, 1.0, "fraction of frame width",
          "Size of the shimmer's ripples (the longest wave)"),
    Param("speed", "float", 0.05, 0.0, 10.0, "cycles per frame",
          "How fast the ripples move"),
    Param("time", "float", 0.0, -1e6, 1e6, "frames",
          "Time of the ripples: keyframe it or drive it with #frame"),
    Param("blur", "float", 1.0, 0.0, MAX_BLUR, "passes",
          "Soften passes on the refracted copy (hot air blurs a little); a fraction "
          "mixes the last pass in part"),
)



def _waves(angles, phases):
    return [(math.radians(a), wl, r, ph)
            for a, wl, r, ph in zip(angles, WAVELENGTHS, RATES, phases, strict=True)]


def noise(x, y, *, scale, speed, time, axis):
    """``n_x`` (``axis`` 0) or ``n_y`` (1) of the recipe at positions ``x`` (a row of
    columns, ``(1, W)``) and ``y`` (a column of rows, ``(H, 1)``) in frame widths,
    float64, in [-1, 1]. Each wave ``sin(a x + b y + c)`` is evaluated as
    ``sin(a x) cos(b y + c) + cos(a x) sin(b y + c)``: one sine per row and column."""
    angles, phases = (ANGLES_X, PHASES_X) if axis == 0 else (ANGLES_Y, PHASES_Y)
    total = 0.0
    for th, wl, rate, ph in _waves(angles, phases):
        k = 2.0 * math.pi / (scale * wl)
        ax = k * math.cos(th) * np.asarray(x, np.float64)
        by = k * math.sin(th) * np.asarray(y, np.float64) + (
            2.0 * math.pi * speed * rate * time + ph)
        total = total + (np.sin(ax) * np.cos(by) + np.cos(ax) * np.sin(by))
    return total / 3.0


def shift_px(height, width, *, offset, scale, speed, time):
    """The shift ``(dx, dy)`` in pixels of every pixel, ``(H, W)`` float64 each."""
    x = (np.arange(width) + 0.5)[None, :] / width
    y = (np.arange(height) + 0.5)[:, None] / width
    amp = offset * width
    return (amp * noise(x, y, scale=scale, speed=speed, time=time, axis=0),
            amp * noise(x, y, scale=scale, speed=speed, time=time, axis=1))


def _gather(image, dx, dy):
    """Bilinear lookup of ``image`` at each pixel shifted by ``(dx, dy)`` pixels,
    positions clamped to the texel centres (weights in the dtype of ``dx``)."""
    h, w = image.shape[:2]
    return sample_bilinear(image, np.arange(w, dtype=dx.dtype)[None, :] + dx,
                           np.arange(h, dtype=dy.dtype)[:, None] + dy)


def _mask(mask, shape):
    if mask is None:
        return np.ones(shape, np.float32)
    m = check_image(mask, "mask", allow_2d=True)
    if m.ndim == 3:
        m = m[..., 0]
    if m.shape != shape:
        raise ValueError(f"mask: expected shape {shape}, got {m.shape}")
    return np.clip(np.nan_to_num(m, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)


def _run(image, mask, settings, dtype):
    s = EFFECT.settings(settings)
    arr = sanitize(check_image(image, channels=(3, 4)))
    if arr.size == 0:
        return arr
    h, w = arr.shape[:2]
    m = _mask(mask, (h, w))
    blurred = arr[..., :3]
    for i in range(math.ceil(s["blur"])):
        f = np.float32(min(1.0, s["blur"] - i))
        blurred = blurred + f * (kawase_pass(blurred, 0) - blurred)
    dx, dy = shift_px(h, w, offset=s["offset"], scale=s["scale"], speed=s["speed"],
                      time=s["time"])
    hazy = _gather(blurred.astype(dtype), dx.astype(dtype), dy.astype(dtype))
    rgb = arr[..., :3].astype(dtype)
    fac = (s["amount"] * m).astype(dtype)[..., None]
    out = arr.copy()
    out[..., :3] = rgb + fac * (hazy - rgb)
    return out


def heat_haze(image, mask=None, **settings):
    """Heat haze of ``image`` (``(H, W, 3|4)`` linear) inside ``mask`` (``(H, W)`` in
    [0, 1], default everywhere), settings of :data:`PARAMS`. Returns float32."""
    return _run(image, mask, settings, np.float32).astype(np.float32)


def apply(image, passes, **settings):
    """The chain's entry point: the whole frame shimmers (the render path has no mask
    pass; the ``RTFX Heat Haze`` group takes one)."""
    return heat_haze(image, None, **settings)


def reference(image, mask=None, **settings):
    """The recipe in float64 (the blur passes in float32, as the fast path)."""
    return _run(image, mask, settings, np.float64)


EFFECT = Effect(
    name="heat_haze",
    label="Heat Haze",
    params=PARAMS,
    strength="amount",
    doc="Heat-haze refraction: a blurred copy of the frame shifted by an animated noise",
    group="RTFX Heat Haze",
    ports=(
        Port("image", "Image", "RGBA", default=(0.0, 0.0, 0.0, 1.0), doc="Linear colour"),
        Port("mask", "Mask", default=1.0, min=0.0, max=1.0,
             doc="Where the air shimmers (an object index or cryptomatte matte)"),
    ),
    entry=apply,
)
