"""The reduced-resolution buffer for translucent layers (the talk's slides
"縮小バッファによる高速化", "縮小バッファのカラー／α値").

The translucent objects are rendered alone at a fraction of the frame's size, the
rest of the scene as holdout, into a premultiplied RGBA layer; :func:`composite` grows
it to the frame (bilinear, or guided by depth: :func:`upsample`) and blends it over
the main render (the premultiplied :func:`over`, exact at full size, or the talk's
own blend), optionally with the talk's alpha correction :func:`correct_alpha`. The
settings are :data:`SETTINGS` (not an effect of the chain). Arrays are ``(H, W, 4)``
float32 premultiplied RGBA, row 0 at the bottom; depth is ``(H, W)``, Blender's 1e10
or Inf where nothing was hit. Why each option, and what it costs:
``docs/effects/reduced.md``.
"""

import numpy as np

from .image import CEILING, bilinear_taps, check_image, check_size, sanitize
from .params import Effect, Param

BLENDS = ("over", "talk")
UPSAMPLES = ("bilinear", "depth")

#: The settings of the reduced buffer (render path and scene panel). Not an effect of
#: the chain: it changes how the frame is rendered, before the chain runs.
SETTINGS = Effect(
    name="reduced",
    label="Reduced Translucent Buffer",
    doc="Render one collection's translucent objects at a fraction of the resolution",
    params=(
        Param("scale", "float", 0.25, 0.01, 1.0, "fraction of each side of the frame",
              "Size of the small buffer the collection is rendered into"),
        Param("alpha_correction", "bool", False,
              doc="Blend with the talk's corrected alpha 1 - (1 - a)^2"),
        Param("upsample", "enum", "depth", choices=UPSAMPLES,
              doc="Grow the buffer bilinearly, or guided by depth (fewer halos at silhouettes)"),
        Param("blend", "enum", "over", choices=BLENDS,
              doc="Premultiplied over (exact at full size), or the talk's a*C + (1 - a)*B"),
        Param("depth_tolerance", "float", 0.05, 0.001, 10.0, "relative depth difference",
              "Depth difference at which a buffer texel's weight halves (depth upsample)"),
    ),
)

#: Depth given to pixels that are not finite and positive (nothing hit, NaN, z <= 0):
#: Blender's own background depth.
FAR = 1e10


def correct_alpha(alpha):
    """The talk's alpha correction ``1 - (1 - a)^2`` of ``alpha`` clipped to [0, 1]
    (NaN counts as 0). Keeps 0 and 1, never lowers alpha, and doubles thin alpha."""
    a = np.clip(np.nan_to_num(np.asarray(alpha, np.float32), nan=0.0), 0.0, 1.0)
    return (1.0 - (1.0 - a) ** 2).astype(np.float32)


def _clean_layer(layer, name):
    arr = check_image(layer, name, channels=(4,))
    out = sanitize(arr)
    np.clip(out[..., 3], 0.0, 1.0, out=out[..., 3])
    return out


def _clean_depth(depth, name):
    z = np.asarray(depth)
    if z.ndim == 3 and z.shape[2] == 1:
        z = z[..., 0]
    z = check_image(z, name, allow_2d=True)
    if z.ndim != 2:
        raise ValueError(f"{name}: expected an (H, W) depth pass, got shape {z.shape}")
    z = z.astype(np.float64)
    bad = ~np.isfinite(z) | (z <= 0.0)
    z[bad] = FAR
    return np.minimum(z, FAR)


def shrink_depth(depth, height, width):
    """The frame's depth shrunk to ``(height, width)`` the way the small buffer sees
    it: each small texel takes the depth at its centre (the nearest full-resolution
    pixel), so it is one surface's depth, never an average of a near and a far one.
    Non-finite or non-positive depth becomes :data:`FAR`. Returns float64."""
    z = _clean_depth(depth, "depth")
    height, width = check_size(height, width)
    rows = np.minimum(((np.arange(height) + 0.5) * z.shape[0] / height).astype(np.intp),
                      z.shape[0] - 1)
    cols = np.minimum(((np.arange(width) + 0.5) * z.shape[1] / width).astype(np.intp),
                      z.shape[1] - 1)
    return z[np.ix_(rows, cols)]


