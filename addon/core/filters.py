"""Image filters of the talk's replays: colour-difference edges, the illustration
look, the camera look and the projector look (talk: "画像フィルタ", "エッジ抽出",
"イラスト調", "カメラを通した画像の表現", "プロジェクタ調").

Each effect is one :class:`~addon.core.params.Effect` of :data:`EFFECTS` and one
entry point ``apply_<name>(image, passes, **settings)`` (``apply_edges``,
``apply_illustration``, ``apply_camera``, ``apply_projector``): ``image`` is
``(H, W, 3 or 4)`` float32 linear colour, ``passes`` the other render passes (none
are needed here; pass ``{}``), ``settings`` the effect's :data:`PARAMS` names.
They return a new image of the same shape; alpha passes through untouched; NaN
and -Inf become 0, +Inf and huge values 65504 first (:func:`~addon.core.image.sanitize`).

Conventions (what the ``RTFX Edges / Illustration / Camera / Projector`` node
groups rebuild; socket names are the Param labels in capitals)
--------------------------------------------------------------------------------
``W`` is the frame width in pixels; every offset is a fraction of it, so the look
does not change with the render resolution. ``I(x + a, y + b)`` is the image moved
by (-a, -b) pixels: a Translate node with X = -a, Y = -b, Interpolation Bilinear,
Extension X and Y = Extend (border pixels repeat; fractional offsets interpolate
linearly between the two nearest pixels). Blender 4.5's Translate has no Extend
(only a wrap axis setting; Interpolation is a property there, not a socket), so on
4.5 the pixels within one offset of the frame border may differ from this
definition. +y is up (row 0 at the bottom).
``clamp01(v) = min(max(v, 0), 1)``; ``lum(c) = 0.2126 c.r + 0.7152 c.g + 0.0722 c.b``
(Rec. 709). Colour maths is per channel (Separate Color, Math, Combine Color, or a
Mix node where one exists). ``mix(a, b, t) = a + t (b - a)`` (Mix node, Factor t).
Every effect ends with ``out.rgb = mix(image.rgb, look.rgb, Strength)``, so
Strength = 0 changes nothing and Strength = 1 is the full look.

1. Edges (``RTFX Edges``; talk: "エッジ抽出"). Colour difference, not luminance
   difference: a green/magenta boundary of equal luminance is an edge. With
   ``c = clamp01(image.rgb)`` and ``o = Thickness * W / 2`` pixels::

       dh   = c(x + o, y) - c(x - o, y)          two Translate nodes, Mix Subtract
       dv   = c(x, y + o) - c(x, y - o)
       e    = dot(dh, dh) + dot(dv, dv)          sum over R, G, B of squares, 0..6
       m    = clamp01(e - Threshold)             the edge mask (1 = full ink)
       look = image.rgb * (1 - m)                dark lines over the image

   The talk: the sum of |dR| + |dG| + |dB| is approximated by dot(d, d), "the inner
   product of t0 with itself". Thickness is the distance between the two samples of
   a pair; a sharp step gives a line about Thickness * W pixels wide (Thickness 0:
   no edges). Once o >= 1 pixel a black/white step gives e = 3 and an
   equal-luminance green (0, 0.398, 0) / magenta (1, 0, 1) step e = 2.16, where a
   luminance difference sees nothing.

2. Illustration (``RTFX Illustration``; talk: "イラスト調"). Pale colours plus the
   edges of step 1 (with this effect's own Thickness and Threshold)::

       c    = clamp01(image.rgb)
       pale = 1 - (1 - c) ^ (1 + 2 * Paleness)   per channel: Subtract, Power, Subtract
       look = pale * (1 - m)

   ``pale`` lifts dark and middle values towards white while keeping 0 -> 0 and
   1 -> 1; it lifts the small channels of a colour most, so colours become paler
   (less saturated) as well as lighter: Paleness 0 keeps c, 0.5 is the screen
   blend of c over itself (1 - (1 - c)^2), 1 is 1 - (1 - c)^3. The look depends on
   how blurred the input is: depth of field before it changes the touch (the talk
   shows this), so put DOF earlier in the chain.

3. Camera (``RTFX Camera``; talk: "カメラを通した画像の表現"). Three horizontal
   jitter taps soften edges, then a gamma-like contrast boost times two, pulled
   back towards the original where the original is bright (so highlights do not
   all burn out). With ``j = Jitter * W`` pixels::

       soft  = (image(x - j) + image(x) + image(x + j)) / 3     rgb, Translate X
       c     = clamp01(soft.rgb)
       boost = 2 * c ^ (1 + Contrast)            Math Power, Multiply 2
       L     = lum(c)
       look  = mix(boost, c, L)                  = boost + L * (c - boost)

   With Contrast 1: mid grey 0.5 stays 0.5, 0.25 -> 0.156, 0.75 -> 0.84, white
   stays 1; saturated primaries may exceed 1 a little (an over-exposed look).

4. Projector (``RTFX Projector``; talk: "プロジェクタ調（ＲＧＢ分離）"). Three
   horizontally jittered copies, each masked to one channel and added (Translate,
   Separate Color, Combine Color), so R, G and B do not quite line up::

       look.r = image.r(x - Red Offset * W)      positive offsets move a channel right
       look.g = image.g(x - Green Offset * W)
       look.b = image.b(x - Blue Offset * W)

   (no clamping: HDR values pass through).

:func:`luminance_sobel` is the conventional grey-scale edge detector the talk
argues against (kept for tests and benchmarks).
"""

