"""Depth of field from the Z pass (talk: "被写界深度（DOF）処理"; DESIGN.md 2.2).

Circle of confusion
-------------------
Thin lens, focal length ``f`` (mm), f-number ``N``, aperture ``A = f / N`` (mm), focus
distance ``zf`` and depth ``z`` (both converted to mm). The circle of confusion on the
sensor, as a DIAMETER in mm, signed (near negative, far positive)::

    c(z) = A f (z - zf) / (z (zf - f)) = A f (1/zf - 1/z) / (1 - f/zf)

It is affine in ``1/z``: ``c = a + b / z``. It is converted to pixels by the sensor fit:
``px_per_mm = S / sensor`` with ``S`` the image width (``HORIZONTAL``), the image height
(``VERTICAL``; then ``sensor_width`` is the camera's sensor height) or the larger of the
two (``AUTO``, Blender's rule). Clamps, so that every input gives a finite answer:
depth below ``f`` (including ``z <= 0`` and ``-Inf``) counts as ``z = f`` (there
``c = -A``, the whole aperture); NaN depth counts as background (``+Inf``); focus below
``1.001 f`` counts as ``1.001 f``; focus ``+Inf`` is allowed in the functions (``1/zf = 0``).
Blender's 1e10 background gives the far asymptote ``A f / (zf - f)``. Orthographic
cameras have no depth blur (``c = 0``).

The blur RADIUS of a pixel, in pixels, is ``r = min(|c_px| / 2, max_blur * W)`` where
``W`` is the frame width in pixels and ``max_blur`` a fraction of it, like the radius
Blender's Defocus node calls Max Blur.

Fast path (Kawase's blend of blur images, generalised to as many levels as needed)
----------------------------------------------------------------------------------
Level ``i`` (``i = 1 .. n``) is the frame scaled to ``2**-i`` of its size on both axes
(``max(1, round(H / 2**i)) x max(1, round(W / 2**i))``; area average; node: Scale,
Relative, X = Y = ``2**-i``), blurred with two 4-tap jittered passes ``k = 0`` then
``k = 1`` (each pass: the mean of four bilinear taps at ``(+-(k + 0.5), +-(k + 0.5))``
texels of that buffer; node: four Translate nodes with bilinear interpolation, offsets
in buffer pixels, averaged). Each level is built from the previous level's scaled (not
blurred) buffer, so level ``i`` costs a quarter of level ``i - 1``.

Level ``i`` stands for a disc of radius ``R_i = 2 * sigma_i`` (a uniform disc of
radius R has standard deviation R/2 per axis) with
``sigma_i**2 = 4**i * (3 + 1/12 + 1/6) - 1/12`` pixels^2: 3 from the passes
(``kawase_variance((0, 1))``), 1/12 from the area average and 1/6 from the bilinear
magnification, both in buffer texels. ``R_1 = 7.19``, ``R_2 = 14.4``, ``R_3 = 28.8`` px,
doubling: fixed in pixels, so a frame twice as wide, whose CoC is twice as many pixels,
simply uses one more level. The levels built are ``1 .. n`` with ``n`` the smallest
level whose ``R_n`` reaches the largest ``r`` in the image (at least 1, only when the
largest ``r`` is above zero): only what the image needs is built.

Per pixel, with ``R_0 = 0`` standing for the sharp frame, the weights are the piecewise
linear "hat" functions of ``r`` over the knots ``R_0, R_1, .., R_n`` (node: one Map Range
per knot interval, clamped): for ``R_j <= r <= R_(j+1)``, level ``j`` gets
``(R_(j+1) - r) / (R_(j+1) - R_j)`` and level ``j + 1`` the rest. The blend is evaluated
coarse to fine (node: a chain of Mix nodes): ``B_n = L_n``,
``B_j = mix(L_j, up(B_(j+1)), t_j)`` with ``t_j = clamp((r_j - R_j) / (R_(j+1) - R_j), 0, 1)``,
where ``r_j`` is the radius map area-scaled to level ``j`` and ``up`` a bilinear scale to
the next finer size; at full size ``B_0 = mix(sharp, up(B_1), clamp(r / R_1, 0, 1))``.
Finally ``out = mix(B_0, sharp, SHARP_FLOOR)``: the talk keeps a little of the sharp frame
at every blur amount because a 100% weight on a low-resolution image aliases.

Near blur (beyond the talk; ``near_blur`` = 0 adds nothing): the near mask
``m = clamp(r_near / R_1, 0, 1)`` (``r_near`` the radius of pixels in front of the focus
plane, 0 elsewhere) and the frame premultiplied by it are scaled and blurred like level
``k``, the level whose radius reaches the largest near radius; where the blurred mask
``M`` exceeds ``m`` the foreground is spread over what lies behind it:
``out = mix(out, blur(frame * m) / M, near_blur * clamp(2 (M - m), 0, 1))``.

Debug view (the talk's tint): ``u = r / (max_blur * W)`` in [0, 1];
``out = mix(out, tint, 0.5 u)``, tint purple ``(1, 0, 1)`` in front of the focus plane,
green ``(0, 1, 0)`` behind it.

Depth-to-blur tables (the talk's 256-entry lookup)
--------------------------------------------------
:func:`blur_table` builds the talk's 256-entry table over ``[near, far]`` in either
parameterisation, and :func:`table_error` measures it against :func:`coc_px`. ``"z"``:
entries spaced evenly in the z-buffer value (affine in ``1/z``), holding the exact CoC;
looked up with linear interpolation it is exact except in the entry that holds the focus
kink. ``"w"``: entries spaced evenly in view depth ``w``, holding a blur that is linear in
``w`` (the slope of the exact CoC at the focus plane): the talk's own mistake, which blurs
the far background too much (at depth ``w`` by a factor ``w / zf``).

Exact reference
---------------
:func:`reference`: per-pixel scatter, written as a gather over disc offsets: pixel ``p``
receives sample ``q`` when ``|p - q| <= r_q`` (q's disc covers p) and ``q`` is not hidden
behind ``p`` (``z_q <= z_p`` or ``r_q`` at least the distance), weight ``1 / (pi r_q^2)``,
normalised by the total weight. Slow (one array pass per offset), obviously right.
"""

