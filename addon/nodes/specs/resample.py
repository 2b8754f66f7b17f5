"""Exact resampling at any size for the compositor specs: the numpy core's area
average (:func:`addon.core.image.area_taps`) and bilinear upsample
(:func:`addon.core.image.bilinear_taps`) as nodes, whatever the sizes' parity and
ratio, and Python's rounding of sizes.

Why not Scale alone: Blender realises a scaled image on a grid whose sides keep
the parity of the source (checked on 4.5, 5.0 and 5.3), so an even side scaled to
an odd one lands half a texel off, and a bilinear scale is an area average only at
exactly half the size. Here every resampled texel is gathered instead: a grid of
the wanted size is cut from a large enough image (Crop), each texel's own index
comes from Image Coordinates, and Map UV with nearest interpolation reads the
source texels it needs at their centres, weighted as the core weighs them. Only a
magnification onto an existing grid (the frame) uses a Scale, with the half-texel
shift that puts an image of the other parity on that grid's texels (also checked
on the three versions).
"""

from ..graph import SCALE_ABSOLUTE, Graph, socket
from . import common


def round_half_even(g: Graph, x):
    """Python's ``round(x)`` for x >= 0: halves go to the even neighbour (Blender's
    Round goes half away from zero)."""
    t = g.add(x, 0.5)
    r = g.math("FLOOR", t)
    tie = g.math("COMPARE", t, r, 0.0)  # x + 1/2 is whole
    return g.sub(r, g.mul(tie, g.math("MODULO", r, 2.0)))


def rounded_size(g: Graph, x):
    """``max(1, round(x))`` as the core sizes its buffers."""
    return g.max(1.0, round_half_even(g, x))


def grid(g: Graph, image, size):
    """A ``size`` = (width, height) cut of ``image``, which must be at least that
    large: only its grid is used (its texels are overwritten by :func:`pick`)."""
    w, h = (int(s) if isinstance(s, (int, float)) else s for s in size)  # whole sockets
    key = g.node("CompositorNodeCrop", {"Image": image, "X": 0, "Y": 0, "Width": w,
                                        "Height": h, "Alpha Crop": False})
    return f"{key}.Image"


def texel_index(g: Graph, image):
    """``(column, row)``: each texel's own whole index (0 at the left, bottom)."""
    key = g.node("CompositorNodeImageCoordinates", {"Image": image})
    x, y = g.separate(g.vmath("ADD", f"{key}.Pixel", (0.0, 0.0, 0.0)))[:2]
    return x, y


def pick(g: Graph, image, size, column, row):
    """``image`` (``size`` = (width, height) texels) read at the whole texel
    ``(column, row)`` (per-texel values, inside the image), nearest: exact. The
    result has the grid of ``column`` and ``row``."""
    u = g.div(g.add(column, 0.5), size[0])
    v = g.div(g.add(row, 0.5), size[1])
    key = g.node("CompositorNodeMapUV", {"Image": image, "UV": g.combine(u, v, 1.0, 1.0)},
                 options={"map_uv_filter": "NEAREST"})
    return f"{key}.Image"


def _area_axis(g, n_in, n_out, index, taps, read):
    # Output texel i averages [lo, hi) = [i, i + 1) * n_in / n_out of the input
    # axis: texels start + k, each weighted by its overlap (area_taps). Whole
    # numbers times n_in are exact, so floor(lo) is the core's start texel. The
    # first texel overlaps min(hi, start + 1) - lo, texel start + k (k >= 1)
    # clamp(hi - start - k, 0, 1); all of it is divided by the ratio at the end.
    lo = g.div(g.mul(index, n_in), n_out)
    hi = g.div(g.mul(g.add(index, 1.0), n_in), n_out)
    last = g.sub(n_in, 1.0)
    start = g.min(g.math("FLOOR", lo), last)
    reach = g.sub(hi, start)
    total = common.scale_colour(g, read(start), g.sub(g.min(reach, 1.0), g.sub(lo, start)))
    for k in range(1, taps):
        weight = g.math("SUBTRACT", reach, float(k), clamp=True)
        term = common.scale_colour(g, read(g.min(g.add(start, float(k)), last)), weight)
        total = g.vmath("ADD", total, term)
    return common.scale_colour(g, total, g.div(n_out, n_in))


