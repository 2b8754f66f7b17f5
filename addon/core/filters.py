"""Image filters of the talk's replays: colour-difference edges, the illustration
look, the camera look and the projector look (the talk's slides "画像フィルタ",
"エッジ抽出", "イラスト調", "カメラを通した画像の表現", "プロジェクタ調（ＲＧＢ分離）").

Each effect is one :class:`~addon.core.params.Effect` of :data:`EFFECTS` and one
entry point ``apply_<name>(image, passes, **settings)`` (``apply_edges``,
``apply_illustration``, ``apply_camera``, ``apply_projector``) on ``(H, W, 3 or 4)``
float32 linear colour; alpha passes through; offsets are fractions of the frame
width. The conventions and the four recipes (steps 1 to 4, what the ``RTFX Edges /
Illustration / Camera / Projector`` groups rebuild) and the settings:
``docs/effects/filters.md``.
"""

import threading

import numpy as np

from .image import CEILING, LUMA, check_image, clamp, constant
from .params import Effect, Param, Port
from .threads import run_bands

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
    return clamp(x, 0.0, 1.0)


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


# ------------------------------------------------------------ working copies


def _sanitised(image):
    """``image`` as a sanitised ``(H, W, C)`` float32 copy: NaN and -Inf become 0,
    the rest is clamped to +-65504, as :func:`~addon.core.image.sanitize` does."""
    arr = np.array(check_image(image, channels=(3, 4)), dtype=np.float32, copy=True)
    if arr.size and not (arr.min() >= -CEILING and arr.max() <= CEILING):
        # Only frames with bad pixels pay for the repair (NaN fails both tests).
        np.nan_to_num(arr, copy=False, nan=0.0, posinf=CEILING, neginf=0.0)
        np.clip(arr, -CEILING, CEILING, out=arr)
    return arr


def _pair(c, k, axis, op):
    """``op(c[clip(x + k)], c[clip(x - k)])`` along ``axis`` for a whole k >= 0
    (op: np.add or np.subtract): one operation on slices inside, a small gather
    at the borders."""
    n = c.shape[axis]
    out = np.empty(c.shape, np.float32)

    def at(index):  # slices along ``axis`` keep the memory order (no moved axes)
        return (slice(None),) * axis + (index,)

    if 2 * k < n:
        op(c[at(slice(2 * k, None))], c[at(slice(None, n - 2 * k))], out=out[at(slice(k, n - k))])
        border = np.concatenate([np.arange(k), np.arange(n - k, n)])
    else:
        border = np.arange(n)
    hi = np.minimum(border + k, n - 1)
    lo = np.maximum(border - k, 0)
    out[at(border)] = op(np.take(c, hi, axis=axis), np.take(c, lo, axis=axis))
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


def _planes01(image):
    """``clamp01`` of an ``(n, W, 3+)`` image's R, G and B as contiguous planes
    ``(3, n, W)``: the channels are read once (strided) and every later operation
    runs on whole contiguous rows, alpha never touched."""
    n, width = image.shape[:2]
    c = np.empty((3, n, width), np.float32)
    zero, one = constant((n, width), 0.0), constant((n, width), 1.0)
    for ch in range(3):
        np.maximum(image[..., ch], zero, out=c[ch])
        np.minimum(c[ch], one, out=c[ch])
    return c


def _row_pair_difference(plane, offset, halo):
    """:func:`_pair_difference` along the rows (axis 0) of a plane for its rows
    ``halo .. n - halo`` only, which have ``halo`` >= offset + 1 neighbours above
    and below in the plane itself: plain slices, no border gathers."""
    n = plane.shape[0] - 2 * halo
    k = int(np.floor(offset))
    f = np.float32(offset - k)

    def pair(j):
        return np.subtract(plane[halo + j : halo + j + n], plane[halo - j : halo - j + n])

    if f == 0:
        return pair(k)
    d = pair(k + 1)
    d *= f
    if k:  # P_0 is 0 for a difference
        near = pair(k)
        near *= np.float32(1.0) - f
        d += near
    return d


def _edge_value(c, thickness, halo=0):
    """e of ``docs/effects/filters.md`` (step 1) from clamped planes ``c`` (:func:`_planes01`),
    for the rows ``halo .. n - halo`` (the rows outside are the vertical samples'
    neighbours: border rows repeated at the frame's edges); e adds the squares in
    the order R (h, v), G (h, v), B (h, v)."""
    _, n, width = c.shape
    n -= 2 * halo
    half = thickness * width / 2.0
    if half == 0:
        return np.zeros((n, width), np.float32)
    e = None
    for ch in range(3):
        dh = _pair_difference(c[ch, halo : halo + n], half, 1)
        dh *= dh
        if halo:
            dv = _row_pair_difference(c[ch], half, halo)
        else:
            dv = _pair_difference(c[ch], half, 0)
        dv *= dv
        if e is None:
            e = dh
        else:
            e += dh
        e += dv
    return e


