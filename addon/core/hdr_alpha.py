"""HDR alpha: alpha as additional luminance (the talk's slides "αチャネルを付加的な輝度に",
"ポストプロセスによる生成" step 1, "輝度付きテクスチャ").

Two things: the glare's bright pass with a per-pixel glare weight (:func:`bright_pass`,
:func:`excess_weight`: from the ``rtfx_luminance`` AOV, an encoded image's alpha, or
the image's own excess over white), and the literal RGBA8 luminance-in-alpha
encoding for 8-bit outputs (:func:`encode`, :func:`decode`, :func:`roundtrip_bound`;
files through :func:`save_png` / :func:`load_png`). The formulas, the encoding's
range and error bound, and how the node groups handle Blender's premultiplied
images: ``docs/effects/hdr_alpha.md``.
"""

import numpy as np

from . import png
from .image import check_image, luminance, sanitize

#: Guard against division by zero in the threshold and fallback weight.
EPS = 1e-6

#: Default encoding scale: alpha = 1 means 1 + 7 = 8 times brighter than white
#: (three stops of headroom, as RGBM commonly uses).
ENCODE_SCALE = 7.0

WEIGHT_SOURCES = ("image", "aov", "alpha")


def _check_number(value, name, lo, hi):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    if not (np.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"{name}: must be in [{lo}, {hi}], got {value!r}")
    return float(value)


def excess_weight(image):
    """Fallback glare weight ``A = max(1 - 1/max(lum, EPS), 0)``, shape ``(H, W)``.

    ``RGB * A`` is the part of each pixel brighter than white (luminance 1), in the
    pixel's own colour. Non-finite input is sanitised first.
    """
    arr = check_image(image, channels=(3, 4))
    lum = luminance(sanitize(arr[..., :3]))
    return np.maximum(1.0 - 1.0 / np.maximum(lum, np.float32(EPS)), 0.0).astype(np.float32)


def bright_pass(
    image,
    *,
    weight=None,
    alpha_scale=1.0,
    alpha_bias=0.0,
    threshold=0.0,
):
    """The glare bright pass ``RGB * max(alpha_scale * A + alpha_bias, 0)`` with the
    soft threshold of ``docs/effects/hdr_alpha.md``; returns ``(H, W, 3)`` float32.

    image: ``(H, W, 3|4)`` linear colour (alpha ignored here).
    weight: ``(H, W)`` or ``(H, W, 1)`` glare weight A (AOV or encoded alpha); None
      uses :func:`excess_weight`. Non-finite values are sanitised (NaN -> 0).
    alpha_scale: multiplier on A, in [0, 1000]. alpha_bias: added to the weight,
      in [-1000, 1000]. threshold: luminance subtracted softly, in [0, 65504].
    """
    arr = check_image(image, channels=(3, 4))
    alpha_scale = _check_number(alpha_scale, "alpha_scale", 0.0, 1000.0)
    alpha_bias = _check_number(alpha_bias, "alpha_bias", -1000.0, 1000.0)
    threshold = _check_number(threshold, "threshold", 0.0, 65504.0)
    rgb = sanitize(arr[..., :3])
    if weight is None:
        a = excess_weight(rgb)
    else:
        a = check_image(weight, "weight", channels=(1,), allow_2d=True)
        a = a.reshape(a.shape[:2])
        if a.shape != rgb.shape[:2]:
            raise ValueError(
                f"weight: expected shape {rgb.shape[:2]} to match the image, got {a.shape}"
            )
        a = sanitize(a)
    w = a * np.float32(alpha_scale)
    w += np.float32(alpha_bias)
    np.maximum(w, 0.0, out=w)
    b = rgb * w[..., None]
    return soft_threshold(b, threshold=threshold)


def soft_threshold(rgb, *, threshold):
    """``rgb * max(lum - threshold, 0) / max(lum, EPS)``: continuous, hue-keeping,
    and the output's luminance is exactly ``max(lum - threshold, 0)``."""
    lum = luminance(rgb)
    if threshold == 0.0:
        gain = (lum > 0).astype(np.float32)
    else:
        gain = np.maximum(lum - np.float32(threshold), 0.0)
        gain /= np.maximum(lum, np.float32(EPS))
    out = rgb * gain[..., None]
    # A huge b times a gain near 1 stays finite; clamp keeps 65504 the ceiling.
    np.clip(out, 0.0, 65504.0, out=out)
    return out


