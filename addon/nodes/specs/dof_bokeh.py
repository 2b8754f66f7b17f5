"""RTFX Z Defocus, bokeh quality: the layers of :mod:`addon.core.dof_bokeh` as nodes.

Built with ``api.ensure_node_group("RTFX Z Defocus", quality="bokeh", ...)``. The
structure (the variant): the largest radius built (``blur_px``, from Max Blur and the
render width), which sets the bins (the core's :func:`~addon.core.dof_bokeh.bin_radii`)
and the octave each is blurred at; the near field's occlusion input (``near``); and
the aperture's anamorphic ratio (``ratio``), blade count and rotation (``blades``,
``rotation`` in degrees; 0 blades is a circle). Each bin is halved to its octave and
blurred by the Blur node's circular filter (:func:`disc_size`), or for a polygon by
Bokeh Blur with a Bokeh Image (:func:`bokeh_image_angle`, :func:`polygon_radii`; 5.x
only). The steps, and where the group differs from the core (no highlight sprites,
hard-edged discs, polygons on 5.x only and not anamorphic, even octave sizes):
``docs/effects/dof.md``, "In Blender".
"""

import functools
import math

import numpy as np

from ...core import dof_bokeh as bokeh
from ...core.dof import EFFECT
from ..graph import Graph, fed_by_passes, socket
from . import common
from . import dof as fast

VERSION = 2
#: Bins are blurred at the coarsest octave where their radius is this many texels.
LAYER_TEXELS = bokeh.LAYER_TEXELS


def variant(*, max_blur, near_blur=0.0, width=fast.DEFAULT_WIDTH, aperture_blades=0,
            aperture_rotation=0.0, aperture_ratio=1.0):
    """The bokeh group's structure; raises ValueError for an aperture it cannot draw
    (a polygon on Blender 4.5, or a polygon with an anamorphic ratio)."""
    blades, _, ratio = bokeh.check_aperture(aperture_blades, math.radians(aperture_rotation),
                                            aperture_ratio)
    if blades and ratio != 1.0:
        raise ValueError(
            f"RTFX Z Defocus: aperture_blades={aperture_blades} with "
            f"aperture_ratio={aperture_ratio}: the bokeh node group draws polygons "
            "(Bokeh Blur) or ellipses (Blur), not both (use ratio 1 or blades 0, or the "
            "numpy core)")
    if blades:
        from ... import compat

        if not compat.HAS_USABLE_BOKEH_BLUR:
            raise ValueError(
                f"RTFX Z Defocus: aperture_blades={aperture_blades} needs Blender's Bokeh "
                "Blur node, which on this Blender costs seconds per layer (more than "
                "Defocus); the bokeh node group draws round or anamorphic bokeh here (use "
                "blades 0, or the numpy core: quality bokeh in the chain)")
    return {"quality": "bokeh", "blur_px": max(1, math.ceil(max_blur * width - 1e-9)),
            "near": bool(near_blur), "width": int(width), "ratio": float(ratio),
            "blades": blades, "rotation": float(aperture_rotation) if blades else 0.0}


def bokeh_image_angle(blades, rotation_deg):
    """The Bokeh Image node's Angle (radians) for Cycles' polygon of ``blades`` sides
    rotated ``rotation_deg``: Cycles puts vertices at rotation + (2k + 1) 180 / blades
    degrees, the Bokeh Image at 90 - Angle + 360 k / blades (measured, the same on
    4.5 and 5.x)."""
    step = 360.0 / blades
    return math.radians((90.0 - rotation_deg - 180.0 / blades) % step)


def octaves(blur_px):
    """The coarsest octave a bin of radius up to ``blur_px`` is blurred at."""
    return bokeh._octave(float(blur_px), LAYER_TEXELS)


def bin_octave(radius, levels):
    return min(bokeh._octave(abs(float(radius)), LAYER_TEXELS), levels)