import numpy as np

from .image import CEILING, LUMA, check_image
from .params import Effect, Param

STRENGTH = Param(
    "strength",
    "float",
    1.0,
    0.0,
    1.0,
    unit="fraction",
    doc="Mix of the original (0) and the full look (1)",
)
THICKNESS = Param(
    "thickness",
    "float",
    0.0025,
    0.0,
    0.02,
    unit="fraction of frame width",
    doc="Distance between the two samples of each neighbour pair: the line width",
)
THRESHOLD = Param(
    "threshold",
    "float",
    0.05,
    0.0,
    6.0,
    unit="squared colour difference",
    doc="Colour differences e below this draw no line (black/white: e = 3)",
)


EDGES = Effect(
    name="edges",
    label="Edges",
    params=(STRENGTH, THICKNESS, THRESHOLD),
    strength="strength",
    doc="Colour-difference edges drawn as dark lines (green/magenta counts)",
)

ILLUSTRATION = Effect(
    name="illustration",
    label="Illustration",
    params=(
        STRENGTH,
        Param(
            "paleness",
            "float",
            0.5,
            0.0,
            1.0,
            unit="fraction",
            doc="How far colours are lifted towards pale pastel tones",
        ),
        THICKNESS,
        THRESHOLD,
    ),
    strength="strength",
    doc="Illustration look: pale colours with colour-difference edges",
)

CAMERA = Effect(
    name="camera",
    label="Camera",
    params=(
        STRENGTH,
        Param(
            "contrast",
            "float",
            1.0,
            0.0,
            3.0,
            unit="exponent - 1",
            doc="Gamma-like contrast boost: colours are raised to the power 1 + Contrast, times 2",
        ),
        Param(
            "jitter",
            "float",
            0.0005,
            0.0,
            0.01,
            unit="fraction of frame width",
            doc="Horizontal offset of the two side taps that soften edges",
        ),
    ),
    strength="strength",
    doc="Through-a-camera look: over-exposed contrast with soft horizontal edges",
)

PROJECTOR = Effect(
    name="projector",
    label="Projector",
    params=(
        STRENGTH,
        Param(
            "red_offset",
            "float",
            0.0015,
            -0.02,
            0.02,
            unit="fraction of frame width",
            doc="Horizontal shift of the red channel (positive: to the right)",
        ),
        Param(
            "green_offset",
            "float",
            0.0,
            -0.02,
            0.02,
            unit="fraction of frame width",
            doc="Horizontal shift of the green channel (positive: to the right)",
        ),
        Param(
            "blue_offset",
            "float",
            -0.0015,
            -0.02,
            0.02,
            unit="fraction of frame width",
            doc="Horizontal shift of the blue channel (positive: to the right)",
        ),
    ),
    strength="strength",
    doc="Projector look: R, G and B slightly out of register",
)

EFFECTS = (EDGES, ILLUSTRATION, CAMERA, PROJECTOR)


# --------------------------------------------------------------------------- sampling


def _shift_whole(arr, k, axis):
    """``out[i] = arr[clip(i + k, 0, n - 1)]`` along ``axis``, by slicing (a
    C-contiguous result, so later arithmetic runs on fast loops)."""
    n = arr.shape[axis]

    def part(start, stop):
        index = [slice(None)] * arr.ndim
        index[axis] = slice(start, stop)
        return tuple(index)

    out = np.empty(arr.shape, np.float32)
    if k >= n or k <= -n:
        out[...] = arr[part(n - 1, n) if k > 0 else part(0, 1)]
    elif k >= 0:
        out[part(0, n - k)] = arr[part(k, n)]
        out[part(n - k, n)] = arr[part(n - 1, n)]
    else:
        out[part(-k, n)] = arr[part(0, n + k)]
        out[part(0, -k)] = arr[part(0, 1)]
    return out