def _bilinear_axis(g, n_in, n_out, index, read):
    # Output centre i maps to input position (i + 1/2) n_in / n_out - 1/2, clamped
    # to the edge texels: texels i0 and min(i0 + 1, last), the second weighted frac.
    last = g.sub(n_in, 1.0)
    pos = g.sub(g.div(g.mul(g.add(index, 0.5), n_in), n_out), 0.5)
    pos = g.min(last, g.max(0.0, pos))
    i0 = g.math("FLOOR", pos)
    a = read(i0)
    b = read(g.min(g.add(i0, 1.0), last))
    key = g.node("ShaderNodeVectorMath",
                 {"#0": g.vmath("SUBTRACT", b, a), "#1": g.sub(pos, i0), "#2": a},
                 props={"operation": "MULTIPLY_ADD"})
    return f"{key}.Vector"


_SIZES = {"Width In": "input width, texels", "Height In": "input height, texels",
          "Width Out": "output width, texels", "Height Out": "output height, texels"}


def _axis_spec(kind, axis, taps=0):
    """Nested group: one axis of an area average (``kind`` "area", ``taps`` texels
    per output texel) or of a bilinear upsample ("bilinear", onto the grid of its
    Grid input), along columns (``axis`` "X") or rows ("Y"). Repeated parts are
    groups of their own: a node costs build time in proportion to its tree's size."""
    g = Graph()
    w_in, h_in, w_out, h_out = (f"in.{n}" for n in _SIZES)
    source = "in.Image" if kind == "area" else "in.Grid"
    if axis == "X":
        out_grid = grid(g, source, (w_out, h_in))
        n_in, n_out = w_in, w_out
    else:
        out_grid = grid(g, source, (w_in, h_out))
        n_in, n_out = h_in, h_out
    col, row = texel_index(g, out_grid)
    if axis == "X":
        index = col

        def read(c):
            return pick(g, "in.Image", (w_in, h_in), c, row)
    else:
        index = row

        def read(r):
            return pick(g, "in.Image", (w_in, h_in), col, r)
    if kind == "area":
        out = _area_axis(g, n_in, n_out, index, taps, read)
    else:
        out = _bilinear_axis(g, n_in, n_out, index, read)
    g.link(out, "out.Image")
    inputs = [socket("Image", "RGBA")]
    if kind == "bilinear":
        inputs.append(socket("Grid", "RGBA", doc="An image of the output size"))
    inputs += [socket(n, default=1.0, doc=d) for n, d in _SIZES.items()]
    name = f".RTFX Area {axis} {taps}" if kind == "area" else f".RTFX Bilinear {axis}"
    return g.spec(name, version=1, inputs=inputs, outputs=[socket("Image", "RGBA")])


def _sizes(size_in, size_out):
    return dict(zip(_SIZES, (*size_in, *size_out), strict=True))


def area(g: Graph, image, size_in, size_out, taps):
    """The core's area average of ``image`` (``size_in`` = (width, height)) to
    ``size_out`` (each side at most the input's), rows then columns, reading
    ``taps`` texels per output texel and axis (enough for a ratio up to
    ``taps - 1``; the texels beyond the overlap weigh 0). RGB; the result has a
    grid of its own, of ``size_out``."""
    wide = g.group(_axis_spec("area", "X", taps),
                   {"Image": image, **_sizes(size_in, (size_out[0], size_in[1]))})
    down = g.group(_axis_spec("area", "Y", taps),
                   {"Image": f"{wide}.Image", **_sizes((size_out[0], size_in[1]), size_out)})
    return f"{down}.Image"


def bilinear(g: Graph, image, size_in, onto_grid, size_out):
    """The core's bilinear upsample of ``image`` (``size_in``) onto ``onto_grid``
    (``size_out``, each side at least the input's), columns then rows, clamp to
    edge. RGB."""
    wide = g.group(_axis_spec("bilinear", "X"),
                   {"Image": image, "Grid": onto_grid,
                    **_sizes(size_in, (size_out[0], size_in[1]))})
    tall = g.group(_axis_spec("bilinear", "Y"),
                   {"Image": f"{wide}.Image", "Grid": onto_grid,
                    **_sizes((size_out[0], size_in[1]), size_out)})
    return f"{tall}.Image"


def magnify_onto(g: Graph, frame, image, size_in, size_out):
    """``image`` (``size_in``) bilinearly magnified onto ``frame``'s grid
    (``size_out``) by a Scale: Blender puts a scaled image whose side differs in
    parity from the target's half a texel off, which a shift of half an input texel
    along that side undoes. Clamp to edge. RGB (``0 * frame + image``)."""
    shift = [g.mul(0.5, g.math("MODULO", g.add(a, b), 2.0)) for a, b in zip(size_in, size_out,
                                                                          strict=True)]
    moved = g.translate(image, shift[0], shift[1])
    key = g.node("CompositorNodeScale", {"Image": moved, "X": size_out[0], "Y": size_out[1]},
                 options=SCALE_ABSOLUTE)
    return common.onto(g, frame, f"{key}.Image")