def _disc_variance(size):
    """Per-axis variance (texels^2) of the Blur node's flat circular kernel of ``size``:
    the texels with ``x**2 + y**2 <= size**2``."""
    k = int(math.floor(size))
    x = np.arange(-k, k + 1, dtype=np.float64)
    inside = x[None, :] ** 2 + x[:, None] ** 2 <= size * size
    return float((inside * x[None, :] ** 2).sum() / inside.sum())


@functools.lru_cache(maxsize=1024)
def disc_size(rho, blades=0):
    """The Blur node disc size whose per-axis variance is nearest that of the core's
    anti-aliased aperture kernel of radius ``rho`` texels (with ``blades``, the
    polygon inscribed in that circle). Sizes are ``sqrt(n + 1/2)`` for the squared
    distances ``n = x**2 + y**2`` that texels have: halfway to the next texels, so
    that float rounding cannot add or drop a ring; or the whole number ``k`` where
    ``n = k**2`` (:func:`_texel_size`). (A mix of the two sizes around it, matching
    the variance exactly, scored the same against the truth renders at twice the
    cost.)"""
    kern = bokeh.aperture_kernel(round(float(rho), 3), int(blades))
    k = kern.shape[0] // 2
    x = np.arange(-k, k + 1, dtype=np.float64)
    want = float((kern * x[None, :] ** 2).sum())
    reach = k + 2
    squares = sorted({i * i + j * j for i in range(reach + 1) for j in range(reach + 1)})
    sizes = [_texel_size(n) for n in squares if n <= reach * reach]
    return min(sizes, key=lambda size: abs(_disc_variance(size) - want))


def _texel_size(n):
    """The Blur node disc Size that takes the texels with ``x**2 + y**2 <= n``.
    The circular filter reads the whole square of half-width ``ceil(Size)``, so a
    disc of ``n = k**2`` costs a ring less at Size ``k`` than at ``sqrt(n + 1/2)``:
    ``k`` is used where the only texels at distance ``k`` lie on the axes, where
    ``x / k`` is exactly 1 (measured: the same texels on 4.5, 5.0 and 5.3)."""
    k = math.isqrt(n)
    on_circle = any(math.isqrt(n - i * i) ** 2 == n - i * i for i in range(1, k))
    return float(k) if k * k == n and k and not on_circle else math.sqrt(n + 0.5)


def _ellipse_variances(sx, sy):
    """Per-axis variances (texels^2) of the Blur node's flat elliptic kernel of Size
    ``(sx, sy)``: the texels with ``(x / sx)**2 + (y / sy)**2 <= 1``."""
    x = np.arange(-int(sx), int(sx) + 1, dtype=np.float64)[None, :]
    y = np.arange(-int(sy), int(sy) + 1, dtype=np.float64)[:, None]
    inside = (x / sx) ** 2 + (y / sy) ** 2 <= 1.0
    n = inside.sum()
    return float((inside * x * x).sum() / n), float((inside * y * y).sum() / n)


@functools.lru_cache(maxsize=1024)
def ellipse_size(rho, ratio):
    """The Blur node Size ``(x, y)`` for the aperture of radius ``rho`` texels squeezed
    in x by ``1 / ratio``: :func:`disc_size` for a circle; for an ellipse the sizes
    whose per-axis variances are nearest those of the core's anti-aliased kernel (on
    the texel lattice a narrow axis is only a few texels wide, so scaling one size
    would miss it)."""
    if ratio == 1.0:
        size = disc_size(rho)
        return size, size
    kern = bokeh.aperture_kernel(round(float(rho), 3), 0, 0.0, round(float(ratio), 4))
    k = kern.shape[0] // 2
    x = np.arange(-k, k + 1, dtype=np.float64)
    want = (float((kern * x[None, :] ** 2).sum()), float((kern * x[:, None] ** 2).sum()))

    def miss(size):
        got = _ellipse_variances(*size)
        return sum((g - w) ** 2 / max(w, 1e-3) ** 2 for g, w in zip(got, want, strict=True))

    tall = np.arange(max(0.5, rho - 1.0), rho + 1.05, 0.1)
    wide = np.arange(0.5, rho / ratio + 1.05, 0.05)
    return min(((float(sx), float(sy)) for sx in wide for sy in tall), key=miss)


