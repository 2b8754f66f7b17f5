"""HDR-alpha glare: bright pass, circular glow, star streaks, composite and
afterimages (talk: "グレア", "ポストプロセスによる生成", "グレア形状の生成").

The talk's recipe: (1) extract brightness from the frame as RGB times the alpha
weight, (2) shape it with repeated multi-tap passes in a small buffer (about
200x150 of 640x480, since at least ten full-buffer passes are needed), (3) add the
result to the frame; the extracted brightness also feeds afterimages.

Conventions
-----------
Images are ``(H, W, C)`` float32, C = 3 or 4, linear; row 0 is the bottom row
(Blender's pixel order), so angles are counter-clockwise on screen. The glare never
touches alpha (a 4-channel image keeps its alpha). ``H`` is the frame height in
pixels; every size that sets the look is a fraction of the frame, so 960x540 and
1920x1080 renders look the same.

Step by step (what the ``RTFX Glare`` node group rebuilds; one line per node group
part; ``lum`` is Rec. 709 luminance, 0.2126 R + 0.7152 G + 0.0722 B)
-------------------------------------------------------------------------------
1. Bright pass, full resolution (:func:`addon.core.hdr_alpha.bright_pass`)::

       A      = Glare Weight if connected, else max(1 - 1/max(lum(RGB), 1e-6), 0)
       b      = RGB * max(Alpha Scale * A + Alpha Bias, 0)
       bright = b * max(lum(b) - Threshold, 0) / max(lum(b), 1e-6)

2. Glare buffer: ``bright`` scaled down (area average; a Scale node, relative, by
   ``Buffer Size``) to ``h0 x w0 = round(H * Buffer Size) x round(W * Buffer Size)``
   texels. All later steps run at this size or smaller.

3. Glow (circular component), ``GLOW_LEVELS`` = 3 levels summed with weights
   ``GLOW_WEIGHTS`` = (0.5, 0.3, 0.2) (a heavy-tailed sum of Gaussians). Level r
   (r = 0, 1, 2) works on the glare buffer scaled down by a further 2^r per axis
   (``h_r = max(1, round(h0 / 2^r))``) and applies ``Glow Passes`` = N passes of the
   4-tap jittered filter, pass i using k = ``GLOW_SERIES[i]`` (0, 1, 2, 2, 3, 3, 4, 4;
   the classic 0, 1, 2, 2, 3 for N = 5). A pass averages four bilinear taps (Translate
   nodes with bilinear filtering, Mix Add, Multiply by 0.25) at offsets::

       (+-d, +-d) level-r texels,   d = (k + 0.5) * u

   ``u = Glow Size * h0 / sqrt(V(N))`` with ``V(N) = sum(k^2 + k + 1/2)`` over the N
   passes (V(5) = 28.5), so that each level is a near-Gaussian of standard deviation
   ``Glow Size * H * 2^r`` pixels: Glow Size is the radius (sigma) of the smallest
   glow as a fraction of the frame height. (The numpy path shrinks u slightly, by
   less than 1 % at the defaults, to pay for the blur of the resampling itself:
   :func:`glow_offsets`.) With u = 1 the taps sit exactly on texel corners, as in the
   talk. Each level is scaled back up (bilinear) to the glare buffer size, weighted
   and added.

4. Streaks (star component; none when ``Streaks`` = 0). D = ``Streaks`` directions
   at angles ``Streak Angle + j * 360 / D`` degrees (j = 0..D-1), each run on the
   glare buffer with ``STREAK_PASSES`` = N = 3 passes. Pass n (n = 1..N) adds four
   bilinear taps at ``-s * b * (cos t, sin t)`` texels, s = 0..3, b = 4^(n-1)
   (Translate nodes, bilinear), so light spreads along +direction. Tap s has the
   per-channel weight::

       a_c   = a ^ (1 + Color Shift * SHIFT_C)       SHIFT = (-0.5, 0, +0.5) for R, G, B
       w_s,c = a_c^(b*s) / sum_{s'=0..3} a_c^(b*s')  normalised per pass and channel

   with a = ``Streak Length`` (attenuation per glare-buffer texel, 0..1). The N passes
   compose to exactly ``a_c^x / sum_{x'<4^N} a_c^x'`` for x = 0 .. 4^N - 1 texels (the
   base-4 digits of x pick one tap per pass). Color Shift > 0 makes red streaks longer
   and blue ones shorter: the spectral spread of diffraction. The star is the mean of
   the D streaks.

5. Glare = glow + star (each integrates to the bright pass's total, per channel),
   scaled up once (bilinear) to the frame size: the ``Glare`` output.

6. Composite: ``image + Strength * glare`` on RGB; alpha passes through.

Afterimage (render-pass operator only: the compositor has no memory between
frames): with ``afterimage`` = d > 0, the glare buffer used in steps 3-4 is
``B_t = bright_t + d * B_{t-1}`` (an :class:`Afterimage` object carries B across
frames), i.e. the bright pass of earlier frames, decayed by d per frame.

Two settings are not node sockets: ``weight_source`` (the node group uses its Glare
Weight input when it is connected) and ``afterimage`` (see above).

Exact references (slow, obviously right): :func:`glow_reference` convolves the
full-resolution bright pass with the ideal kernel (the sum of Gaussians of sigma
``Glow Size * H * 2^r``) by FFT; :func:`streak_reference` convolves it with the
ideal line kernel ``a_c^(t / T)`` (T = H / h0 pixels per buffer texel).
"""

