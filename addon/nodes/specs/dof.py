"""RTFX Z Defocus: the fast path of :mod:`addon.core.dof` as nodes.

Structure that depends on settings (the variant): ``levels``, the number of blur
levels built (the core's :func:`levels_needed` of the largest blur radius in pixels,
which depends on the render width: :func:`variant` takes it), and ``near`` (whether
the near-field spread is built at all). The camera inputs are plain sockets (an
operator fills them from the scene camera and can drive them). How the group's
octaves differ from the core's at odd sizes: ``docs/effects/dof.md``, "In Blender".
"""

import math

from ...core import dof as core
from ..graph import Graph, fed_by_passes, interface, param_socket, socket
from . import common

NAME = core.EFFECT.group
VERSION = 14
#: Render width assumed when no width is given to :func:`variant`.
DEFAULT_WIDTH = 1920


def variant(*, width=DEFAULT_WIDTH, levels=None, **settings):
    """The fast quality's structure for these settings (Max Blur and Near Blur, the
    table's defaults where not given) at a render ``width``: its blur levels, or
    ``levels`` as given (the bokeh quality's is
    :func:`addon.nodes.specs.dof_bokeh.variant`; :data:`SPECS` picks by quality). The
    aperture shape is ignored, as the core's fast path does."""
    mb, near = (core.EFFECT.param(k).default if settings.get(k) is None else settings[k]
                for k in ("max_blur", "near_blur"))
    if levels is None:
        levels = core.levels_needed(mb * width)
    return {"levels": max(1, int(levels)), "near": bool(near), "width": int(width)}


def max_blur_built(levels, width):
    """The largest Max Blur (fraction of the frame width) the group built with
    ``levels`` blur levels renders fully at ``width`` pixels: level n's radius R_n
    over the width, and never beyond the parameter's own range. Larger radii would
    stay at R_n, so the group's socket stops there."""
    return built_limit(core.level_radius(levels), width)


def built_limit(radius_px, width):
    """Max Blur (fraction of ``width``) of a built largest radius ``radius_px``, within
    the parameter's range (rounded down to 1e-5)."""
    top = core.EFFECT.param("max_blur").max
    return min(top, math.floor(radius_px / max(1, width) * 1e5) / 1e5)


def max_blur_socket(radius_px, width):
    """The Max Blur input of a group built for blur radii up to ``radius_px`` at
    ``width`` pixels: its range stops there, and its tooltip says so."""
    param = core.EFFECT.param("max_blur")
    limit = built_limit(radius_px, width)
    doc = param.describe(low=0.0, high=limit, extra=(
        f"built for {radius_px:.0f} px radius at {width} px wide; for more, rebuild the "
        "group with a larger Max Blur (Add Effect, or api.ensure_node_group)"))
    return param_socket(param, default=min(param.default, limit), low=0.0, high=limit, doc=doc)


def sensor_fit_code(fit):
    """The ``Sensor Fit`` input's value for a camera's sensor fit name ("AUTO",
    "HORIZONTAL", "VERTICAL", any case)."""
    if str(fit).upper() not in core.SENSOR_FITS:
        raise ValueError(f"sensor_fit: must be one of {', '.join(core.SENSOR_FITS)}, "
                         f"got {fit!r}")
    return core.SENSOR_FITS.index(str(fit).upper())


def _radius(g):
    """Signed blur radius in pixels (near negative), clamped to Max Blur * W, and that
    limit."""
    lens = lens_terms(g)
    return radius_of(g, lens), lens["limit"]


def lens_terms(g):
    """The per-frame terms of the circle of confusion, as references: ``scale`` (the
    aperture times the focal length, in pixel units), ``inv_zf`` (1 / focus distance,
    mm^-1), ``z`` (the depth in mm, sanitised) and ``limit`` (Max Blur in px)."""
    f = g.max(1e-3, g.param("focal_length"))
    zf = g.max(g.mul(g.param("focus_distance"), 1000.0), g.mul(f, core.MIN_FOCUS_FACTOR))
    # Pixels along the fitted axis: the larger side (Auto), the width or the height.
    span = common.to_pixels(g, 1.0, g.param("image"), "Greater")
    for code, axis in ((1.0, "X"), (2.0, "Y")):
        pick = g.math("COMPARE", g.param("sensor_fit"), code, 0.5)
        span = g.math("MULTIPLY_ADD", pick,
                      g.sub(common.to_pixels(g, 1.0, g.param("image"), axis), span), span)
    ppm = g.div(span, g.max(1e-3, g.param("sensor_width")))
    aperture = g.div(f, g.max(1e-3, g.param("f_stop")))
    # NaN and +Inf depth are background; z <= f (z = 0, -Inf) counts as z = f.
    return {"scale": g.mul(g.mul(aperture, f), ppm), "inv_zf": g.div(1.0, zf),
            "z": g.max(f, g.min(1e20, g.mul(g.param("depth"), 1000.0))),
            "limit": g.mul(g.param("max_blur"), common.to_pixels(g, 1.0, g.param("image"), "X"))}