def _max3(g, value):
    """3x3 maximum of a positive per-pixel value: nearest-neighbour moves by one
    texel, x then y (outside reads 0 on 4.5 and the border texel on 5.x: neither
    raises the maximum)."""
    for axis in ((1.0, 0.0), (0.0, 1.0)):
        img = g.combine(value, value, value, 1.0)
        out = value
        for sign in (1.0, -1.0):
            moved = g.translate(img, sign * axis[0], sign * axis[1], interpolation="NEAREST")
            out = g.max(out, g.separate(moved)[0])
        value = out
    return value


def _hat(g, signed, bins, i):
    """The core's hat weight of bin ``i`` (1 beyond the end bins)."""
    w = None
    if i > 0:
        lo, mid = bins[i - 1], bins[i]
        w = g.math("MULTIPLY_ADD", signed, 1.0 / (mid - lo), -lo / (mid - lo), clamp=True)
    if i + 1 < len(bins):
        mid, hi = bins[i], bins[i + 1]
        falling = g.math("MULTIPLY_ADD", signed, -1.0 / (hi - mid), hi / (hi - mid), clamp=True)
        w = falling if w is None else g.min(w, falling)
    return 1.0 if w is None else w


def _disc(g, image, rho, ratio, polygon=None, blades=0):
    """``image`` (RGBA) blurred by the aperture of ``rho`` texels: the Blur node's
    circular flat filter (:func:`ellipse_size`; x squeezed by 1 / ratio; with
    ``blades`` and no ``polygon``, the disc of the polygon's variance), or with
    ``polygon`` (a Bokeh Image output) the Bokeh Blur node drawing that polygon
    inscribed in the circle of ``rho`` texels."""
    if polygon is not None:
        return _polygon_blur(g, image, rho, polygon)
    size = ellipse_size(rho, ratio)
    if blades:  # a polygon too small to show its sides: the disc of its variance
        size = (disc_size(rho, blades),) * 2
    key = g.node("CompositorNodeBlur", {"Image": image, "Size": size},
                 options={"filter_type": "FLAT", "blur_disc": True})
    return f"{key}.Image"


#: Bins of a polygonal aperture smaller than this (px, in the frame: those blurred
#: at full size) are blurred by the disc of the polygon's variance: their sides lie
#: within about half a pixel of that disc's edge, and Bokeh Blur costs most at full
#: size (on the six-blade truth render the discs scored 0.26 dB higher and cut the
#: group's time by a third).
POLYGON_MIN_PX = 2.0 * LAYER_TEXELS


def polygon_of(polygons, s_b):
    """The Bokeh Image drawing bin ``s_b``'s aperture (the far or the near field's),
    or None where the bin is blurred by a disc (:data:`POLYGON_MIN_PX`)."""
    if abs(s_b) < POLYGON_MIN_PX:
        return None
    return polygons.get(1 if s_b > 0 else -1)


def polygon_radius(rho):
    """The circumradius (texels) Bokeh Blur draws for the polygon inscribed in the
    circle of ``rho`` texels: it truncates its Size to a whole number, so its
    polygons come a whole pixel apart; the one whose area is nearest. (Mixing the
    two around ``rho`` by area, one more Bokeh Blur per bin, scored lower on the
    six-blade truth render.)"""
    from ... import compat

    lo = math.floor(compat.bokeh_blur_size(rho))
    r_lo, r_hi = (rho - compat.bokeh_blur_size(rho) + lo + k for k in (0, 1))
    return r_lo if rho * rho - r_lo * r_lo <= r_hi * r_hi - rho * rho else r_hi


def _polygon_blur(g, image, rho, polygon):
    """``image`` (RGBA) blurred by the Bokeh Image ``polygon`` inscribed in the circle
    of ``rho`` texels (:func:`polygon_radius`), alpha included."""
    from ... import compat

    size = float(round(compat.bokeh_blur_size(polygon_radius(rho))))
    key = g.node("CompositorNodeBokehBlur", {"Image": image, "Bokeh": polygon, "Size": size})
    return f"{key}.Image"


