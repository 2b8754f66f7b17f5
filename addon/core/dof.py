"""Depth of field from the Z pass (the talk's slides "被写界深度（DOF）処理",
"デプス値からテーブル参照", "ぼやけ量からブレンド").

Entry points: :func:`apply` (the fast path: ``apply(image, {"depth": z}, **settings)``,
or :mod:`addon.core.dof_bokeh` with ``quality="bokeh"``) and :func:`reference` (the
exact disc scatter, slow), both with the :data:`PARAMS` settings plus the camera's
``sensor_fit`` and ``ortho`` and an optional artist ``curve``. The circle of confusion
is the thin lens Blender's cameras render, ``c(z) = A f (1/zf - 1/z)``
(:func:`coc_px`); the fast path blends as many 4-tap blur levels as the largest blur
needs; :func:`blur_table` is the talk's 256-entry depth-to-blur table. The derivations
(level radii, weights, near blur, the tables' error, the reference's occlusion rule)
and the settings: ``docs/effects/dof.md``.
"""

import math

import numpy as np

from .image import (
    CEILING,
    area_downsample,
    bilinear_axis,
    check_image,
    double_axis,
    kawase_pass,
    kawase_planes,
    kawase_variance,
    pixel_view,
    sanitize,
    upsample,
)
from .params import Effect, Param, Port
from .threads import run_bands, temporary

#: Weight the sharp frame always keeps (talk: a 100% weight on a blur image aliases).
SHARP_FLOOR = 1.0 / 32.0

#: Ratio of a blur level's disc radius to its standard deviation per axis (a uniform
#: disc of radius R has R / 2).
DISC_PER_SIGMA = 2.0

#: Focus distances below this many focal lengths are clamped (a lens cannot focus there).
MIN_FOCUS_FACTOR = 1.001

SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")

#: Quality of the blur: the talk's fast blend, or :mod:`addon.core.dof_bokeh`.
QUALITIES = ("fast", "bokeh")

PARAMS = (
    Param("focal_length", "float", 50.0, 1.0, 5000.0, "mm",
          "Lens focal length (the camera's Focal Length)", camera="lens"),
    Param("sensor_width", "float", 36.0, 1.0, 500.0, "mm",
          "Sensor size along the fitted axis (the camera's Sensor Width)",
          camera="sensor_width"),
    Param("f_stop", "float", 2.8, 0.1, 1000.0, "",
          "Aperture f-number: smaller is more blur (the camera's F-Stop)", label="F-Stop",
          camera="dof.aperture_fstop"),
    Param("focus_distance", "float", 10.0, 0.0, 1e10, "m",
          "Distance of the plane in focus from the camera", camera="dof.focus_distance"),
    Param("max_blur", "float", 0.01, 0.0, 0.25, "fraction of frame width",
          "Largest blur radius; 0 turns the effect off", variant=True),
    Param("near_blur", "float", 0.0, 0.0, 1.0, "",
          "Spread foreground blur over the sharp background behind it (beyond the talk)",
          variant=True, socket_when="near"),
    Param("debug_view", "bool", False, doc="Tint near blur purple and far blur green"),
    Param("blur_lookup", "enum", "exact", choices=("exact", "table_z", "table_w"), socket=False,
          doc="How depth becomes blur: the exact thin-lens formula, or the talk's "
          "256-entry table even in the z-buffer value (table_z: exact but in the entry "
          "holding the focus) or in view depth (table_w: the talk's mistake, the far "
          "background blurred too much)"),
    Param("table_near", "float", 0.1, 0.001, 1e6, "m",
          "Nearest depth the table covers (the talk: the near clip); nearer clamps",
          socket=False),
    Param("table_far", "float", 1000.0, 0.002, 1e10, "m",
          "Farthest depth the table covers (the far clip); farther clamps", socket=False),
    Param("quality", "enum", "fast", choices=QUALITIES, socket=False, variant=True,
          doc="fast: the talk's blend of blur levels; bokeh: layers blurred with the "
          "aperture's shape and highlight sprites (hard-edged bokeh, a few times slower)"),
    Param("aperture_blades", "int", 0, 0, 16, "", socket=False, variant=True,
          camera="dof.aperture_blades",
          doc="Aperture polygon sides (the camera's Blades): 0 is a circle, 3 or more "
          "a polygon; shapes the bokeh quality and the reference"),
    Param("aperture_rotation", "float", 0.0, -180.0, 180.0, "degrees",
          "Rotation of the aperture polygon (the camera's Rotation)", socket=False,
          variant=True, camera="dof.aperture_rotation"),
    Param("aperture_ratio", "float", 1.0, 0.01, 100.0, "",
          "Anamorphic ratio (the camera's Ratio): the bokeh is 1 / ratio as wide as tall",
          socket=False, variant=True, camera="dof.aperture_ratio"),
    Param("use_camera", "bool", True,
          doc="In Blender, take focal length, sensor, f-stop and focus distance from the "
          "scene camera at each frame (off: use the values here)",
          label="Use Scene Camera", socket=False),
)



def level_spec(i):
    """``(octave, passes)`` of blur level ``i >= 1``: its buffer is the frame scaled by
    ``2**-octave`` and blurred with :func:`kawase_pass` for each k in ``passes``.
    Level 1: octave 1, (0,); level 2m: octave m, (0, 1); level 2m + 1: octave m,
    (0, 1, 0, 1)."""
    if i == 1:
        return 1, (0,)
    return i // 2, ((0, 1) if i % 2 == 0 else (0, 1, 0, 1))


def level_radius(i):
    """Disc radius in pixels that blur level ``i`` (0 = the sharp frame) stands for:
    ``DISC_PER_SIGMA * sqrt(4**octave * (V + 1/12 + 1/6) - 1/12)``."""
    if i == 0:
        return 0.0
    octave, passes = level_spec(i)
    var = 4.0**octave * (kawase_variance(passes) + 1.0 / 12.0 + 1.0 / 6.0) - 1.0 / 12.0
    return DISC_PER_SIGMA * math.sqrt(var)


def levels_needed(largest_radius):
    """How many blur levels the fast path builds for a largest blur radius in pixels
    (0 when nothing is blurred)."""
    if not largest_radius > 0:
        return 0
    n = 1
    while level_radius(n) < largest_radius:
        n += 1
    return n


# ---------------------------------------------------------------------------------------
# Circle of confusion


def _number(value, name, *, low, high=math.inf, low_open=False, allow_inf=False):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    bad = math.isnan(x) or (math.isinf(x) and not allow_inf)
    bad = bad or x < low or (low_open and x == low) or x > high
    if bad:
        lo = "(" if low_open else "["
        raise ValueError(f"{name}: must be in {lo}{low}, {high}], got {value!r}")
    return x


def _pixels_per_mm(sensor_width_mm, sensor_fit, image_width, image_height):
    if sensor_fit not in SENSOR_FITS:
        raise ValueError(f"sensor_fit: must be one of {SENSOR_FITS}, got {sensor_fit!r}")
    for name, v in (("image_width", image_width), ("image_height", image_height)):
        if isinstance(v, bool) or int(v) != v or v < 0:
            raise ValueError(f"{name}: must be a whole number >= 0, got {v!r}")
    if sensor_fit == "HORIZONTAL":
        span = image_width
    elif sensor_fit == "VERTICAL":
        span = image_height
    else:
        span = max(image_width, image_height)
    return span / sensor_width_mm