def radius_of(g, lens, inv_z=None):
    """Signed radius (px, clamped to the limit) of the inverse depth ``inv_z`` (mm^-1;
    default the depth's own) with the terms of :func:`lens_terms`."""
    scale = lens["scale"]
    if inv_z is None:
        c = g.sub(g.mul(scale, lens["inv_zf"]), g.div(scale, lens["z"]))
    else:
        c = g.mul(scale, g.sub(lens["inv_zf"], inv_z))
    c = g.mul(c, g.sub(1.0, g.param("ortho")))  # an orthographic camera: no depth blur
    limit = lens["limit"]
    return g.math("MINIMUM", limit, g.max(g.mul(limit, -1.0), g.mul(c, 0.5)))


def _passes(g, image, passes, *, alpha=False):
    """The core's passes on RGB (and alpha, with ``alpha``), from filters: exact,
    nothing resampled (:func:`common.whole_pass`)."""
    for k in passes:
        image = common.whole_pass(g, image, k, alpha=alpha)
    return image


def _up(g, image, grid):
    """``image`` bilinearly scaled onto the grid of ``grid``."""
    return common.upscale_onto(g, grid, image)


def _pyramid(g, image, octaves):
    out = [image]
    for _ in range(octaves):
        out.append(common.resize(g, out[-1], common.size_of(g, out[-1], 0.5, even=True)))
    return out


def _nearest_half(g, image, dx, dy):
    """``image`` moved by (dx, dy) pixels and halved with nearest-neighbour samples:
    texel i of the half takes texel 2i (offset 0) or 2i + 1 (offset -1) per axis
    (the same on 4.5 and 5.x). Not yet resampled: that happens on the grid it meets."""
    moved = g.translate(image, dx, dy, interpolation="NEAREST") if dx or dy else image
    w, h = common.size_of(g, image, 0.5, even=True)
    key = g.node("CompositorNodeScale", {"Image": moved, "X": w, "Y": h},
                 options={"scale_type": "ABSOLUTE", "interpolation": "NEAREST"})
    return f"{key}.Image"


def _min_pyramid(g, radius_img, octaves):
    """Radius maps scaled by the minimum of the 2x2 texels under each new texel:
    the four texels of each block are picked by four nearest-neighbour halvings
    (each resampled at the half size only) and combined with Minimum on the grid
    of the first."""
    out = [radius_img]
    for _ in range(octaves):
        x = out[-1]
        low = common.realize(g, _nearest_half(g, x, 0.0, 0.0))
        for dx, dy in ((-1.0, 0.0), (0.0, -1.0), (-1.0, -1.0)):
            low = g.vmath("MINIMUM", low, _nearest_half(g, x, dx, dy))
        out.append(low)
    return out


def _ramp(g, value, lo, hi):
    """clamp((value - lo) / (hi - lo), 0, 1)."""
    return g.math("MULTIPLY_ADD", value, 1.0 / (hi - lo), -lo / (hi - lo), clamp=True)


def _hat(g, r, j, n):
    """The core's hat_weight: rising over [R_(j-1), R_j], falling over [R_j, R_(j+1)]."""
    rising = _ramp(g, r, core.level_radius(j - 1), core.level_radius(j)) if j > 0 else None
    if j == n:
        return rising
    hi, mid = core.level_radius(j + 1), core.level_radius(j)
    falling = g.math("MULTIPLY_ADD", r, -1.0 / (hi - mid), hi / (hi - mid), clamp=True)
    return falling if rising is None else g.min(rising, falling)


def _weighted_sums(g, image, weight, passes):
    """Blurred ``image * weight`` and ``weight`` (each by ``passes``)."""
    colour = common.scale_colour(g, image, g.combine(weight, weight, weight, 1.0))
    return _passes(g, colour, passes), _passes(g, g.combine(weight, weight, weight, 1.0),
                                               passes)


def _packed(g, image, weight):
    """``(image.rgb * weight, weight)`` in one RGBA image: the weight rides in alpha
    and each pass blurs both."""
    colour = common.scale_colour(g, image, g.combine(weight, weight, weight, 1.0))
    return g.set_alpha(colour, weight)


def _levels(g, scaled, minima, n):
    """L_i = blur_i(octave * w_i) / blur_i(w_i), w_i from the minimum radius map (the
    weight in alpha); an odd level 2m + 1 continues level 2m's sums with its two
    extra passes; level 1 is a plain blur, as in the core."""
    sums, out = {}, {}
    for i in range(1, n + 1):
        octave, passes = core.level_spec(i)
        if i == 1:  # too small a blur to carry a halo
            out[i] = _passes(g, scaled[octave], passes)
            continue
        if i % 2 == 1:
            done = core.level_spec(i - 1)[1]
            sums[i] = _passes(g, sums[i - 1], passes[len(done):], alpha=True)
        else:
            m_o = g.separate(minima[octave])[0]
            lo, hi = core.level_radius(i - 1), core.level_radius(i)
            w = g.add(_ramp(g, m_o, lo, hi), core.LEAK)
            sums[i] = _passes(g, _packed(g, scaled[octave], w), passes, alpha=True)
        a = g.separate(sums[i])[3]
        out[i] = g.vmath("DIVIDE", sums[i], g.combine(a, a, a, 1.0))
    return out