def _edge_radius(g):
    """Signed radius (px) and its limit: the core's
    :func:`~addon.core.dof.bokeh_radius`. The radius of the 3x3 minimum depth (the 3x3
    maximum of 1 / z), so that the anti-aliased edge pixels of a small light blur with
    the light; but a pixel that its own depth blurs by at least
    :data:`~addon.core.dof_bokeh.SHARP_RADIUS` keeps its own radius where the minimum
    would make it sharp (beside an in-focus subject the blurred background does not
    become a sharp rim)."""
    lens = fast.lens_terms(g)
    own = fast.radius_of(g, lens)
    signed = fast.radius_of(g, lens, _max3(g, g.div(1.0, lens["z"])))
    sharp = bokeh.SHARP_RADIUS
    pulled = g.mul(g.math("LESS_THAN", g.math("ABSOLUTE", signed), sharp),
                   g.math("GREATER_THAN", g.math("ABSOLUTE", own), sharp - 1e-6))
    return g.math("MULTIPLY_ADD", pulled, g.sub(own, signed), signed), lens["limit"]


def border_pad(blur_px):
    """Pixels the frame is extended by on each side at least: the largest radius
    built plus one (as far as what the lens sees past the frame reaches in)."""
    return math.ceil(blur_px) + 1


def _canvas(g, image, pad, levels):
    """A grid at least ``pad`` pixels larger than ``image`` on every side, centred on
    it (its pixels are not used), and as much more, the same on both sides, as makes
    each size a multiple of ``2**(levels + 1)`` where the image's size is even: then
    every octave down to ``levels`` has even sizes and halves exactly (an odd size
    is rounded to even, a scale a little off 1/2).

    Blender realises a scaled image on the scaled size rounded up, and the scale
    factor (new size over old) is a float: asked for exactly 400 rows from 360 it
    made 401, half a texel off the frame's grid; a quarter texel less makes it the
    whole number."""
    step = float(1 << (levels + 1))
    size = []
    for axis in "XY":
        total = g.add(common.to_pixels(g, 1.0, image, axis), 2.0 * pad)
        extra = g.math("MODULO", g.sub(step, g.math("MODULO", total, step)), step)
        extra = g.mul(2.0, g.math("FLOOR", g.mul(extra, 0.5)))  # odd sizes stay centred
        size.append(g.sub(g.add(total, extra), 0.25))
    return common.resize(g, image, tuple(size))


def _extend(g, image, canvas):
    """``image`` on the grid of ``canvas``, its edge texels repeated outside it (the
    core's ``_extend_border``); RGB only."""
    return common.onto(g, canvas, g.translate(image, 0.0, 0.0, extension="EXTEND",
                                              interpolation="NEAREST"))


def _open_share(g, signed, bins, hats, ratio, polygons, blades):
    """The core's :func:`~addon.core.dof_bokeh._open_share` as nodes: per pixel the
    share of its own aperture disc (radius ``|s_p|``, the hat blend ``hats`` of the
    bins under :data:`~addon.core.dof_bokeh.OPEN_LIMIT` px) over pixels behind it by
    more than :data:`~addon.core.dof_bokeh.OPEN_JUMP` px; 1 where the bins are larger.
    Each bin's "behind" mask is blurred at full size by the receiver's aperture (the
    gather: the far field's kernel turned, as the core's; a polygon bin too small
    for Bokeh Blur takes the disc of its variance, :func:`polygon_of`); the masks of
    the bins ``+s`` and ``-s`` share one blur (red and green) where that kernel is
    its own turn by 180 degrees (a disc, an ellipse, an even polygon)."""
    small = [i for i, s_b in enumerate(bins) if abs(s_b) < bokeh.OPEN_LIMIT]
    shares = {}

    def behind(s_b):
        return g.math("GREATER_THAN", signed, s_b + bokeh.OPEN_JUMP)

    for i in small:
        s_b = bins[i]
        if i in shares:
            continue
        if s_b == 0.0:
            shares[i] = behind(0.0)
            continue
        polygon = polygon_of(polygons, -s_b)
        symmetric = polygon is None or blades % 2 == 0
        twin = bins.index(-s_b) if -s_b in bins and symmetric else None
        if twin is not None and twin in small:
            masks = g.combine(behind(s_b), behind(-s_b), 0.0, 1.0)
        else:
            m = behind(s_b)
            masks, twin = g.combine(m, m, m, 1.0), None
        blurred = g.separate(_disc(g, masks, abs(s_b), ratio, polygon, blades))
        shares[i] = blurred[0]
        if twin is not None:
            shares[twin] = blurred[1]
    share = 1.0
    for i in small:  # 1 + sum of hat_i (share_i - 1)
        share = g.math("MULTIPLY_ADD", hats[i], g.sub(shares[i], 1.0), share)
    return share


