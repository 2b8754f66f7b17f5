"""Pieces shared by the compositor specs: sanitising, luminance, buffer
resampling and the 4-tap jittered pass, all as :class:`Graph` calls.

How the Blender compositor resamples (checked on 4.5 and 5.x): Scale and Translate
only change an image's placement; the pixels are resampled when a node needs them
on another grid. A node such as Pixelate realises a scaled image at its new size
(bilinear point samples: a 0.5 scale is an exact 2x2 box average), and a pixel-wise
node (Mix) resamples its later inputs onto its first input's grid with their
interpolation. So a Kawase pass is four Translate nodes (bilinear) summed by Mix
nodes whose first input is the untranslated buffer, which keeps every pass on the
buffer's own texel grid exactly as the numpy core does.
"""

from ..graph import Graph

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
    """Shrink by 2 per axis ``times`` times, each an exact 2x2 box average."""
    for _ in range(times):
        image = realize(g, g.scale(image, 0.5, 0.5))
    return image


def onto(g: Graph, grid, image):
    """``image`` resampled (bilinear) onto the grid of ``grid``, which must be
    finite (the Mix computes 0 * grid + image)."""
    return g.mix(grid, image, 1.0, blend="MIX")


def scale_colour(g: Graph, image, weight):
    """image * weight (a number, or a colour reference)."""
    w = (weight, weight, weight, 1.0) if isinstance(weight, (int, float)) else weight
    return g.mix(image, w, 1.0, blend="MULTIPLY")


def kawase_pass(g: Graph, image, d, *, extension="EXTEND"):
    """Mean of four bilinear taps at (+-d, +-d) texels; ``d`` a number or reference."""
    neg = -d if isinstance(d, (int, float)) else g.mul(d, -1.0)
    acc = None
    for x, y in ((d, d), (neg, d), (d, neg), (neg, neg)):
        tap = g.translate(image, x, y, extension=extension)
        acc = onto(g, image, tap) if acc is None else g.mix(acc, tap, 1.0, blend="ADD")
    return scale_colour(g, acc, 0.25)


def to_pixels(g: Graph, relative, image, axis="Y"):
    """``relative`` (fraction of the image's height/width) in pixels of ``image``."""
    key = g.node("CompositorNodeRelativeToPixel", {"Value:VALUE": relative, "Image": image},
                 props={"data_type": "FLOAT", "reference_dimension": axis})
    return f"{key}.Value:VALUE"


def size_of(g: Graph, image, fraction=1.0):
    """``(width, height)`` references: ``fraction`` of the image's size in pixels,
    rounded, at least 1 (the core's :func:`addon.core.image.buffer_size`)."""
    out = []
    for axis in ("X", "Y"):
        px = to_pixels(g, fraction, image, axis)
        out.append(g.max(1.0, g.math("ROUND", px)))
    return tuple(out)


def resize(g: Graph, image, size):
    """``image`` resampled (bilinear) to exactly ``size`` = (width, height) pixels."""
    key = g.node(
        "CompositorNodeScale", {"Image": image, "X": size[0], "Y": size[1]},
        options={"scale_type": "ABSOLUTE", "interpolation": "BILINEAR"},
    )
    return realize(g, f"{key}.Image")