import math

import numpy as np

from .params import Effect, Param

#: Weight the sharp frame always keeps (talk: a 100% weight on a blur image aliases).
SHARP_FLOOR = 1.0 / 32.0

#: Kawase passes of every blur level.
LEVEL_PASSES = (0, 1)

#: Focus distances below this many focal lengths are clamped (a lens cannot focus there).
MIN_FOCUS_FACTOR = 1.001

SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")

PARAMS = (
    Param("focal_length", "float", 50.0, 1.0, 5000.0, "mm",
          "Lens focal length (the camera's Focal Length)"),
    Param("sensor_width", "float", 36.0, 1.0, 500.0, "mm",
          "Sensor size along the fitted axis (the camera's Sensor Width)"),
    Param("f_stop", "float", 2.8, 0.1, 1000.0, "",
          "Aperture f-number: smaller is more blur (the camera's F-Stop)", label="F-Stop"),
    Param("focus_distance", "float", 10.0, 0.0, 1e10, "m",
          "Distance of the plane in focus from the camera"),
    Param("max_blur", "float", 0.01, 0.0, 0.25, "fraction of frame width",
          "Largest blur radius; 0 turns the effect off"),
    Param("near_blur", "float", 0.0, 0.0, 1.0, "",
          "Spread foreground blur over the sharp background behind it (beyond the talk)"),
    Param("debug_view", "bool", False, doc="Tint near blur purple and far blur green"),
)

EFFECT = Effect(
    name="dof",
    label="Depth of Field",
    params=PARAMS,
    passes=("depth",),
    strength="max_blur",
    doc="Thin-lens depth of field from the Z pass, blended from Kawase blur levels",
)


def level_radius(i):
    """Disc radius in pixels that blur level ``i`` (0 = the sharp frame) stands for."""
    if i == 0:
        return 0.0
    return 2.0 * math.sqrt(4.0**i * (3.0 + 1.0 / 12.0 + 1.0 / 6.0) - 1.0 / 12.0)