def _check_scale(scale):
    return _check_number(scale, "scale", 1e-3, 255.0)


def encode(image, *, scale=ENCODE_SCALE):
    """Encode HDR colour as RGB in [0, 1] plus luminance-in-alpha, 8-bit quantised.

    Returns ``(H, W, 4)`` float32 with every value a multiple of 1/255 (what an
    8-bit file stores; :func:`to_uint8` gives the bytes). The input's alpha, if
    any, is replaced. scale: E in [0.001, 255], the extra brightness alpha = 1
    stands for. Range, formula and error bound: ``docs/effects/hdr_alpha.md``.
    """
    arr = check_image(image, channels=(3, 4))
    scale = _check_scale(scale)
    rgb = np.maximum(sanitize(arr[..., :3]), 0.0)
    m = np.maximum(rgb.max(axis=2) if rgb.size else rgb[..., 0], 1.0)
    frac = np.minimum((m - 1.0) / np.float32(scale), 1.0)
    alpha = np.ceil(frac * 255.0) / np.float32(255.0)
    # Beyond the range divide by the true factor m, not m' = 1 + E: the colour is
    # then scaled down to the range's top with its hue kept, instead of clipping.
    factor = np.maximum(1.0 + np.float32(scale) * alpha, m)
    out = np.empty(rgb.shape[:2] + (4,), np.float32)
    out[..., :3] = np.round(np.clip(rgb / factor[..., None], 0.0, 1.0) * 255.0) / 255.0
    out[..., 3] = alpha
    return out


def decode(rgba, *, scale=ENCODE_SCALE):
    """Decode :func:`encode`'s output: ``RGB * (1 + scale * alpha)``, ``(H, W, 3)``.

    rgba: ``(H, W, 4)`` uint8 bytes or floats in [0, 1] (an 8-bit image loaded
    as float). Floats outside [0, 1] and NaN are clamped/zeroed first.
    """
    arr = np.asarray(rgba)
    scale = _check_scale(scale)
    if arr.dtype == np.uint8:
        arr = arr.astype(np.float32) / np.float32(255.0)
    arr = check_image(arr, "rgba", channels=(4,))
    arr = np.clip(sanitize(arr), 0.0, 1.0)
    return arr[..., :3] * (1.0 + np.float32(scale) * arr[..., 3:4])


def to_uint8(encoded):
    """The bytes of :func:`encode`'s output (exact: its values are multiples of 1/255)."""
    arr = check_image(encoded, "encoded", channels=(4,))
    return np.round(np.clip(sanitize(arr), 0.0, 1.0) * 255.0).astype(np.uint8)


def save_png(path, encoded):
    """Write :func:`encode`'s output to ``path`` as an RGBA PNG holding its bytes
    exactly (straight alpha, no colour conversion: :mod:`addon.core.png`)."""
    return png.write_rgba8(path, to_uint8(encoded))


def load_png(path):
    """An encoded PNG as :func:`encode` made it: ``(H, W, 4)`` float32 multiples of
    1/255, read as raw bytes with straight alpha; :func:`decode` takes it."""
    return png.read_rgba8(path).astype(np.float32) / np.float32(255.0)


def roundtrip_bound(image, *, scale=ENCODE_SCALE):
    """Per-pixel bound on ``|decode(encode(x)) - x|`` per channel, ``(H, W)``:
    ``(max(1, v) + scale / 255) / 510`` with v the largest channel (valid for
    ``0 <= v <= 1 + scale``; beyond, the value is clipped to that range)."""
    arr = check_image(image, channels=(3, 4))
    scale = _check_scale(scale)
    rgb = np.maximum(sanitize(arr[..., :3]), 0.0)
    v = np.maximum(rgb.max(axis=2) if rgb.size else rgb[..., 0], 1.0)
    return ((v + np.float32(scale / 255.0)) / np.float32(510.0)).astype(np.float32)
