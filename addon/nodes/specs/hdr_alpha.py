"""RTFX HDR Alpha Encode / Decode: the RGBA8 luminance-in-alpha encoding of
:mod:`addon.core.hdr_alpha` built from Math nodes, channel by channel.

Encode's ``Image`` output is the encoding in premultiplied form, which Blender saves
to an RGBA 8-bit PNG (Raw view transform, Dither 0) as the encoding's exact bytes;
``Encoded`` is the straight values. Decode takes the straight values (an encoded PNG
loaded with :func:`addon.api.load_encoded_image`, or Encode's ``Encoded``). Why:
``docs/effects/hdr_alpha.md``, "In Blender".
"""

from ...core import hdr_alpha
from ..graph import Graph, socket

ENCODE = "RTFX HDR Alpha Encode"
DECODE = "RTFX HDR Alpha Decode"
VERSION = 3

SCALE_DOC = ("Extra brightness alpha = 1 stands for: decoded RGB = RGB * (1 + Scale * A); "
             "range 0.001 to 255")


def _scale_socket():
    return socket("Scale", default=hdr_alpha.ENCODE_SCALE, min=0.001, max=255.0, doc=SCALE_DOC)


def _clean(g, value):
    """NaN and -Inf to 0, then clamp to [0, 65504] (sanitize + the encoder's max(., 0))."""
    return g.sanitize(value, low=0.0)


def encode_spec():
    g = Graph()
    r, gr, b, _ = g.separate("in.Image")
    rgb = [_clean(g, c) for c in (r, gr, b)]
    m = g.max(g.max(g.max(rgb[0], rgb[1]), rgb[2]), 1.0)
    frac = g.min(g.div(g.sub(m, 1.0), "in.Scale"), 1.0)
    alpha = g.div(g.math("CEIL", g.mul(frac, 255.0)), 255.0)
    # Beyond the range the true factor m keeps the hue (the core's rule).
    factor = g.max(g.add(g.mul(alpha, "in.Scale"), 1.0), m)
    out = []
    for c in rgb:
        q = g.math("ROUND", g.mul(g.math("DIVIDE", c, factor, clamp=True), 255.0))
        out.append(g.div(q, 255.0))
    g.link(g.combine(*out, alpha), "out.Encoded")
    # Premultiplied form: Blender divides by alpha when it saves, except where alpha is 0.
    keep = g.add(alpha, g.math("LESS_THAN", alpha, 0.5 / 255.0))
    g.link(g.combine(*(g.mul(c, keep) for c in out), alpha), "out.Image")
    return g.spec(
        ENCODE, version=VERSION,
        inputs=[socket("Image", "RGBA", default=(0.0, 0.0, 0.0, 1.0),
                       doc="Linear HDR colour"), _scale_socket()],
        outputs=[socket("Image", "RGBA", doc="The encoding as Blender saves it: render to "
                        "an RGBA 8-bit PNG with the Raw view transform and Dither 0 and the "
                        "file holds its bytes (RGB in [0, 1], luminance in alpha)"),
                 socket("Encoded", "RGBA", doc="The encoded values themselves (straight "
                        "alpha), quantised to 8 bits, for a Decode in the same tree")],
    )


def decode_spec():
    g = Graph()
    r, gr, b, a = g.separate("in.Image")
    a = g.math("ADD", a, 0.0, clamp=True)
    factor = g.add(g.mul(a, "in.Scale"), 1.0)
    out = [g.mul(g.math("ADD", c, 0.0, clamp=True), factor) for c in (r, gr, b)]
    g.link(g.combine(*out, 1.0), "out.Image")
    return g.spec(
        DECODE, version=VERSION,
        inputs=[socket("Image", "RGBA", default=(0.0, 0.0, 0.0, 0.0),
                       doc="RGB plus luminance-in-alpha, straight: an encoded PNG loaded "
                       "with api.load_encoded_image, or Encode's Encoded output"),
                _scale_socket()],
        outputs=[socket("Image", "RGBA", doc="Decoded linear HDR colour")],
    )