import numpy as np  # noqa: F401  (the implementation follows)

from .params import Effect, Param

#: Pass series of the 4-tap glow: the first ``glow_passes`` entries are used
#: (the talk's classic 0, 1, 2, 2, 3 for 5 passes).
GLOW_SERIES = (0, 1, 2, 2, 3, 3, 4, 4)

#: Glow levels: each level doubles the glow radius; weights sum to 1.
GLOW_LEVELS = 3
GLOW_WEIGHTS = (0.5, 0.3, 0.2)

#: Streak passes per direction: 4^3 = 64 glare-buffer texels of streak.
STREAK_PASSES = 3

#: Per-channel exponent shift of the streak attenuation for R, G, B.
STREAK_SHIFT = (-0.5, 0.0, 0.5)

PARAMS = (
    Param(
        "weight_source", "enum", "image",
        choices=("image", "aov", "alpha"),
        doc="Where the glare weight comes from: the image's own HDR excess, the "
        "rtfx_luminance AOV pass, or the image alpha (luminance-in-alpha encoded inputs)",
    ),
    Param(
        "alpha_scale", "float", 1.0, 0.0, 1000.0, unit="times the weight",
        doc="Multiplier on the glare weight A in RGB * (Alpha Scale * A + Alpha Bias)",
    ),
    Param(
        "alpha_bias", "float", 0.0, -1000.0, 1000.0, unit="weight",
        doc="Added to the scaled glare weight (the talk: a bias on alpha can help)",
    ),
    Param(
        "threshold", "float", 0.0, 0.0, 65504.0, unit="scene-linear luminance",
        doc="Luminance subtracted softly from the weighted colour before it glows",
    ),
    Param(
        "strength", "float", 0.5, 0.0, 100.0, unit="times the glare",
        doc="How much glare is added: image + Strength * glare",
    ),
    Param(
        "glow_size", "float", 0.02, 0.0, 0.25, unit="fraction of frame height",
        doc="Radius (sigma) of the smallest glow level; the others are 2x and 4x",
    ),
    Param(
        "glow_passes", "int", 5, 1, len(GLOW_SERIES), unit="passes",
        doc="Passes of the 4-tap jittered filter per glow level (5: the classic 0,1,2,2,3)",
    ),
    Param(
        "streaks", "int", 4, 0, 8, unit="directions", choices=(0, 2, 4, 6, 8),
        doc="Number of star streak directions (0: no streaks)",
    ),
    Param(
        "streak_angle", "float", 0.0, -360.0, 360.0, unit="degrees",
        doc="Angle of the first streak, counter-clockwise from the +x axis",
    ),
    Param(
        "streak_length", "float", 0.92, 0.0, 1.0, unit="attenuation per buffer texel",
        doc="Streak attenuation a: each glare-buffer texel along a streak keeps a of "
        "the previous one's light",
    ),
    Param(
        "color_shift", "float", 0.3, 0.0, 1.0, unit="fraction",
        doc="Diffraction colours along the streaks: red reaches further, blue less",
    ),
    Param(
        "buffer_size", "float", 0.25, 0.01, 1.0, unit="fraction of frame",
        doc="Size of the glare buffer on each axis (the talk: about 200x150 of 640x480)",
    ),
    Param(
        "afterimage", "float", 0.0, 0.0, 0.99, unit="fraction per frame",
        doc="Render-pass operator only: fraction of earlier frames' bright pass kept "
        "per frame (0: no afterimage)",
    ),
)

EFFECT = Effect(
    name="glare",
    label="Glare",
    params=PARAMS,
    optional_passes={"glare_weight": ("weight_source", "aov")},
    strength="strength",
    doc="Kawase's HDR-alpha glare: glow and star streaks from a small buffer",
)