def _visible(g, s_b, inner, recv, near, open_share):
    """Share of bin ``s_b`` (px) a receiver of signed radius ``recv`` sees (the core's
    occlusion rule; ``inner`` the bin's neighbour toward the focus plane); a far bin
    is hidden from a receiver in front of it at least by ``1 - open_share``."""
    big = abs(s_b)
    r_p = g.math("ABSOLUTE", recv)
    hidden = g.math("MULTIPLY_ADD", r_p, -1.0 / big, (big + 0.5) / big, clamp=True)
    hidden = g.mul(hidden, hidden)
    if s_b > 0:
        hidden = g.max(hidden, g.sub(1.0, open_share))
    hidden = g.mul(hidden, g.math("LESS_THAN", r_p, inner))
    if s_b < 0:  # near bin: hidden where the receiver is at or behind it, by 1 - Near Blur
        hidden = g.mul(hidden, g.sub(1.0, g.math("LESS_THAN", recv, s_b)))
        if near:  # without the Near Blur input, Near Blur is 0
            hidden = g.mul(hidden, g.sub(1.0, g.param("near_blur")))
    else:  # far bin: hidden where the receiver is in front of it
        hidden = g.mul(hidden, g.math("LESS_THAN", recv, s_b))
    return g.sub(1.0, hidden)


#: Far layers blurred at this octave or coarser are weakened by the receivers'
#: visibility on the next finer grid (and added into that octave's sums): the blur
#: is smooth over its radius, but the visibility has the edges of the sharp things in
#: front (the open share is 0 on a sharp subject and 1 on the background behind it),
#: and at the layer's own octave a receiver texel straddling such an edge takes their
#: mean, which the way back spreads over 1.5 texels into the subject (the sky truth
#: scene: the far sky leaking into the first rows of the in-focus board; 39.27 dB
#: with the visibility at the layer's octave, 39.38 from octave 2, 39.45 from 1).
FINE_VISIBILITY_FROM = 1


def _doubled(g, grid, rgb, weight):
    """``(rgb, weight)`` bilinearly magnified onto the grid of ``grid`` (colour and
    weight each; the magnification drops alpha)."""
    up_w = g.separate(common.upscale_onto(g, grid, g.combine(weight, weight, weight, 1.0)))[0]
    return common.upscale_onto(g, grid, rgb), up_w


