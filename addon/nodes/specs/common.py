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
