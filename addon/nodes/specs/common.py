"""Pieces shared by the compositor specs: sanitising, luminance, buffer
resampling and the 4-tap jittered pass, all as :class:`Graph` calls.

Buffers are kept at even sizes (:func:`size_of` ``even=True``): an odd-sized buffer
is resampled half a texel off the exact grid, a buffer one texel larger only scales
by 1/n. With even sizes everywhere the groups equal the numpy core to rounding.

How the Blender compositor resamples (checked on 4.5 and 5.x): Scale and Translate
only change an image's placement; the pixels are resampled when a node needs them
on another grid. A node such as Pixelate realises a scaled image at its new size
(bilinear point samples: a 0.5 scale is an exact 2x2 box average), and a pixel-wise
node (Mix) resamples its later inputs onto its first input's grid with their
interpolation. So a Kawase pass is four Translate nodes (bilinear) summed by Mix
nodes whose first input is the untranslated buffer, which keeps every pass on the
buffer's own texel grid exactly as the numpy core does.
"""

from ..graph import SCALE_ABSOLUTE, Graph, socket

LUMA = (0.2126, 0.7152, 0.0722)
EPS = 1e-6


def clean_rgb(g: Graph, image):
    """Separate and sanitise: NaN to 0, values clamped to +-65504. Returns r, g, b, a."""
    r, gr, b, a = g.separate(image)
    return g.sanitize(r), g.sanitize(gr), g.sanitize(b), a


def luminance(g: Graph, r, gr, b):
    return g.sum([g.mul(r, LUMA[0]), g.mul(gr, LUMA[1]), g.mul(b, LUMA[2])])


def realize(g: Graph, image):
    """Resample an image whose placement changed onto its own grid (Pixelate 1)."""
    key = g.node("CompositorNodePixelate", {"Color": image, "Size": 1})
    return f"{key}.Color"


def halve(g: Graph, image, times):
    """Shrink to half the size per axis ``times`` times, rounded to even sizes (see
    :func:`size_of`): an exact 2x2 box average where the size is a multiple of 4."""
    for _ in range(times):
        image = resize(g, image, size_of(g, image, 0.5, even=True))
    return image


def onto(g: Graph, grid, image):
    """``image`` resampled (bilinear) onto the grid of ``grid``, which must be
    finite (this computes 0 * grid + image). RGB only: alpha becomes 1. Vector Math
    costs about half a colour Mix at full resolution."""
    key = g.node("ShaderNodeVectorMath", {"#0": grid, "#1": (0.0, 0.0, 0.0), "#2": image},
                 props={"operation": "MULTIPLY_ADD"})
    return f"{key}.Vector"


def scale_colour(g: Graph, image, weight):
    """image * weight (a number, or a colour reference), RGB only."""
    w = (weight, weight, weight) if isinstance(weight, (int, float)) else weight
    return g.vmath("MULTIPLY", image, w)


def _kawase_spec():
    g = Graph()
    d, image = "in.Offset", "in.Image"
    neg = g.mul(d, -1.0)
    acc = None
    for x, y in ((d, d), (neg, d), (d, neg), (neg, neg)):
        tap = g.translate(image, x, y, extension="EXTEND")
        acc = onto(g, image, tap) if acc is None else g.vmath("ADD", acc, tap)
    g.link(scale_colour(g, acc, 0.25), "out.Image")
    return g.spec(
        KAWASE_PASS, version=2,
        inputs=[socket("Image", "RGBA"), socket("Offset", "VALUE", default=0.5, min=0.0,
                                                doc="Tap offset d in texels")],
        outputs=[socket("Image", "RGBA")],
    )


#: Nested groups are named with a leading dot, which keeps them out of the Add menu.
KAWASE_PASS = ".RTFX Kawase Pass"


def kawase_pass(g: Graph, image, d):
    """Mean of four bilinear taps at (+-d, +-d) texels (border texels repeat, 5.x;
    4.5 reads zero outside); ``d`` a number or reference."""
    key = g.group(_kawase_spec(), {"Image": image, "Offset": d})
    return f"{key}.Image"


def _box(g: Graph, image, rx, ry):
    """Flat (box) blur over (2 rx + 1) x (2 ry + 1) texels, border texels repeated:
    exact on 4.5 and 5.x, all four channels."""
    if rx == ry == 0:
        return image
    key = g.node("CompositorNodeBlur", {"Image": image, "Size": (float(rx), float(ry))},
                 options={"filter_type": "FLAT"})
    return f"{key}.Image"