def spec(*, blur_px, near=False, width=fast.DEFAULT_WIDTH, ratio=1.0, blades=0, rotation=0.0):
    from ... import compat

    g = Graph(effect=EFFECT)
    polygons = {}
    if blades:  # the far field's polygon, and the near field's turned by 180 degrees
        for side, turn in ((1, 0.0), (-1, 180.0)):
            key = g.node("CompositorNodeBokehImage", {
                "Flaps": int(blades), "Angle": bokeh_image_angle(blades, rotation + turn)})
            polygons[side] = f"{key}.Image"
    alpha = g.sanitize(g.separate(g.param("image"))[3])
    sharp = g.vsanitize(g.param("image"))
    signed, limit = _edge_radius(g)
    bins = [float(b) for b in bokeh.bin_radii(float(blur_px))]
    levels = octaves(blur_px)
    frame, frame_signed = sharp, signed
    if compat.HAS_EXTEND:  # the lens sees past the frame: its edge pixels, not nothing
        canvas = _canvas(g, sharp, border_pad(blur_px), levels)
        sharp = _extend(g, sharp, canvas)
        signed = g.separate(_extend(g, g.combine(signed, signed, signed, 1.0), canvas))[0]
    hats = [_hat(g, signed, bins, i) for i in range(len(bins))]
    opens = _open_share(g, signed, bins, hats, ratio, polygons, blades)
    # The receivers' radius (red) and open share (green), area-scaled per octave.
    radius_pyramid = [g.combine(signed, opens, opens, 1.0)]
    for _ in range(levels):
        radius_pyramid.append(common.halve(g, radius_pyramid[-1], 1))
    acc = [None] * (levels + 1)
    for i, s_b in enumerate(bins):
        o = bin_octave(s_b, levels)
        w = hats[i]
        pair = g.set_alpha(common.scale_colour(g, sharp, g.combine(w, w, w, 1.0)), w)
        low = common.halve(g, pair, o)
        rgb, weight = low, g.separate(low)[3]
        if s_b != 0.0:
            # The disc less what the halvings and the bilinear way back blur by
            # themselves, each axis on its own (the core's octave_kernel).
            rho, (_, _, ratio_o) = bokeh.octave_kernel(abs(s_b), o, (blades, 0.0, ratio))
            rgb = _disc(g, low, rho, ratio_o, polygon_of(polygons, s_b), blades)
            weight = g.separate(rgb)[3]
            inner = abs(bins[i - 1 if s_b > 0 else i + 1])
            if s_b > 0 and o >= FINE_VISIBILITY_FROM:
                o = o - 1  # weakened on the next finer grid (FINE_VISIBILITY_FROM)
                rgb, weight = _doubled(g, radius_pyramid[o], rgb, weight)
            recv, open_o = g.separate(radius_pyramid[o])[:2] if o else (signed, opens)
            vis = _visible(g, s_b, inner, recv, near, open_o)
            rgb = common.scale_colour(g, rgb, g.combine(vis, vis, vis, 1.0))
            weight = g.mul(weight, vis)
        if acc[o] is None:
            acc[o] = (rgb, weight)
        else:
            acc[o] = (g.vmath("ADD", acc[o][0], rgb), g.add(acc[o][1], weight))
    top = max(o for o in range(levels + 1) if acc[o] is not None)
    rgb, weight = acc[top]
    for o in range(top, 0, -1):
        up_rgb, up_w = _doubled(g, radius_pyramid[o - 1], rgb, weight)
        if acc[o - 1] is None:
            rgb, weight = up_rgb, up_w
        else:
            rgb, weight = g.vmath("ADD", acc[o - 1][0], up_rgb), g.add(acc[o - 1][1], up_w)
    inv = g.div(1.0, g.max(1e-12, weight))
    out = common.scale_colour(g, rgb, g.combine(inv, inv, inv, 1.0))
    if frame is not sharp:  # back onto the frame's own grid
        out = common.onto(g, frame, out)
    out = g.set_alpha(out, alpha)
    g.link(fast.debug_tint(g, out, g.math("ABSOLUTE", frame_signed), frame_signed, limit),
           "out.Image")
    return g.spec(
        fast.NAME, version=VERSION,
        inputs=fast.group_inputs(near, fast.max_blur_socket(float(blur_px), width)),
        outputs=[socket("Image", "RGBA", doc="The image with bokeh depth of field")],
        meta={"passes": fed_by_passes(EFFECT),
              "variant": {"quality": "bokeh", "blur_px": blur_px, "near": near,
                          "width": width, "ratio": ratio, "blades": blades,
                          "rotation": rotation}},
    )