def _clip01(x):
    """``clamp01(x)`` as a new float32 array."""
    out = np.maximum(x, np.float32(0.0), out=np.empty(np.shape(x), np.float32))
    return np.minimum(out, np.float32(1.0), out=out)


def shifted(arr, offset, axis):
    """``arr`` sampled at ``position + offset`` pixels along ``axis`` (0: y, 1: x):
    linear interpolation between the two nearest pixels, border pixels repeated
    (a Translate node by ``-offset`` with Bilinear interpolation and Extend)."""
    lo = int(np.floor(offset))
    frac = np.float32(offset - lo)
    a = _shift_whole(arr, lo, axis)
    if frac == 0:
        return a
    b = _shift_whole(arr, lo + 1, axis)
    b -= a
    b *= frac
    b += a
    return b


# ------------------------------------------------------------ planar working copies


def _planes(image):
    """The image as a sanitised ``(C, H, W)`` float32 copy: every later operation
    then runs on contiguous planes (an ``(H, W, 4)`` image's R, G, B are strided
    and an order of magnitude slower to process). NaN and -Inf become 0, the
    rest is clamped to +-65504, as :func:`~addon.core.image.sanitize` does."""
    arr = check_image(image, channels=(3, 4))
    planes = np.ascontiguousarray(np.moveaxis(arr, -1, 0), dtype=np.float32)
    if planes is arr or np.shares_memory(planes, arr):
        planes = planes.copy()
    if planes.size and not (planes.min() >= -CEILING and planes.max() <= CEILING):
        # Only frames with bad pixels pay for the repair (NaN fails both tests).
        np.nan_to_num(planes, copy=False, nan=0.0, posinf=CEILING, neginf=0.0)
        np.clip(planes, -CEILING, CEILING, out=planes)
    return planes


def _interleave(planes):
    return np.ascontiguousarray(np.moveaxis(planes, 0, -1))


def _finish(planes, look, strength):
    """``mix(image.rgb, look, strength)`` with the image's alpha kept; returns the
    ``(H, W, C)`` result."""
    rgb = planes[:3]
    if strength == 1.0:
        rgb[...] = look
    else:
        look -= rgb
        look *= np.float32(strength)
        rgb += look
    return _interleave(planes)


def _pair(c, k, axis, op):
    """``op(c[clip(x + k)], c[clip(x - k)])`` along ``axis`` for a whole k >= 0
    (op: np.add or np.subtract): one operation on slices inside, a small gather
    at the borders."""
    n = c.shape[axis]
    out = np.empty(c.shape, np.float32)
    src, dst = np.moveaxis(c, axis, 0), np.moveaxis(out, axis, 0)
    if 2 * k < n:
        op(src[2 * k :], src[: n - 2 * k], out=dst[k : n - k])
        border = np.r_[0:k, n - k : n]
    else:
        border = np.arange(n)
    hi = np.minimum(border + k, n - 1)
    lo = np.maximum(border - k, 0)
    dst[border] = op(src[hi], src[lo])
    return out


def _pair_blend(c, offset, axis, op):
    """``op(c(x + offset), c(x - offset))`` with bilinear samples and repeated
    borders (two Translate nodes and an Add or Subtract), as a blend of whole-pixel
    pairs: with offset = k + f, ``(1 - f) P_k + f P_(k+1)``."""
    k = int(np.floor(offset))
    f = np.float32(offset - k)
    if f == 0:
        return _pair(c, k, axis, op)
    d = _pair(c, k + 1, axis, op)
    d *= f
    if k or op is np.add:  # P_0 is 0 for a difference, 2c for a sum
        near = _pair(c, k, axis, op)
        near *= np.float32(1.0) - f
        d += near
    return d


def _pair_difference(c, offset, axis):
    """``c(x + offset) - c(x - offset)`` (see :func:`_pair_blend`)."""
    return _pair_blend(c, offset, axis, np.subtract)


def _edge_value(planes, thickness):
    """e of the module docstring from ``(3+, H, W)`` planes."""
    height, width = planes.shape[1:]
    half = thickness * width / 2.0
    e = np.zeros((height, width), np.float32)
    if half == 0:
        return e
    for ch in range(3):
        c = _clip01(planes[ch])
        for axis in (1, 0):
            d = _pair_difference(c, half, axis)
            d *= d
            e += d
    return e


def _power(c, exponent):
    """``c ** exponent`` in place (squaring is a multiplication)."""
    if exponent == 2.0:
        return np.multiply(c, c, out=c)
    return np.power(c, np.float32(exponent), out=c)


def _ink(planes, thickness, threshold):
    """``1 - m``: 0 where a full line is drawn, 1 away from edges."""
    e = _edge_value(planes, thickness)
    e -= np.float32(threshold)
    m = _clip01(e)
    return np.subtract(np.float32(1.0), m, out=m)