def _whole_pass_spec(k, alpha):
    """Kawase pass k (taps at +-(k + 1/2)) from filters, which resample nothing.
    k = 0 is the Soften filter ([1 2 1] x [1 2 1] / 16). For k >= 1 each axis
    weighs texels +-k and +-(k + 1) by 1/4, that is ((2k + 3) B_(k+1) - (2k - 1)
    B_(k-1)) / 4 with B_r the box of 2r + 1 texels, so the pass is four box blurs:

        (a^2 B(k+1, k+1) - a b (B(k+1, k-1) + B(k-1, k+1)) + b^2 B(k-1, k-1)) / 16

    with a = 2k + 3, b = 2k - 1 (largest weight 25/16 at k = 1: float rounding of
    the same order as the taps')."""
    g = Graph()
    image = "in.Image"
    if k == 0:
        key = g.node("CompositorNodeFilter", {"Image": image, "Factor": 1.0},
                     options={"filter_type": "SOFTEN"})
        g.link(f"{key}.Image", "out.Image")
    else:
        a, b = 2 * k + 3, 2 * k - 1
        terms = ((_box(g, image, k + 1, k + 1), a * a / 16.0),
                 (_box(g, image, k + 1, k - 1), -a * b / 16.0),
                 (_box(g, image, k - 1, k + 1), -a * b / 16.0),
                 (_box(g, image, k - 1, k - 1), b * b / 16.0))
        rgb = g.vmath("SCALE", terms[0][0], scale=terms[0][1])
        for img, w in terms[1:]:
            key = g.node("ShaderNodeVectorMath", {"#0": img, "#1": (w, w, w), "#2": rgb},
                         props={"operation": "MULTIPLY_ADD"})
            rgb = f"{key}.Vector"
        if alpha:
            a_sum = g.mul(g.separate(terms[0][0])[3], terms[0][1])
            for img, w in terms[1:]:
                a_sum = g.math("MULTIPLY_ADD", g.separate(img)[3], w, a_sum)
            rgb = g.set_alpha(rgb, a_sum)
        g.link(rgb, "out.Image")
    return g.spec(
        f".RTFX Kawase Pass {k}{' RGBA' if alpha else ''}", version=1,
        inputs=[socket("Image", "RGBA")], outputs=[socket("Image", "RGBA")],
    )


def whole_pass(g: Graph, image, k, *, alpha=False):
    """Kawase pass ``k`` (a whole number: taps at +-(k + 1/2) texels) built from the
    Soften filter and box blurs instead of four resampled taps: the same result,
    border texels repeated on every version, about a quarter of the cost at k = 0
    and alike at k = 1. k = 0 blurs all four channels; k >= 1 blurs RGB and, with
    ``alpha``, alpha too (a weight carried in alpha is blurred like its colour)."""
    key = g.group(_whole_pass_spec(int(k), bool(alpha) and k > 0), {"Image": image})
    return f"{key}.Image"


def add_strength(g: Graph, delta, rgb):
    """Link ``out.Image`` = rgb + Strength * delta (Vector Math, three channels per
    node) with the group image's own alpha, sanitised."""
    out = g.node("ShaderNodeVectorMath", {"#0": delta, "#1": g.param("strength"), "#2": rgb},
                 props={"operation": "MULTIPLY_ADD"})
    alpha = g.sanitize(g.separate(g.param("image"))[3])
    g.link(g.set_alpha(f"{out}.Vector", alpha), "out.Image")


def to_pixels(g: Graph, relative, image, axis="Y"):
    """``relative`` (fraction of the image's height/width) in pixels of ``image``."""
    key = g.node("CompositorNodeRelativeToPixel", {"Value:VALUE": relative, "Image": image},
                 props={"data_type": "FLOAT", "reference_dimension": axis})
    return f"{key}.Value:VALUE"


def size_of(g: Graph, image, fraction=1.0, *, even=False):
    """``(width, height)`` references: ``fraction`` of the image's size in pixels,
    rounded, at least 1 (the core's :func:`addon.core.image.buffer_size`).

    even: round to an even number of pixels instead (at least 2). Blender
    resamples an image to an odd size half a texel off the exact grid; a buffer one
    texel larger is off from the core by a scale of 1/n instead, which is far less
    (at 540 rows the glare's mean error drops from 15% to a few %)."""
    out = []
    for axis in ("X", "Y"):
        px = to_pixels(g, fraction, image, axis)
        if even:
            out.append(g.mul(2.0, g.max(1.0, g.math("ROUND", g.mul(px, 0.5)))))
        else:
            out.append(g.max(1.0, g.math("ROUND", px)))
    return tuple(out)


def resize(g: Graph, image, size):
    """``image`` resampled (bilinear point samples) to ``size`` = (width, height).

    Exact (a 2x2 box per halving, the core's area average) when both sizes are
    even. Blender realises an odd-sized scaled image on a bounding box one texel
    larger and half a texel off, so odd buffer sizes land up to half a texel away
    from the core's placement."""
    key = g.node("CompositorNodeScale", {"Image": image, "X": size[0], "Y": size[1]},
                 options=SCALE_ABSOLUTE)
    return realize(g, f"{key}.Image")


def magnify(g: Graph, image, size):
    """``image`` scaled to cover ``size`` = (width, height) pixels, resampled
    (bilinear, clamp to edge) by the Mix that puts it on a grid of that size."""
    key = g.node("CompositorNodeScale", {"Image": image, "X": size[0], "Y": size[1]},
                 options=SCALE_ABSOLUTE)
    return f"{key}.Image"


def upscale_onto(g: Graph, grid, image):
    """``image`` bilinearly magnified onto the grid of ``grid`` (clamp to edge)."""
    return onto(g, grid, magnify(g, image, size_of(g, grid)))