def _power(c, exponent):
    """``c ** exponent`` in place (squaring is a multiplication)."""
    if exponent == 2.0:
        return np.multiply(c, c, out=c)
    return np.power(c, np.float32(exponent), out=c)


def _ink(c, thickness, threshold, halo=0):
    """``1 - m`` from clamped planes (as :func:`_edge_value`): 0 where a full line
    is drawn, 1 away from edges."""
    e = _edge_value(c, thickness, halo)
    e -= np.float32(threshold)
    m = _clip01(e)
    return np.subtract(np.float32(1.0), m, out=m)


def edge_strength(rgb, *, thickness):
    """The talk's colour-difference edge value e, ``(H, W)`` float32 in [0, 6]:
    ``dot(dh, dh) + dot(dv, dv)`` of the clamped colour sampled ``+-thickness * W / 2``
    pixels apart horizontally and vertically (``docs/effects/filters.md``, step 1).

    rgb: ``(H, W, 3 or 4)`` image (only R, G, B are used). thickness: fraction of
    the frame width, [0, 0.02].
    """
    thickness = THICKNESS.check(thickness, effect="edges")
    return _edge_value(_planes01(_sanitised(rgb)), thickness)


def edge_mask(rgb, *, thickness, threshold):
    """``m = clamp01(e - threshold)``: 1 where a full line is drawn."""
    thickness = THICKNESS.check(thickness, effect="edges")
    threshold = THRESHOLD.check(threshold, effect="edges")
    ink = _ink(_planes01(_sanitised(rgb)), thickness, threshold)
    return np.subtract(np.float32(1.0), ink, out=ink)


def pale(rgb, *, paleness):
    """``1 - (1 - clamp01(rgb)) ^ (1 + 2 paleness)``: the illustration's pale
    colours (any shape; float32)."""
    c = np.atleast_1d(_clip01(rgb))
    np.subtract(np.float32(1.0), c, out=c)
    _power(c, 1.0 + 2.0 * paleness)
    np.subtract(np.float32(1.0), c, out=c)
    return c.reshape(np.shape(rgb))


#: Output rows per band: the filters run band by band, so that a band and its
#: temporaries stay in cache and the image is read and written once. Bands are
#: independent (each carries its own halo of rows), so any number of them can run
#: at a time.
BAND_ROWS = 64


def _banded(image, halo, look, strength):
    """``mix(image.rgb, look, strength)`` computed band by band: each band of
    :data:`BAND_ROWS` output rows is taken with ``halo`` rows above and below
    (border rows repeated, as the vertical samples' Extend does; a view of the
    frame where no row is repeated) and sanitised only where a value is bad
    (:func:`_sanitised`). ``look(band, halo)`` gives the look of the band's inner
    rows as ``(channels, ink)``: R, G and B as three ``(rows, W)`` arrays (None:
    the band's own), and None or an ``(rows, W)`` plane that multiplies them
    (the look is then ``channels * ink``, written straight into the output). The sums per pixel
    are those of the whole-frame computation, so the result is the same for any
    band size and any number of threads (:mod:`addon.core.threads`), provided
    ``halo`` covers the look's vertical reach."""
    arr = check_image(image, channels=(3, 4))
    height = arr.shape[0]
    out = np.empty(arr.shape, np.float32)
    if arr.size == 0:
        return out
    rows = max(BAND_ROWS, 2 * halo)

    def work(r0):
        r1 = min(height, r0 + rows)
        if r0 - halo >= 0 and r1 + halo <= height:
            band = arr[r0 - halo : r1 + halo]
        else:
            band = np.take(arr, np.clip(np.arange(r0 - halo, r1 + halo), 0, height - 1), axis=0)
        if not (band.min() >= -CEILING and band.max() <= CEILING):
            band = _sanitised(band)  # NaN fails both tests
        inner = slice(halo, halo + r1 - r0)
        channels, ink = look(band, halo)
        rgb = band[inner]
        if channels is None and strength == 1.0:
            # The band's own colour times the ink: one contiguous product over
            # every channel with the ink in the R, G and B lanes and 1 in alpha's.
            np.multiply(rgb, _ink_lanes(ink, arr.shape[2]), out=out[r0:r1])
            return
        if channels is None:
            channels = [rgb[..., ch] for ch in range(3)]
        for ch in range(3):  # channel by channel: an inner axis of 3 or 4 is slow
            dest = out[r0:r1, :, ch]
            if strength == 1.0:
                if ink is None:
                    dest[...] = channels[ch]
                else:
                    np.multiply(channels[ch], ink, out=dest)
                continue
            look_ch = channels[ch].copy() if ink is None else channels[ch] * ink
            look_ch -= rgb[..., ch]
            look_ch *= np.float32(strength)
            np.add(rgb[..., ch], look_ch, out=dest)
        if arr.shape[2] == 4:
            out[r0:r1, :, 3] = rgb[..., 3]

    run_bands(work, range(0, height, rows))
    return out


_lanes = threading.local()