def _near_layer(g, near_r, scaled, n):
    """Premultiplied near-field layer (colour, coverage) at full size: each pixel in
    front of the focus plane scatters with the blur levels of its own near radius."""
    top = core.level_spec(n)[0]
    radii = _pyramid(g, g.combine(near_r, near_r, near_r, 1.0), top)
    total = None
    for octave in range(top, 0, -1):
        if total is not None:
            total = tuple(_up(g, t, scaled[octave]) for t in total)
        r_o = g.separate(radii[octave])[0]
        for j in range(1, n + 1):
            if core.level_spec(j)[0] != octave:
                continue
            pair = _weighted_sums(g, scaled[octave], _hat(g, r_o, j, n), core.level_spec(j)[1])
            total = pair if total is None else tuple(
                g.vmath("ADD", a, b) for a, b in zip(total, pair, strict=True))
    return tuple(_up(g, t, scaled[0]) for t in total)


def spec(*, levels=3, near=False, width=DEFAULT_WIDTH):
    """The fast quality's group (the bokeh quality's is
    :func:`addon.nodes.specs.dof_bokeh.spec`)."""
    g = Graph(effect=core.EFFECT)
    alpha = g.sanitize(g.separate(g.param("image"))[3])
    sharp = g.set_alpha(g.vsanitize(g.param("image")), alpha)
    signed, limit = _radius(g)
    radius = g.math("ABSOLUTE", signed)
    top = core.level_spec(levels)[0]
    # The radius rides in the pyramid's alpha (the sharp frame keeps its own): one
    # resampling per octave gives both the octave's colour and its mean radius r_o.
    scaled = _pyramid(g, g.set_alpha(sharp, radius), top)
    minima = _min_pyramid(g, g.combine(radius, radius, radius, 1.0), top)
    lv = _levels(g, scaled, minima, levels)
    blend, octave = lv[levels], top
    for j in range(levels - 1, 0, -1):
        while octave > core.level_spec(j)[0]:
            octave -= 1
            blend = _up(g, blend, scaled[octave])
        lo, hi = core.level_radius(j), core.level_radius(j + 1)
        r_o = g.separate(scaled[octave])[3]
        blend = g.mix(lv[j], blend, _ramp(g, r_o, lo, hi))
    up = _up(g, blend, sharp)
    floor = core.SHARP_FLOOR
    t0 = g.math("MINIMUM", 1.0 - floor, g.mul(radius, (1.0 - floor) / core.level_radius(1)))
    out = g.mix(sharp, up, t0)
    if near:
        near_r = g.max(0.0, g.mul(signed, -1.0))
        colour, coverage = _near_layer(g, near_r, scaled, levels)
        cov = g.separate(coverage)[0]
        own = g.sub(1.0, _hat(g, near_r, 0, levels))
        excess = g.math("SUBTRACT", cov, own, clamp=True)
        inv = g.div(1.0, g.max(1e-6, cov))
        layer = common.scale_colour(g, colour, g.combine(inv, inv, inv, 1.0))
        out = g.mix(out, layer, g.mul(excess, g.param("near_blur")))
    g.link(debug_tint(g, out, radius, signed, limit), "out.Image")
    return g.spec(
        NAME, version=VERSION,
        inputs=group_inputs(near, max_blur_socket(core.level_radius(levels), width)),
        outputs=[socket("Image", "RGBA", doc="The image with depth of field")],
        meta={"passes": fed_by_passes(core.EFFECT),
              "variant": {"levels": levels, "near": near, "width": width}},
    )


def debug_tint(g, out, radius, signed, limit):
    """mix(out, tint, 0.5 * clamp(r / limit, 0, 1) * Debug View), the tint purple in
    front of the focus plane and green behind it, with the constant part folded into
    single values (the core's :func:`addon.core.dof.debug_tint`)."""
    half = g.mul(g.param("debug_view"), 0.5)
    fac = g.min(half, g.mul(radius, g.div(half, g.max(1e-6, limit))))
    is_near = g.math("LESS_THAN", signed, 0.0)
    tint = g.combine(is_near, g.sub(1.0, is_near), is_near, 1.0)
    return g.mix(out, tint, fac)


def group_inputs(near, max_blur_socket):
    """The group's inputs (its effect's socket rows: Near Blur only where the near
    field is built), with the Max Blur input of the radii built."""
    return interface(core.EFFECT, {"near": near}, max_blur=max_blur_socket)