def coc_coefficients(*, focal_length_mm, sensor_width_mm, sensor_fit="AUTO", image_width,
                     image_height, f_stop, focus_distance_m, ortho=False):
    """``(a, b, f)`` such that the signed CoC diameter in pixels is ``a + b / z`` for a
    depth ``z`` in mm, ``z`` clamped to at least ``f`` (the focal length in mm).

    focal_length_mm: (0, inf). sensor_width_mm: (0, inf), the sensor size along the
    fitted axis. sensor_fit: "AUTO", "HORIZONTAL" or "VERTICAL". image_width,
    image_height: pixels, >= 0. f_stop: (0, inf). focus_distance_m: [0, inf] (+Inf
    allowed). ortho: orthographic camera, no depth blur (a = b = 0).
    """
    f = _number(focal_length_mm, "focal_length_mm", low=0.0, low_open=True)
    sensor = _number(sensor_width_mm, "sensor_width_mm", low=0.0, low_open=True)
    n = _number(f_stop, "f_stop", low=0.0, low_open=True)
    zf = _number(focus_distance_m, "focus_distance_m", low=0.0, allow_inf=True) * 1000.0
    ppm = _pixels_per_mm(sensor, sensor_fit, image_width, image_height)
    if ortho:
        return 0.0, 0.0, f
    aperture = f / n
    inv_zf = 1.0 / max(zf, MIN_FOCUS_FACTOR * f)
    scale = aperture * f * ppm
    return scale * inv_zf, -scale, f


def signed_coc_px(depth, *, focal_length_mm, sensor_width_mm, sensor_fit="AUTO", image_width,
                  image_height, f_stop, focus_distance_m, ortho=False):
    """Signed circle of confusion DIAMETER in pixels: negative in front of the focus
    plane, positive behind it, zero on it. Same shape as ``depth``, float32.

    depth: view depth in metres (Blender's Z pass), any shape. NaN counts as background
    (+Inf), depth below the focal length (z <= 0, -Inf included) as the focal length.
    The camera arguments are those of :func:`coc_coefficients` (lens in mm, focus in
    metres, image size in pixels). Thin lens as Cycles renders it: ``c = A f (1/zf - 1/z)``,
    ``A = f / N``; orthographic cameras give 0.
    """
    return _signed_coc(depth, coc_coefficients(
        focal_length_mm=focal_length_mm, sensor_width_mm=sensor_width_mm,
        sensor_fit=sensor_fit, image_width=image_width, image_height=image_height,
        f_stop=f_stop, focus_distance_m=focus_distance_m, ortho=ortho))


#: Bytes of depth per band of :func:`signed_coc_px` (a band's steps run in cache).
COC_BAND_BYTES = 256 * 1024