def edge_strength(rgb, *, thickness):
    """The talk's colour-difference edge value e, ``(H, W)`` float32 in [0, 6]:
    ``dot(dh, dh) + dot(dv, dv)`` of the clamped colour sampled ``+-thickness * W / 2``
    pixels apart horizontally and vertically (see the module docstring, step 1).

    rgb: ``(H, W, 3 or 4)`` image (only R, G, B are used). thickness: fraction of
    the frame width, [0, 0.02].
    """
    thickness = THICKNESS.check(thickness, effect="edges")
    return _edge_value(_planes(rgb), thickness)


def edge_mask(rgb, *, thickness, threshold):
    """``m = clamp01(e - threshold)``: 1 where a full line is drawn."""
    thickness = THICKNESS.check(thickness, effect="edges")
    threshold = THRESHOLD.check(threshold, effect="edges")
    ink = _ink(_planes(rgb), thickness, threshold)
    return np.subtract(np.float32(1.0), ink, out=ink)


def pale(rgb, *, paleness):
    """``1 - (1 - clamp01(rgb)) ^ (1 + 2 paleness)``: the illustration's pale
    colours (any shape; float32)."""
    c = np.atleast_1d(_clip01(rgb))
    np.subtract(np.float32(1.0), c, out=c)
    _power(c, 1.0 + 2.0 * paleness)
    np.subtract(np.float32(1.0), c, out=c)
    return c.reshape(np.shape(rgb))


def apply_edges(image, passes=None, **settings):
    """Colour-difference edges drawn as dark lines (module docstring, step 1)."""
    s = EDGES.settings(settings)
    planes = _planes(image)
    if planes.size == 0:
        return _interleave(planes)
    look = planes[:3] * _ink(planes, s["thickness"], s["threshold"])
    return _finish(planes, look, s["strength"])


def apply_illustration(image, passes=None, **settings):
    """Pale colours with colour-difference edges (module docstring, step 2)."""
    s = ILLUSTRATION.settings(settings)
    planes = _planes(image)
    if planes.size == 0:
        return _interleave(planes)
    look = pale(planes[:3], paleness=s["paleness"])
    look *= _ink(planes, s["thickness"], s["threshold"])
    return _finish(planes, look, s["strength"])


def apply_camera(image, passes=None, **settings):
    """Jitter-softened, contrast-boosted over-exposed look (module docstring, step 3)."""
    s = CAMERA.settings(settings)
    planes = _planes(image)
    if planes.size == 0:
        return _interleave(planes)
    rgb = planes[:3]
    j = s["jitter"] * planes.shape[2]
    soft = _pair_blend(rgb, j, 2, np.add)
    soft += rgb
    soft *= np.float32(1.0 / 3.0)
    c = _clip01(soft)
    boost = _power(c.copy(), 1.0 + s["contrast"])
    boost *= np.float32(2.0)
    lum = c[0] * LUMA[0] + c[1] * LUMA[1] + c[2] * LUMA[2]
    c -= boost
    c *= lum
    c += boost
    return _finish(planes, c, s["strength"])


def apply_projector(image, passes=None, **settings):
    """R, G and B shifted horizontally by their offsets (module docstring, step 4)."""
    s = PROJECTOR.settings(settings)
    planes = _planes(image)
    if planes.size == 0:
        return _interleave(planes)
    width = planes.shape[2]
    look = np.stack(
        [
            shifted(planes[ch], -s[name] * width, 1)
            for ch, name in enumerate(("red_offset", "green_offset", "blue_offset"))
        ]
    )
    return _finish(planes, look, s["strength"])


def luminance_sobel(image):
    """Magnitude of the 3x3 Sobel gradient of Rec. 709 luminance, ``(H, W)`` float32
    (border pixels repeated): the grey-scale edge detector that misses edges
    between different colours of equal luminance. Normalised so that a 0 -> 1 step
    gives 1 (the kernel sum of 4 is divided out)."""
    planes = _planes(image)
    lum = planes[0] * LUMA[0] + planes[1] * LUMA[1] + planes[2] * LUMA[2]
    if lum.size == 0:
        return lum
    p = np.pad(lum, 1, mode="edge")
    gx = (p[:-2, 2:] + 2 * p[1:-1, 2:] + p[2:, 2:]) - (p[:-2, :-2] + 2 * p[1:-1, :-2] + p[2:, :-2])
    gy = (p[2:, :-2] + 2 * p[2:, 1:-1] + p[2:, 2:]) - (p[:-2, :-2] + 2 * p[:-2, 1:-1] + p[:-2, 2:])
    return (np.sqrt(gx * gx + gy * gy) / 4.0).astype(np.float32)