def _ink_lanes(ink, channels):
    """An ``(rows, W, channels)`` array (per thread, kept) with ``ink`` in the
    R, G and B lanes and 1 in the alpha lane."""
    n, width = ink.shape
    buf = getattr(_lanes, "buf", None)
    if buf is None or buf.shape[1:] != (width, channels) or len(buf) < n:
        buf = _lanes.buf = np.ones((max(n, BAND_ROWS), width, channels), np.float32)
    lanes = buf[:n]
    for ch in range(3):
        lanes[..., ch] = ink
    return lanes


def _reach(thickness, width):
    """Rows a vertical sample pair at ``+-thickness * width / 2`` reaches."""
    return int(np.floor(thickness * width / 2.0)) + 1


def apply_edges(image, passes=None, **settings):
    """Colour-difference edges drawn as dark lines (``docs/effects/filters.md``, step 1)."""
    s = EDGES.settings(settings)
    width = np.shape(image)[1] if np.ndim(image) == 3 else 0

    def look(band, halo):
        return None, _ink(_planes01(band), s["thickness"], s["threshold"], halo)

    return _banded(image, _reach(s["thickness"], width), look, s["strength"])


def apply_illustration(image, passes=None, **settings):
    """Pale colours with colour-difference edges (``docs/effects/filters.md``, step 2)."""
    s = ILLUSTRATION.settings(settings)
    width = np.shape(image)[1] if np.ndim(image) == 3 else 0

    def look(band, halo):
        c = _planes01(band)
        ink = _ink(c, s["thickness"], s["threshold"], halo)
        return pale(c[:, halo : c.shape[1] - halo], paleness=s["paleness"]), ink

    return _banded(image, _reach(s["thickness"], width), look, s["strength"])


def apply_camera(image, passes=None, **settings):
    """Jitter-softened, contrast-boosted over-exposed look (``docs/effects/filters.md``, step 3)."""
    s = CAMERA.settings(settings)

    def look(band, halo):
        # Every channel (alpha too, unused) on whole rows: an inner axis of 3 or
        # 4 runs numpy's slowest loops.
        j = s["jitter"] * band.shape[1]
        soft = _pair_blend(band, j, 1, np.add)
        soft += band
        soft *= np.float32(1.0 / 3.0)
        c = _clip01(soft)
        boost = _power(c.copy(), 1.0 + s["contrast"])
        boost *= np.float32(2.0)
        lum = c[..., 0] * LUMA[0] + c[..., 1] * LUMA[1] + c[..., 2] * LUMA[2]
        c -= boost
        for ch in range(3):
            c[..., ch] *= lum
        c += boost
        return [c[..., ch] for ch in range(3)], None

    return _banded(image, 0, look, s["strength"])


def apply_projector(image, passes=None, **settings):
    """R, G and B shifted horizontally by their offsets (``docs/effects/filters.md``, step 4)."""
    s = PROJECTOR.settings(settings)

    def look(band, halo):
        width = band.shape[1]
        names = ("red_offset", "green_offset", "blue_offset")
        return [shifted(band[..., ch], -s[name] * width, 1) for ch, name in enumerate(names)], None

    return _banded(image, 0, look, s["strength"])


def luminance_sobel(image):
    """Magnitude of the 3x3 Sobel gradient of Rec. 709 luminance, ``(H, W)`` float32
    (border pixels repeated): the grey-scale edge detector that misses edges
    between different colours of equal luminance. Normalised so that a 0 -> 1 step
    gives 1 (the kernel sum of 4 is divided out)."""
    arr = _sanitised(image)
    lum = arr[..., 0] * LUMA[0] + arr[..., 1] * LUMA[1] + arr[..., 2] * LUMA[2]
    if lum.size == 0:
        return lum
    p = np.pad(lum, 1, mode="edge")
    gx = (p[:-2, 2:] + 2 * p[1:-1, 2:] + p[2:, 2:]) - (p[:-2, :-2] + 2 * p[1:-1, :-2] + p[2:, :-2])
    gy = (p[2:, :-2] + 2 * p[2:, 1:-1] + p[2:, 2:]) - (p[:-2, :-2] + 2 * p[:-2, 1:-1] + p[:-2, 2:])
    return (np.sqrt(gx * gx + gy * gy) / 4.0).astype(np.float32)


#: The filters' one input besides their settings.
IMAGE = Port("image", "Image", "RGBA", default=(0.0, 0.0, 0.0, 1.0), doc="Linear colour")

EDGES = Effect(
    name="edges",
    label="Edges",
    group="RTFX Edges",
    ports=(IMAGE,),
    entry=apply_edges,
    params=(STRENGTH, THICKNESS, THRESHOLD),
    strength="strength",
    doc="Colour-difference edges drawn as dark lines (green/magenta counts)",
)

ILLUSTRATION = Effect(
    name="illustration",
    label="Illustration",
    group="RTFX Illustration",
    ports=(IMAGE,),
    entry=apply_illustration,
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
    group="RTFX Camera",
    ports=(IMAGE,),
    entry=apply_camera,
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
    group="RTFX Projector",
    ports=(IMAGE,),
    entry=apply_projector,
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