def _signed_coc(depth, coefficients, limit=None):
    """:func:`signed_coc_px` from ``coc_coefficients``' ``(a, b, f)``, band by band of
    rows into a new array (the input is never touched); with ``limit``, halved (a
    radius) and clamped to ``[-limit, limit]`` in the same bands."""
    a, b, f = coefficients
    depth = np.asarray(depth)
    out = np.empty(depth.shape, np.float32)

    def work(r0):
        inv = out[r0 : r0 + rows]
        inv[...] = depth[r0 : r0 + rows]
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            inv *= np.float32(1000.0)  # mm
            np.clip(inv, np.float32(f), np.float32(np.inf), out=inv)  # max(z, f); NaN stays NaN
            np.divide(np.float32(1.0), inv, out=inv)
        inv[np.isnan(inv)] = 0.0  # NaN depth: background
        inv *= np.float32(b)
        inv += np.float32(a)
        if limit is not None:
            inv *= np.float32(0.5)
            np.clip(inv, -limit, limit, out=inv)

    if depth.ndim == 0:
        out, depth, rows = out.reshape(1), depth.reshape(1), 1
        work(0)
        return out.reshape(())
    rows = max(1, COC_BAND_BYTES // max(1, 4 * depth.size // max(1, depth.shape[0])))
    run_bands(work, range(0, depth.shape[0], rows))
    return out


def coc_px(depth, *, focal_length_mm, sensor_width_mm, sensor_fit="AUTO", image_width,
           image_height, f_stop, focus_distance_m, ortho=False):
    """Circle of confusion DIAMETER in pixels, ``>= 0``: ``abs(signed_coc_px(...))``,
    same arguments."""
    camera = dict(focal_length_mm=focal_length_mm, sensor_width_mm=sensor_width_mm,
                  sensor_fit=sensor_fit, image_width=image_width, image_height=image_height,
                  f_stop=f_stop, focus_distance_m=focus_distance_m, ortho=ortho)
    return np.abs(signed_coc_px(depth, **camera))


def _camera(settings, height, width, sensor_fit, ortho):
    return dict(
        focal_length_mm=settings["focal_length"],
        sensor_width_mm=settings["sensor_width"],
        sensor_fit=sensor_fit,
        image_width=width,
        image_height=height,
        f_stop=settings["f_stop"],
        focus_distance_m=settings["focus_distance"],
        ortho=ortho,
    )


# ---------------------------------------------------------------------------------------
# Depth-to-blur tables and the artist curve

PARAMETERISATIONS = ("z", "w")


def _check_range(near_m, far_m):
    near = _number(near_m, "near_m", low=0.0, low_open=True)
    far = _number(far_m, "far_m", low=near, low_open=True)
    return near, far


def table_depths(parameterisation, *, near_m, far_m, entries=256):
    """Depths in metres of the table's entries: even in the z-buffer value
    ``d = far (1 - near / z) / (far - near)`` (``"z"``) or in view depth ``w`` (``"w"``)."""
    near, far = _check_range(near_m, far_m)
    if parameterisation not in PARAMETERISATIONS:
        raise ValueError(f"parameterisation: must be one of {PARAMETERISATIONS}, "
                         f"got {parameterisation!r}")
    if isinstance(entries, bool) or int(entries) != entries or entries < 2:
        raise ValueError(f"entries: must be a whole number >= 2, got {entries!r}")
    d = np.linspace(0.0, 1.0, int(entries))
    if parameterisation == "w":
        return near + d * (far - near)
    return near / (1.0 - d * (far - near) / far)


def _table_code(parameterisation, depth, near, far):
    z = np.clip(np.nan_to_num(np.asarray(depth, np.float64), nan=far), near, far)
    if parameterisation == "w":
        return (z - near) / (far - near)
    return far * (1.0 - near / z) / (far - near)


def blur_table(parameterisation, *, near_m, far_m, entries=256, **camera):
    """The talk's depth-to-blur lookup table: ``entries`` CoC diameters in pixels.

    ``"z"``: the exact CoC at depths even in the z-buffer value (screen space, where the
    CoC is affine). ``"w"``: the talk's mistake, a blur linear in view depth ``w`` (the
    exact CoC's slope at the focus plane), even in ``w``; it over-blurs far depths by
    ``w / zf``. near_m < far_m: the depth range the table covers, metres. camera: the
    arguments of :func:`coc_coefficients`.
    """
    z = table_depths(parameterisation, near_m=near_m, far_m=far_m, entries=entries)
    if parameterisation == "z":
        return coc_px(z, **camera).astype(np.float64)
    a, b, f = coc_coefficients(**camera)
    zf = max(-b / a, MIN_FOCUS_FACTOR * f) if a > 0 else math.inf  # mm
    if not math.isfinite(zf):
        return np.abs(a + b / np.maximum(z * 1000.0, f))  # slope 0 at infinity: exact
    slope = -b / (zf * zf)  # d c / d z at the focus plane, px per mm
    return slope * np.abs(z * 1000.0 - zf)


def table_lookup(table, parameterisation, depth, *, near_m, far_m):
    """Look ``depth`` (metres) up in ``table`` with linear interpolation between
    entries (a filtered 1-D texture fetch); depths outside [near, far] clamp."""
    near, far = _check_range(near_m, far_m)
    table = np.asarray(table, dtype=np.float64)
    code = _table_code(parameterisation, depth, near, far)
    grid = np.linspace(0.0, 1.0, table.size)
    return np.interp(code, grid, table).astype(np.float32)


def table_error(parameterisation, *, near_m, far_m, entries=256, samples=4096, **camera):
    """Error of :func:`blur_table` against the exact :func:`coc_px`, in pixels, over
    ``samples`` depths spaced evenly in ``log(z)`` over [near, far].

    Returns ``{"max_px", "rms_px", "far_max_px", "near_max_px"}``; "far" is depth beyond
    twice the focus distance, "near" is depth in front of the focus distance.
    """
    near, far = _check_range(near_m, far_m)
    table = blur_table(parameterisation, near_m=near, far_m=far, entries=entries, **camera)
    z = np.geomspace(near, far, int(samples))
    err = np.abs(table_lookup(table, parameterisation, z, near_m=near, far_m=far)
                 - coc_px(z, **camera))
    zf = float(camera["focus_distance_m"])
    far_err = err[z > 2.0 * zf]
    near_err = err[z < zf]
    return {
        "max_px": float(err.max()),
        "rms_px": float(np.sqrt(np.mean(err.astype(np.float64) ** 2))),
        "far_max_px": float(far_err.max()) if far_err.size else 0.0,
        "near_max_px": float(near_err.max()) if near_err.size else 0.0,
    }


def check_curve(points):
    """Validate an artist depth-to-blur curve: at least two ``(depth_m, amount)`` pairs,
    depths > 0 strictly increasing (``inf`` allowed last), amount in [-1, 1] (signed
    fraction of Max Blur: negative blurs as near field, positive as far field)."""
    try:
        arr = np.array(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"curve: expected (depth_m, amount) pairs, got {points!r}") from None
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 2:
        raise ValueError(f"curve: expected at least two (depth_m, amount) pairs, got {points!r}")
    depth, amount = arr[:, 0], arr[:, 1]
    if np.isnan(depth).any() or not (depth > 0).all() or not (np.diff(depth) > 0).all():
        raise ValueError("curve: depths must be > 0 and strictly increasing")
    if not np.isfinite(amount).all() or (np.abs(amount) > 1).any():
        raise ValueError("curve: amounts must be in [-1, 1]")
    return arr


def curve_amount(depth, points):
    """Signed blur amount in [-1, 1] of the artist curve at ``depth`` (metres),
    interpolated linearly in ``1/z`` between control points (so a curve through two
    points of the thin-lens CoC is exact between them), constant beyond the ends."""
    arr = check_curve(points)
    inv_pts = 1.0 / arr[::-1, 0]
    amt = arr[::-1, 1]
    z = np.nan_to_num(np.asarray(depth, np.float64), nan=np.inf)
    with np.errstate(divide="ignore"):
        inv = 1.0 / np.maximum(z, 1e-9)
    return np.interp(inv, inv_pts, amt).astype(np.float32)


# ---------------------------------------------------------------------------------------
# Fast path


def _half_size(height, width):
    return max(1, round(height / 2)), max(1, round(width / 2))


#: Output rows per band of the exact halving in :func:`_downsample`.
HALVE_BAND = 16


def _downsample(arr, height, width):
    """Area downsample; the exact halving of even sizes takes a faster path: band by
    band of rows, the pairs of rows are summed on whole rows, the even and odd columns
    of the sums gathered as whole pixels into contiguous arrays and summed:
    ``((a00 + a10) + (a01 + a11)) / 4`` (within 1 ulp of the general path's sum)."""
    h, w = arr.shape[:2]
    if (h, w) != (2 * height, 2 * width):
        return area_downsample(arr, height, width)
    return _halving(arr)[0]


def _halving(arr, check=False):
    """The exact halving of an even-sized ``arr`` band by band (:func:`_downsample`),
    and with ``check`` whether ``arr`` is finite and within the sanitising ceiling (as
    :func:`_finite_image`, each band's minimum and maximum taken while the band is in
    cache): ``(out, finite)``."""
    arr = np.ascontiguousarray(arr)
    h, w = arr.shape[0] // 2, arr.shape[1] // 2
    out = np.empty((h, w) + arr.shape[2:], np.float32)
    bad = []

    def work(r0):
        r1 = min(h, r0 + HALVE_BAND)
        rows = arr[2 * r0 : 2 * r1]
        _halve_band(rows, out[r0:r1])
        if check and not (-CEILING <= float(rows.min()) and float(rows.max()) <= CEILING):
            bad.append(r0)  # NaN fails both comparisons

    run_bands(work, range(0, h, HALVE_BAND))
    return out, not bad


def _halve_band(rows, out):
    """The exact halving of ``rows`` (an even number of them, even width) into ``out``
    (the sums of :func:`_downsample`)."""
    first = rows[0::2]
    pixels = pixel_view(np.add(first, rows[1::2], out=temporary("halve rows", first.shape)))
    even, odd = (temporary(name, out.shape) for name in ("halve even", "halve odd"))
    pixel_view(even)[...] = pixels[:, 0::2]
    pixel_view(odd)[...] = pixels[:, 1::2]
    np.add(even, odd, out=out)
    out *= np.float32(0.25)


def _min_axis(arr, n_out, axis):
    # Each output pixel takes the minimum of the (at most three) input pixels its
    # interval [i * n_in / n_out, (i + 1) * n_in / n_out) touches.
    n_in = arr.shape[axis]
    if n_in == n_out:
        return arr
    step = n_in / n_out
    i = np.arange(n_out)
    lo = np.floor(i * step).astype(np.intp)
    hi = np.clip(np.ceil((i + 1) * step).astype(np.intp) - 1, lo, n_in - 1)
    mid = np.minimum(lo + 1, hi)
    take = lambda idx: np.take(arr, idx, axis=axis)  # noqa: E731
    return np.minimum(np.minimum(take(lo), take(mid)), take(hi))


def _min_halve(rows, out):
    """The minimum of each 2x2 block of ``rows`` (even sizes) into ``out``: pairs of
    whole rows first (contiguous), then pairs of columns."""
    pairs = np.minimum(rows[0::2], rows[1::2])
    return np.minimum(pairs[:, 0::2], pairs[:, 1::2], out=out)


def _min_pyramid(radius, octaves):
    """Radius maps of octaves 0 .. ``octaves`` scaled by the minimum instead of the
    mean: a texel that holds any sharper pixel counts as that sharp."""
    out = [radius]
    for _ in range(octaves):
        prev = out[-1]
        h, w = _half_size(*prev.shape)
        if prev.shape == (2 * h, 2 * w):  # exact halving: the minimum of each 2x2 block
            out.append(_min_halve(prev, np.empty((h, w), np.float32)))
        else:
            out.append(_min_axis(_min_axis(prev, h, 0), w, 1))
    return out


def _pyramid(image, octaves):
    """Sizes and area-scaled buffers of octaves 0 (the input) .. ``octaves``."""
    sizes, scaled = [image.shape[:2]], [image]
    for _ in range(octaves):
        sizes.append(_half_size(*sizes[-1]))
        scaled.append(_downsample(scaled[-1], *sizes[-1]))
    return sizes, scaled


def _finite_pyramid(image, octaves):
    """``(arr, (sizes, scaled))``: :func:`_finite_image` of ``image`` and
    :func:`_pyramid` of it, the frame checked in the bands of its first halving where
    that is exact (read once; a frame that fails is sanitised and halved again)."""
    arr = check_image(image)
    h, w = arr.shape[:2]
    if octaves and arr.size and h % 2 == 0 and w % 2 == 0:
        half, finite = _halving(arr, check=True)
        if finite:
            sizes, scaled = _pyramid(half, octaves - 1)
            return arr, ([arr.shape[:2], *sizes], [arr, *scaled])
    arr = _finite_image(arr)
    return arr, _pyramid(arr, octaves)


def _radius_pyramids(radius, octaves):
    """The mean (:func:`_pyramid`) and minimum (:func:`_min_pyramid`) pyramids of the
    radius map, octaves 0 .. ``octaves``; where the frame halves exactly, octave 1 of
    both in one pass band by band of rows (each band read once, in cache)."""
    h, w = radius.shape
    if octaves == 0 or h % 2 or w % 2:
        return _pyramid(radius, octaves)[1], _min_pyramid(radius, octaves)
    radius = np.ascontiguousarray(radius)
    mean, low = (np.empty((h // 2, w // 2), np.float32) for _ in range(2))

    def work(r0):
        r1 = min(h // 2, r0 + HALVE_BAND)
        rows = radius[2 * r0 : 2 * r1]
        _halve_band(rows, mean[r0:r1])
        _min_halve(rows, low[r0:r1])

    run_bands(work, range(0, h // 2, HALVE_BAND))
    return ([radius] + _pyramid(mean, octaves - 1)[1],
            [radius] + _min_pyramid(low, octaves - 1))


def _passes(image, passes, scale=True):
    for k in passes:
        image = kawase_pass(image, k, scale=scale)
    return image


#: Weight of pixels sharper than a level in that level (keeps the division defined).
LEAK = 1e-3


def _clip_to(x, hi):
    """``clip(x, 0, hi)`` in place, for float32 ``x`` without NaN and ``0 < hi``
    finite: on the bits as int32 (a non-negative float orders as its bits, a negative
    one has negative bits), the same values by a loop numpy runs faster than its
    float clip (about twice on numpy 1.26)."""
    bits = x.view(np.int32)
    np.clip(bits, 0, np.float32(hi).view(np.int32), out=bits)
    return x


def level_weight(radius, j, out=None):
    """How much a pixel of blur ``radius`` (pixels) takes part in level ``j``: 0 up to
    ``R_(j-1)``, rising linearly to 1 at ``R_j``, plus :data:`LEAK` (into ``out`` when
    given)."""
    lo, hi = level_radius(j - 1), level_radius(j)
    out = np.subtract(radius, np.float32(lo), out=out)
    out *= np.float32(1.0 / (hi - lo))
    _clip_to(out, 1.0)
    out += np.float32(LEAK)
    return out


#: Bytes of image per band of :func:`_weighted_planes`.
WEIGHT_BAND_BYTES = 256 * 1024


def _weighted_planes(image, weight):
    """The premultiplied planes ``image * w`` and ``w``, channel first ``(C + 1, H, W)``,
    band by band of rows, ``weight(rows, out)`` writing the weight of those rows into
    ``out``: one blur pass per plane serves colour and weight, and the ratio and the
    mixes then run on contiguous planes (an operation on one channel of an interleaved
    image strides, and runs at a fraction of numpy's contiguous rate)."""
    h, w, channels = image.shape
    out = np.empty((channels + 1, h, w), np.float32)
    rows = max(1, WEIGHT_BAND_BYTES // max(1, w * channels * 4))

    def work(r0):
        band = slice(r0, r0 + rows)
        weight(band, out[channels, band])
        for c in range(channels):
            np.multiply(image[band, :, c], out[channels, band], out=out[c, band])

    run_bands(work, range(0, h, rows))
    return out


def _normalised_planes(sums, r0=0, r1=None, out=None):
    """Rows ``r0 .. r1 - 1`` of the blurred colour planes over the blurred weight (the
    last plane): ``(C, rows, W)``."""
    return np.divide(sums[:-1, r0:r1], sums[-1, r0:r1], out=out)


def _interleaved(planes, out=None):
    """``(C, H, W)`` planes as an ``(H, W, C)`` image (one plane at a time: numpy's
    strided copies are fast where its strided arithmetic is not), new or ``out``."""
    if out is None:
        out = np.empty(planes.shape[1:] + planes.shape[:1], np.float32)
    for c in range(planes.shape[0]):
        out[..., c] = planes[c]
    return out


class _Levels:
    """Blur level images, each built once from its octave's buffer and radius map:
    ``blur(octave * w) / blur(w)``. An odd level ``2m + 1`` continues the blurred sums of
    level ``2m`` (same weight) with two more passes. The sums are channel-first planes,
    kept unscaled (16 times the mean per pass, exactly): the ratio does not need the
    scale."""

    def __init__(self, scaled, radii):
        self.scaled, self.radii, self.sums, self.cache = scaled, radii, {}, {}

    def _sums(self, i):
        if i not in self.sums:
            octave, passes = level_spec(i)
            if i > 1 and i % 2 == 1:
                sums, passes = self._sums(i - 1), passes[len(level_spec(i - 1)[1]):]
            else:
                radius = self.radii[octave]
                sums = _weighted_planes(self.scaled[octave], lambda rows, out:
                                        level_weight(radius[rows], i, out))
            for k in passes:
                sums = kawase_planes(sums, k, scale=False)
            self.sums[i] = sums
        return self.sums[i]

    def prepare(self, i):
        """Build what :meth:`rows` of level ``i`` reads (before bands run on threads)."""
        if i == 1:
            self[1]
        else:
            self._sums(i)

    def rows(self, i, r0, r1):
        """Rows ``r0 .. r1 - 1`` of level ``i`` (prepared): level 1's own ``(rows, W, C)``,
        or the ratio of the blurred sums' rows as ``(C, rows, W)`` planes (a level above
        1 is never stored whole) in this thread's temporary, valid until the next call."""
        if i == 1:
            return self[1][r0:r1]
        sums = self.sums[i]
        shape = (sums.shape[0] - 1, r1 - r0, sums.shape[2])
        return _normalised_planes(sums, r0, r1, temporary("level rows", shape))

    def planes(self, i):
        """Level ``i`` as ``(C, H, W)`` planes (level 1 as a strided view)."""
        return np.moveaxis(self[1], 2, 0) if i == 1 else self[i]

    def __getitem__(self, i):
        """Level ``i``: level 1 as an ``(H, W, C)`` image (too small a blur to carry a
        halo: a plain blur), a level above as ``(C, H, W)`` planes."""
        if i not in self.cache:
            if i == 1:
                octave, passes = level_spec(1)
                self.cache[i] = _passes(self.scaled[octave], passes)
            else:
                self.cache[i] = _normalised_planes(self._sums(i))
        return self.cache[i]


def _expand(t):
    return t[..., None] if t.ndim == 2 else t


def _mix_into(b, a, t):
    """``a + (b - a) * t`` computed in ``b``'s memory (a 2-D ``t`` one channel at a
    time: see :func:`_weighted_planes`)."""
    b -= a
    if t.ndim == 2 and b.ndim == 3:
        for c in range(b.shape[2]):
            b[..., c] *= t
    else:
        b *= _expand(t)
    b += a
    return b


def _mix_planes(b, a, t):
    """:func:`_mix_into` for ``(C, rows, W)`` planes and a ``(rows, W)`` factor."""
    b -= a
    b *= t
    b += a
    return b


def _upsample_planes(planes, height, width):
    """:func:`upsample` of ``(C, h, w)`` planes (the same sums per texel)."""
    c, h, w = planes.shape
    if (2 * h, 2 * w) != (height, width):
        moved = np.moveaxis(planes, 0, 2)  # bilinear_upsample's sums, any plane count
        return np.ascontiguousarray(np.moveaxis(
            bilinear_axis(bilinear_axis(moved, width, 1), height, 0), 2, 0))
    wide = double_axis(planes.reshape(c * h, w), 1).reshape(c, h, 2 * w)
    return double_axis(wide, 1)


def _blend_down(levels, radii, sizes, n, last):
    """Mix levels ``n - 1 .. 1`` into level ``n``, coarse to fine, as long as a level's
    octave is at least ``last``; returns the blend at the octave it reached as
    ``(C, H, W)`` planes."""
    blend, octave = np.array(levels.planes(n)), level_spec(n)[0]
    for j in range(n - 1, 0, -1):
        if level_spec(j)[0] < last:
            break
        while octave > level_spec(j)[0]:
            octave -= 1
            blend = _upsample_planes(blend, *sizes[octave])
        blend = _mix_planes(blend, levels.planes(j), _mix_t(radii[octave], j))
    return blend


def _mix_t(radius, j, out=None):
    """Factor of the mix of level ``j + 1``'s blend into level ``j`` (into ``out``
    when given)."""
    lo, hi = level_radius(j), level_radius(j + 1)
    t = np.subtract(radius, np.float32(lo), out=out)
    t *= np.float32(1.0 / (hi - lo))
    return _clip_to(t, 1.0)


#: Bytes of radius per band of :func:`_magnitude`.
MAGNITUDE_BAND_BYTES = 256 * 1024


def _magnitude(signed, out):
    """``(|signed|, max |signed|)`` band by band of rows (each band's largest value
    taken while it is in cache), into ``out`` (``signed`` itself allowed); 0.0 for an
    empty map."""
    if not signed.size:
        return np.abs(signed, out=out), 0.0
    rows = max(1, MAGNITUDE_BAND_BYTES // (4 * signed.shape[1]))
    largest = []

    def work(r0):
        band = np.abs(signed[r0 : r0 + rows], out=out[r0 : r0 + rows])
        largest.append(float(band.max()))

    run_bands(work, range(0, signed.shape[0], rows))
    return out, float(np.max(largest))  # NaN, were there one, wins in any order


def blend_levels(sharp, radius, pyramid=None, largest=None):
    """The fast path's blend (``docs/effects/dof.md``): ``sharp`` (H, W, C) float32 finite,
    ``radius`` (H, W) blur radius in pixels, >= 0. Builds only the levels the largest
    radius (``largest`` when the caller has it) needs. ``pyramid``: ``(sizes, scaled)``
    of ``sharp`` from :func:`_pyramid` when already built (deep enough). Returns a new
    (H, W, C) float32 image."""
    if largest is None:
        largest = float(radius.max()) if radius.size else 0.0
    n = levels_needed(largest)
    if n == 0:
        return sharp.copy()
    top = level_spec(n)[0]
    sizes, scaled = pyramid or _pyramid(sharp, top)
    radii, minima = _radius_pyramids(radius, top)
    levels = _Levels(scaled, minima)
    halves = [sizes[o] == (2 * sizes[o + 1][0], 2 * sizes[o + 1][1]) for o in range(top)]
    if halves[0] and sizes[1][0] >= 2 and (top == 1 or halves[1]):
        coarse = None if top == 1 else _blend_down(levels, radii, sizes, n, 2)
        return _fine_tail(levels, radii[1], coarse, sharp, radius, n)
    return _sharp_mix(_interleaved(_blend_down(levels, radii, sizes, n, 1)), sharp, radius)


#: Output rows per band of the full-resolution tail (two per row of octave 1).
TAIL_BAND = 32


def _sharp_t(radius, out=None):
    t = np.multiply(radius, np.float32((1.0 - SHARP_FLOOR) / level_radius(1)), out=out)
    return _clip_to(t, 1.0 - SHARP_FLOOR)


def _double_rows(a, i0, i1, out):
    """Rows ``2 i0 .. 2 i1 - 1`` of the x2 bilinear doubling of ``a`` along its rows into
    ``out``, from the rows of ``a`` they read: output row 2i samples
    ``a[i] - (a[i] - a[i-1]) / 4``, row 2i+1 ``a[i] + (a[i+1] - a[i]) / 4`` (edges clamp;
    the sums of :func:`double_axis`)."""
    h = a.shape[0]
    s0, s1 = max(i0 - 1, 0), min(i1, h - 1)
    later = a[s0 + 1 : s1 + 1]  # step[i - s0] = (a[i+1] - a[i]) / 4
    step = np.subtract(later, a[s0:s1], out=temporary("double rows step", later.shape))
    step *= np.float32(0.25)
    even, odd = out[0::2], out[1::2]
    lo = max(i0, 1)
    np.subtract(a[lo:i1], step[lo - 1 - s0 : i1 - 1 - s0], out=even[lo - i0 :])
    if i0 == 0:
        even[0] = a[0]
    hi = max(min(i1, h - 1), i0)
    np.add(a[i0:hi], step[i0 - s0 : hi - s0], out=odd[: hi - i0])
    if i1 == h:
        odd[-1] = a[h - 1]
    return out


def _fine_tail(levels, radius_1, coarse, sharp, radius, n):
    """Octave 1 and the full-resolution tail, band by band of rows, where the frame
    and octave 1 halve exactly: the blend at octave 1 (``coarse``, the blend at octave
    2, doubled, or level ``n`` when it is at octave 1, mixed with the levels of octave
    1) is made for the band's rows and the row each side, doubled to the frame's size
    and mixed with the sharp frame (:func:`_sharp_mix`), so octave 1's levels and
    blend are never stored whole. The blend is mixed with levels 3 and 2 as
    channel-first planes (contiguous arithmetic), then interleaved for level 1 and the
    doublings. The same sums as :func:`_blend_down` and :func:`_sharp_mix`, so the
    same result."""
    h, w = radius_1.shape
    fine = [j for j in range(min(n - 1, 3), 0, -1)]
    for j in set(fine) | ({n} if coarse is None else set()):
        levels.prepare(j)
    wide = None
    if coarse is not None:  # octave 2's blend (planes), doubled along columns
        c, ch, cw = coarse.shape
        wide = double_axis(coarse.reshape(c * ch, cw), 1).reshape(c, ch, 2 * cw)
    out = np.empty(sharp.shape, np.float32)
    rows = max(1, TAIL_BAND // 2)

    def work(i0):
        i1 = min(h, i0 + rows)
        lo, hi = max(i0 - 1, 0), min(i1 + 1, h)  # octave-1 rows the doubling reads
        planar = wide is not None or n > 1  # level 1 alone is interleaved
        if wide is None:  # level n's rows (a temporary or a view: copied)
            level = levels.rows(n, lo, hi)
            blend = temporary("tail blend", level.shape)
            blend[...] = level
        else:
            j0, j1 = lo // 2, (hi + 1) // 2
            doubled = temporary("tail blend", (wide.shape[0], 2 * (j1 - j0), wide.shape[2]))
            _double_rows(wide.transpose(1, 0, 2), j0, j1, doubled.transpose(1, 0, 2))
            blend = doubled[:, lo - 2 * j0 : hi - 2 * j0]
        pixels = (hi - lo, w, sharp.shape[2])
        for j in fine:
            t = _mix_t(radius_1[lo:hi], j, temporary("tail mix", (hi - lo, w)))
            if j > 1:
                _mix_planes(blend, levels.rows(j, lo, hi), t)
                continue
            if planar:
                blend = _interleaved(blend, temporary("tail pixels", pixels))
                planar = False
            _mix_into(blend, levels.rows(1, lo, hi), t)
        if planar:
            blend = _interleaved(blend, temporary("tail pixels", pixels))
        wide_band = double_axis(blend, 1, temporary("tail columns", (hi - lo, 2 * w) + pixels[2:]))
        band = _double_rows(wide_band, i0 - lo, i1 - lo, out[2 * i0 : 2 * i1])
        base = sharp[2 * i0 : 2 * i1]
        band -= base
        t = _sharp_t(radius[2 * i0 : 2 * i1], temporary("tail sharp", band.shape[:2]))
        for c in range(band.shape[2]):
            band[..., c] *= t
        band += base

    run_bands(work, range(0, h, rows))
    return out


def _sharp_mix(blend, sharp, radius):
    """The full-resolution tail: ``blend`` (octave 1) doubled to the frame's size and
    mixed with the sharp frame by ``t = (1 - SHARP_FLOOR) * min(radius / R_1, 1)``."""
    height, width = sharp.shape[:2]
    return _mix_into(upsample(blend, height, width), sharp, _sharp_t(radius))


def hat_weight(radius, j, n):
    """Weight of level ``j`` (0 = sharp) among levels ``0 .. n`` for blur ``radius``
    (pixels): the piecewise linear hat over the knots ``level_radius(0 .. n)``; level
    ``n`` takes every radius beyond its own."""
    mid = level_radius(j)
    rising = (np.clip((radius - level_radius(j - 1)) / np.float32(mid - level_radius(j - 1)),
                      0.0, 1.0) if j > 0 else np.ones_like(radius))
    if j == n:
        return rising
    hi = level_radius(j + 1)
    falling = np.clip((np.float32(hi) - radius) / np.float32(hi - mid), 0.0, 1.0)
    return np.where(radius <= mid, rising, falling)


def _near_sums(near, sizes, scaled):
    """Premultiplied near-field layer: every pixel scatters its colour with the blur
    levels of its own near radius (hat weights), summed coarse to fine. ``sizes`` and
    ``scaled``: the frame's pyramid (at least as deep as the near levels need).
    Returns the layer's colour sums and coverage at octave 1 as ``(C + 1, H, W)``
    planes (coverage last)."""
    n = levels_needed(float(near.max()))
    top = level_spec(n)[0]
    _, radii = _pyramid(near, top)
    total = None
    for octave in range(top, 0, -1):
        if total is not None:
            total = _upsample_planes(total, *sizes[octave])
        radius = radii[octave]
        for j in range(1, n + 1):
            if level_spec(j)[0] != octave:
                continue
            sums = _weighted_planes(scaled[octave], lambda rows, out, j=j, radius=radius:
                                    np.copyto(out, hat_weight(radius[rows], j, n)))
            for k in level_spec(j)[1]:
                sums = kawase_planes(sums, k)
            if total is None:
                total = sums
            else:
                total += sums
    return total


def _near_layer(near, sizes, scaled):
    """:func:`_near_sums` at full size, ``(C + 1, H, W)`` planes."""
    return _upsample_planes(_near_sums(near, sizes, scaled), *sizes[0])


def _near_mix(target, planes, near, n, strength):
    """Mix the near layer (``planes`` of colour sums and coverage, full size) into
    ``target`` where its coverage exceeds the sharp frame's own share: ``target +
    (colour / coverage - target) * excess``. The planes' colour is divided in place."""
    colour, coverage = planes[:-1], planes[-1]
    own = np.float32(1.0) - hat_weight(near, 0, n)
    excess = np.clip(coverage - own, 0.0, 1.0) * np.float32(strength)
    colour /= np.maximum(coverage, np.float32(1e-6))
    layer = _interleaved(colour, temporary("near layer", target.shape))
    layer -= target
    for c in range(layer.shape[2]):  # one channel at a time (see _weighted_planes)
        layer[..., c] *= excess
    target += layer


#: Output rows per band of the near layer's doubling and mix (two per row of octave 1).
NEAR_BAND = 32


def _near_tail(target, sums, near, n, strength):
    """:func:`_near_mix` of the octave-1 sums (planes) doubled to ``target``'s size
    (exactly twice theirs), band by band of rows, so the full-size layer is never
    stored (the sums of :func:`_upsample_planes`, so the same result)."""
    planes, h, w = sums.shape
    rows = max(1, NEAR_BAND // 2)

    def work(i0):
        i1 = min(h, i0 + rows)
        lo, hi = max(i0 - 1, 0), min(i1 + 1, h)  # octave-1 rows the doubling reads
        band = temporary("near rows", (planes, hi - lo, w))
        band[...] = sums[:, lo:hi]
        wide = double_axis(band.reshape(planes * (hi - lo), w), 1,
                           temporary("near columns", (planes * (hi - lo), 2 * w)))
        wide = wide.reshape(planes, hi - lo, 2 * w)
        doubled = temporary("near doubled", (planes, 2 * (i1 - i0), 2 * w))
        _double_rows(wide.transpose(1, 0, 2), i0 - lo, i1 - lo, doubled.transpose(1, 0, 2))
        _near_mix(target[2 * i0 : 2 * i1], doubled, near[2 * i0 : 2 * i1], n, strength)

    run_bands(work, range(0, h, rows))


def _near_box(near, n):
    """Rows and columns holding near pixels, widened by the spread of level ``n`` (its
    blur reaches about 1.5 R), starting and ending on its octave's texels (where the
    frame's own size halves exactly, the box's octaves are the frame's)."""
    margin = int(math.ceil(1.5 * level_radius(n))) + 4
    align = 2 ** level_spec(n)[0]
    box = []
    for axis in (1, 0):
        hits = np.flatnonzero(near.max(axis=axis) > 0)
        lo = max(0, (int(hits[0]) - margin) // align * align)
        hi = int(hits[-1]) + 1 + margin
        hi = min(near.shape[1 - axis], lo + -(-(hi - lo) // align) * align)
        box.append(slice(lo, hi))
    return tuple(box)


def near_spread(out, sharp, signed_radius, strength, pyramid=None):
    """Spread foreground (near-field) blur over what lies behind it (``docs/effects/dof.md``),
    computed only over the box of near pixels widened by their spread. ``pyramid``: the
    frame's ``(sizes, scaled)`` when built. Returns ``out`` changed in place."""
    if strength <= 0 or not signed_radius.size:
        return out
    near = np.maximum(-signed_radius, 0.0)
    if not near.max() > 0:
        return out
    n = levels_needed(float(near.max()))
    box = _near_box(near, n)
    near = near[box]
    if near.size < 0.8 * signed_radius.size or pyramid is None:
        pyramid = _pyramid(sharp[box], level_spec(n)[0])
    else:
        box = (slice(None), slice(None))
        near = np.maximum(-signed_radius, 0.0)
    sizes, scaled = pyramid
    target = out[box]
    if sizes[0] == (2 * sizes[1][0], 2 * sizes[1][1]) and sizes[1][0] >= 2:
        _near_tail(target, _near_sums(near, sizes, scaled), near, n, strength)
    else:
        _near_mix(target, _near_layer(near, sizes, scaled), near, n, strength)
    return out


def debug_tint(out, signed_radius, limit):
    """The talk's debug view: ``mix(out, tint, 0.5 u)``, ``u = |r| / limit``; purple in
    front of the focus plane, green behind. Returns ``out`` changed in place."""
    if limit <= 0 or out.shape[2] < 3:
        return out
    u = np.abs(signed_radius) * np.float32(1.0 / limit)
    np.clip(u, 0.0, 1.0, out=u)
    u *= np.float32(0.5)
    near = (signed_radius < 0).astype(np.float32)
    for channel, tint in ((0, near), (1, np.float32(1.0) - near), (2, near)):
        plane = out[..., channel]
        plane += (tint - plane) * u
    return out


# ---------------------------------------------------------------------------------------
# Entry point


#: Bytes of image per band of the finiteness check (both reductions of a band in cache).
CHECK_BAND_BYTES = 256 * 1024


def _finite_image(image):
    """``image`` itself when it is already finite and within the sanitising ceiling
    (a minimum and a maximum band by band, no copy; NaN fails both comparisons), else a
    sanitised copy."""
    arr = check_image(image)
    if not arr.size:
        return sanitize(arr)
    rows = max(1, CHECK_BAND_BYTES // (arr[0].size * 4))
    for r0 in range(0, arr.shape[0], rows):
        band = arr[r0 : r0 + rows]
        if not (-CEILING <= float(band.min()) and float(band.max()) <= CEILING):
            return sanitize(arr)
    return arr


def _depth_pass(passes, shape):
    if not isinstance(passes, dict) or "depth" not in passes:
        raise ValueError("passes: needs a 'depth' entry (the Z pass in metres, (H, W))")
    depth = check_image(passes["depth"], "passes['depth']", channels=(1,), allow_2d=True)
    if depth.ndim == 3:
        depth = depth[..., 0]
    if depth.shape != shape:
        raise ValueError(f"passes['depth']: shape {depth.shape} does not match the image "
                         f"{shape}")
    return depth


TABLE_ENTRIES = 256


def _table_kind(settings):
    """``None`` for the exact formula, else the table's parameterisation ("z", "w")."""
    lookup = settings.get("blur_lookup", "exact")
    return None if lookup == "exact" else lookup[len("table_"):]


def check_table_range(settings):
    """The table's ``(near, far)`` in metres, or a ValueError naming both settings."""
    near, far = settings["table_near"], settings["table_far"]
    if not far > near:
        raise ValueError(f"dof.table_far ({far}) must be greater than dof.table_near ({near})")
    return near, far


def _table_coc(depth, settings, camera):
    """Signed CoC diameter in pixels looked up in the talk's 256-entry table (linear
    interpolation between entries, depths outside the table's range clamped), signed
    by the side of the focus plane as the exact CoC."""
    near, far = check_table_range(settings)
    kind = _table_kind(settings)
    table = blur_table(kind, near_m=near, far_m=far, entries=TABLE_ENTRIES, **camera)
    c = table_lookup(table, kind, depth, near_m=near, far_m=far)
    sign = np.sign(signed_coc_px(depth, **camera))
    return c * sign.astype(np.float32)


def signed_radius(depth, settings, *, sensor_fit="AUTO", ortho=False, curve=None):
    """Signed blur radius in pixels, clamped to Max Blur (``max_blur * W``): from the
    artist ``curve`` when given, else from the thin-lens CoC (half its diameter), exact
    or through the talk's table (``blur_lookup``)."""
    h, w = depth.shape
    limit = np.float32(settings["max_blur"] * w)
    if curve is not None:
        return curve_amount(depth, curve) * limit
    camera = _camera(settings, h, w, sensor_fit, ortho)
    if not _table_kind(settings) or ortho:
        return _signed_coc(depth, coc_coefficients(**camera), limit)
    c = _table_coc(depth, settings, camera)
    c *= np.float32(0.5)
    return np.clip(c, -limit, limit, out=c)


def _px(x):
    return f"{x:.0f}" if x >= 100 else f"{x:.2g}"


def bokeh_radius(depth, settings, **camera):
    """Signed radius the bokeh quality blurs with (:func:`signed_radius`, ``camera``
    its keywords), of the 3x3 minimum ``depth``, so that the anti-aliased edge pixels
    of a small light blur with the light; except where that would make a pixel
    blurred by its own depth (radius >= :data:`addon.core.dof_bokeh.SHARP_RADIUS`)
    sharp: the edge of an in-focus subject does not take the blurred background's
    pixels beside it into the subject."""
    from . import dof_bokeh

    signed = signed_radius(dof_bokeh.min_filter3(depth), settings, **camera)
    own = signed_radius(depth, settings, **camera)
    sharp = dof_bokeh.SHARP_RADIUS
    pulled = (np.abs(signed) < sharp) & (np.abs(own) >= sharp)
    signed[pulled] = own[pulled]
    return signed


def notes(settings, *, width, height, sensor_fit="AUTO"):
    """Lines for the artist about ``settings`` at a ``width x height`` render: with a
    table lookup, its error against the exact formula (:func:`table_error`) as blur
    radius in pixels, overall and for the far background."""
    s = EFFECT.settings(settings)
    kind = _table_kind(s)
    if kind is None:
        return []
    near, far = check_table_range(s)
    camera = _camera(s, height, width, sensor_fit, False)
    e = table_error(kind, near_m=near, far_m=far, entries=TABLE_ENTRIES, **camera)
    limit = s["max_blur"] * width
    lines = [f"{TABLE_ENTRIES}-entry {kind} table: blur radius off by up to "
             f"{_px(e['max_px'] / 2)} px (far background {_px(e['far_max_px'] / 2)} px) "
             f"at {width}x{height}, before the Max Blur limit of {_px(limit)} px"]
    if kind == "w":
        lines.append("the talk's mistake: a blur linear in view depth over-blurs "
                     "distance w by w / focus distance")
    return lines


def aperture(settings):
    """``(blades, rotation_rad, ratio)`` of the settings' aperture shape."""
    return (int(settings["aperture_blades"]), math.radians(settings["aperture_rotation"]),
            float(settings["aperture_ratio"]))


def apply(image, passes, *, sensor_fit="AUTO", ortho=False, curve=None, **settings):
    """Depth of field: with ``quality`` "fast" (the default) the talk's blend of Kawase
    blur levels; with "bokeh" :func:`addon.core.dof_bokeh.bokeh` (the aperture's shape,
    highlight sprites).

    image: (H, W, C) linear float image, C = 1, 3 or 4 (NaN/Inf sanitised).
    passes: ``{"depth": (H, W) metres}`` (Blender's Z pass; 1e10 where nothing was hit).
    settings: :data:`PARAMS` names (focal_length mm, sensor_width mm, f_stop,
    focus_distance m, max_blur fraction of the frame width, near_blur 0..1,
    debug_view). sensor_fit: "AUTO", "HORIZONTAL" or "VERTICAL" (with VERTICAL,
    sensor_width is the sensor height). ortho: orthographic camera (no depth blur).
    curve: optional artist depth-to-blur curve, see :func:`check_curve`.
    Returns a new (H, W, C) float32 image.
    """
    s = EFFECT.settings(settings)
    arr = check_image(image)  # made finite below (fast: with its first halving)
    depth = _depth_pass(passes, arr.shape[:2])
    if sensor_fit not in SENSOR_FITS:
        raise ValueError(f"sensor_fit: must be one of {SENSOR_FITS}, got {sensor_fit!r}")
    if curve is not None:
        check_curve(curve)
    if _table_kind(s):
        check_table_range(s)
    if arr.size == 0:
        return arr.copy()
    if s["quality"] == "bokeh":
        from . import dof_bokeh

        arr = _finite_image(arr)

        z = depth
        if not np.isfinite(float(depth.min())):  # NaN (a miss) is far; -Inf is at the lens
            z = np.nan_to_num(depth, nan=np.inf, posinf=np.inf, neginf=0.0)
        signed = bokeh_radius(z, s, sensor_fit=sensor_fit, ortho=bool(ortho), curve=curve)
        out = dof_bokeh.bokeh(arr, signed, s["near_blur"], aperture=aperture(s))
        if s["debug_view"]:
            r = signed_radius(depth, s, sensor_fit=sensor_fit, ortho=bool(ortho), curve=curve)
            debug_tint(out, r, s["max_blur"] * arr.shape[1])
        return out
    r = signed_radius(depth, s, sensor_fit=sensor_fit, ortho=bool(ortho), curve=curve)
    signed_needed = s["near_blur"] > 0 or s["debug_view"]
    # r is a new array: where nothing reads the sign after, the radius takes its place.
    radius, largest = _magnitude(r, np.empty_like(r) if signed_needed else r)
    n = levels_needed(largest)
    arr, pyramid = _finite_pyramid(arr, level_spec(n)[0] if n else 0)
    out = blend_levels(arr, radius, pyramid, largest)
    near_spread(out, arr, r, s["near_blur"], pyramid)
    if s["debug_view"]:
        debug_tint(out, r, s["max_blur"] * arr.shape[1])
    return out


# ---------------------------------------------------------------------------------------
# Exact reference


def _coverage_norm(radius, aperture=(0, 0.0, 1.0)):
    """Total anti-aliased coverage of an aperture of ``radius`` pixels on the pixel
    grid (so that each pixel scatters exactly unit energy)."""
    from .dof_bokeh import aperture_gauge

    top = _reach(radius, aperture)
    grid = np.arange(-top, top + 1, dtype=np.float64)
    gauge = np.array([aperture_gauge(float(x), float(y), aperture)
                      for y in grid for x in grid])
    r = np.linspace(0.0, top + 0.5, 64 * (top + 1) + 1)
    norm = np.clip(0.5 + (r[:, None] - gauge[None, :, 0]) / gauge[None, :, 1], 0.0, 1.0)
    return np.interp(radius, r, norm.sum(axis=1)).astype(np.float32)


def _reach(radius, aperture):
    """Offsets (px) an aperture of the largest ``radius`` can reach."""
    widest = max(1.0, 1.0 / aperture[2])
    return int(math.ceil(float(radius.max()) * widest + 0.5)) if radius.size else 0


def reference_gather(image, depth, radius, *, aperture=(0, 0.0, 1.0), near=None):
    """Scatter of anti-aliased apertures of ``radius`` (H, W) pixels, written as a
    gather over offsets, with the occlusion rule of ``docs/effects/dof.md``. ``image``
    (H, W, C) finite float32, ``depth`` (H, W) metres (finite or +Inf). ``aperture``
    ``(blades, rotation_rad, ratio)`` (see :mod:`addon.core.dof_bokeh`); ``near``: (H, W)
    bool, the pixels in front of the focus plane, which spread with the shape turned
    by 180 degrees. A pixel at offset ``d`` from the sample is covered
    ``clamp(1/2 + (r - g(d)) / |grad g|, 0, 1)``, ``g`` the aperture's gauge (the
    distance for a circle).

    Past the frame the lens sees what continues there: the samples are the frame
    extended by its edge pixels (colour, radius, depth, near field) as far as any
    aperture reaches, the border policy of the bokeh quality
    (:func:`addon.core.dof_bokeh.border_pads`), so that a border pixel receives as
    an inner one does rather than being renormalised over the part of the discs
    inside the frame."""
    from .dof_bokeh import aperture_gauge

    h, w, c = image.shape
    if image.size == 0:
        return image.copy()
    top = _reach(radius, aperture)
    inv_norm = np.float32(1.0) / _coverage_norm(radius, aperture)
    pad = ((top, top), (top, top))
    img_p = np.pad(image, pad + ((0, 0),), mode="edge")
    r_p = np.pad(radius, pad, mode="edge")
    z_p = np.pad(depth, pad, mode="edge")
    inv_p = np.pad(inv_norm, pad, mode="edge")
    near_p = None if near is None or not near.any() else np.pad(near, pad, mode="edge")
    row_max = r_p.max(axis=1)
    acc = np.zeros_like(image)
    total = np.zeros((h, w), np.float32)
    for dy in range(-top, top + 1):
        for dx in range(-top, top + 1):
            dist = math.hypot(dx, dy)
            if dist > top:
                continue
            # The receiver lies at -d from the sample it reads (+d from it when the
            # sample is in the near field: the shape turned by 180 degrees).
            g_far, s_far = aperture_gauge(-dx, -dy, aperture)
            g_near, s_near = aperture_gauge(dx, dy, aperture)
            reach = min(g_far, g_near)
            # Only rows whose samples reach this far can receive anything.
            rows = np.flatnonzero(row_max[top + dy : top + dy + h] + 1.0 > reach)
            if rows.size == 0:
                continue
            p0, p1 = int(rows[0]), int(rows[-1]) + 1
            sl = (slice(top + dy + p0, top + dy + p1), slice(top + dx, top + dx + w))
            wgt = np.clip((r_p[sl] - np.float32(g_far)) * np.float32(1.0 / s_far) + 0.5,
                          0.0, 1.0)
            if near_p is not None:
                turned = np.clip((r_p[sl] - np.float32(g_near)) * np.float32(1.0 / s_near)
                                 + 0.5, 0.0, 1.0)
                wgt = np.where(near_p[sl], turned, wgt)
            jump = r_p[sl] - radius[p0:p1]
            hidden = (z_p[sl] > depth[p0:p1]) & (jump > np.float32(dist - 0.5))
            wgt[hidden] = 0.0
            wgt *= inv_p[sl]
            acc[p0:p1] += img_p[sl] * wgt[..., None]
            total[p0:p1] += wgt
    return acc / np.maximum(total, np.float32(1e-30))[..., None]


def reference(image, passes, *, sensor_fit="AUTO", ortho=False, curve=None, **settings):
    """Depth of field, exact reference: the same blur radius per pixel as :func:`apply`
    (Cycles' thin-lens CoC clamped to Max Blur) rendered as a scatter of the aperture's
    shape, the frame extended by its edge pixels (:func:`reference_gather`; quality
    does not matter). Same arguments as :func:`apply`; near_blur and
    debug_view are ignored (the reference is the physical blur only). Slow."""
    s = EFFECT.settings(settings)
    arr = _finite_image(image)
    depth = _depth_pass(passes, arr.shape[:2])
    if arr.size == 0:
        return arr.copy()
    r = signed_radius(depth, s, sensor_fit=sensor_fit, ortho=bool(ortho), curve=curve)
    z = np.nan_to_num(depth, nan=np.inf, posinf=np.inf, neginf=0.0)
    return reference_gather(arr, z, np.abs(r), aperture=aperture(s), near=r < 0)


EFFECT = Effect(
    name="dof",
    label="Depth of Field",
    params=PARAMS,
    passes=("depth",),
    strength="max_blur",
    doc="Thin-lens depth of field from the Z pass, blended from Kawase blur levels",
    group="RTFX Z Defocus",
    ports=(
        Port("image", "Image", "RGBA", default=(0.0, 0.0, 0.0, 1.0), doc="Linear colour"),
        Port("depth", "Depth", default=1e10, min=0.0, doc="Blender's Z pass, metres",
             feed="depth"),
        Port("sensor_fit", "Sensor Fit", "INT", default=0, min=0, max=len(SENSOR_FITS) - 1,
             doc="The camera's Sensor Fit: " + ", ".join(
                 f"{i} {fit.title()}" for i, fit in enumerate(SENSOR_FITS))
             + " (Auto: the larger side; Vertical: Sensor Width is the sensor height)",
             camera="sensor_fit", after="sensor_width"),
        Port("ortho", "Orthographic", "BOOLEAN", default=False,
             doc="The camera is orthographic: no depth blur", camera="type",
             after="sensor_width"),
    ),
    entry=apply,
    notes=notes,
)