def upsample(layer, height, width, *, method="bilinear", depth=None, depth_tolerance=0.05):
    """Grow the small premultiplied layer to ``(height, width)``.

    method: ``"bilinear"`` (plain magnification) or ``"depth"`` (depth-aware: needs the
    full-resolution ``depth``; each bilinear weight is multiplied by
    ``1 / (1 + (d / depth_tolerance)^2)`` where d is the relative depth difference
    ``|z - z_q| / min(z, z_q)`` between the pixel and that neighbour's shrunk depth;
    where every neighbour is on another surface the nearest in depth is taken).
    depth_tolerance: relative depth difference, > 0, at which a neighbour's weight halves.
    A layer already at the frame's size is returned unchanged (cleaned).
    """
    lay = _clean_layer(layer, "layer")
    height, width = check_size(height, width)
    if method not in UPSAMPLES:
        raise ValueError(f"method: must be one of {list(UPSAMPLES)}, got {method!r}")
    if not (np.isfinite(depth_tolerance) and depth_tolerance > 0):
        raise ValueError(f"depth_tolerance: must be a positive number, got {depth_tolerance!r}")
    h, w = lay.shape[:2]
    if lay.size == 0:
        raise ValueError(f"layer: empty ({lay.shape}); it needs at least one pixel")
    if (h, w) == (height, width):
        return lay
    r0, r1, fy = bilinear_taps(h, height)
    c0, c1, fx = bilinear_taps(w, width)
    corners = [(r0, c0, (1 - fy)[:, None] * (1 - fx)[None, :]),
               (r0, c1, (1 - fy)[:, None] * fx[None, :]),
               (r1, c0, fy[:, None] * (1 - fx)[None, :]),
               (r1, c1, fy[:, None] * fx[None, :])]
    if method == "bilinear":
        out = np.zeros((height, width, 4), np.float32)
        for rows, cols, weight in corners:
            out += lay[np.ix_(rows, cols)] * weight[..., None].astype(np.float32)
        return out
    if depth is None:
        raise ValueError("depth: the depth-aware upsample needs the frame's depth pass")
    z = _clean_depth(depth, "depth")
    if z.shape != (height, width):
        raise ValueError(f"depth: shape {z.shape} is not the frame's {(height, width)}")
    small_z = shrink_depth(z, h, w)
    out = np.zeros((height, width, 4), np.float64)
    total = np.zeros((height, width), np.float64)
    best = np.full((height, width), np.inf)
    nearest = np.zeros((height, width, 4), np.float32)
    for rows, cols, weight in corners:
        zq = small_z[np.ix_(rows, cols)]
        rel = np.abs(z - zq) / np.minimum(z, zq)
        wq = weight / (1.0 + (rel / depth_tolerance) ** 2)
        value = lay[np.ix_(rows, cols)]
        out += value * wq[..., None]
        total += wq
        closer = (rel < best) & (weight > 0)
        best = np.where(closer, rel, best)
        nearest[closer] = value[closer]
    lost = total < 1e-6
    out[~lost] /= total[~lost][:, None]
    out[lost] = nearest[lost]
    return out.astype(np.float32)


def over(layer, image):
    """Premultiplied ``layer`` over ``image`` (same size): ``C + (1 - a) B``, with the
    image's alpha composited too. The exact reference when ``layer`` is full size."""
    lay = _clean_layer(layer, "layer")
    img = sanitize(check_image(image, "image", channels=(3, 4)))
    if lay.shape[:2] != img.shape[:2]:
        raise ValueError(f"layer: size {lay.shape[:2]} is not the image's {img.shape[:2]}")
    return _blend(img, lay, lay[..., 3:4], lay[..., :3])


def _blend(img, lay, weight_bg, colour):
    out = img.copy()
    keep = 1.0 - weight_bg
    out[..., :3] = colour + keep * img[..., :3]
    if img.shape[2] == 4:
        out[..., 3:4] = np.clip(lay[..., 3:4] + keep * img[..., 3:4], 0.0, 1.0)
    np.clip(out, -CEILING, CEILING, out=out)
    return out


def composite(image, layer, *, blend="over", alpha_correction=False, upsample_method="bilinear",
              depth=None, depth_tolerance=0.05):
    """Blend the (small) premultiplied translucent ``layer`` over the frame ``image``.

    image: ``(H, W, 3 or 4)`` main render without the translucent objects.
    layer: ``(h, w, 4)`` premultiplied RGBA of the translucent objects with the rest of
      the scene as holdout, any size (usually a fraction of the frame's).
    blend: ``"over"`` (``C + (1 - a) B``, exact at full size) or ``"talk"``
      (``a C + (1 - a) B``, the talk's frame-buffer blend of a premultiplied buffer).
    alpha_correction: use ``a' = 1 - (1 - a)^2`` as the blend's alpha.
    upsample_method, depth, depth_tolerance: see :func:`upsample` (depth is the main
      render's ``(H, W)`` depth pass, needed for ``"depth"``).
    Returns ``(H, W, C)`` float32 like ``image``.
    """
    img = sanitize(check_image(image, "image", channels=(3, 4)))
    if blend not in BLENDS:
        raise ValueError(f"blend: must be one of {list(BLENDS)}, got {blend!r}")
    if not isinstance(alpha_correction, (bool, np.bool_)):
        raise ValueError(f"alpha_correction: expected true or false, got {alpha_correction!r}")
    height, width = img.shape[:2]
    if img.size == 0:
        raise ValueError(f"image: empty ({img.shape})")
    lay = upsample(layer, height, width, method=upsample_method, depth=depth,
                   depth_tolerance=depth_tolerance)
    alpha = lay[..., 3:4]
    colour = lay[..., :3]
    if alpha_correction:
        corrected = correct_alpha(alpha)
        if blend == "over":  # keep the straight colour, grow the coverage
            gain = np.divide(corrected, alpha, out=np.ones_like(alpha), where=alpha > 1e-6)
            colour = colour * gain
        alpha = corrected
    if blend == "talk":
        colour = colour * alpha
    return _blend(img, np.concatenate([colour, alpha], axis=-1), alpha, colour)
