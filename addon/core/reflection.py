"""Water: the offset reflection of the talk in screen space (the talk's slides
"水面の表現", "オフセット環境マッピング", "バンプ環境マッピング", "置換マップ").

:func:`offset_reflection` looks the reflection (the mirror camera's render,
:func:`mirror_camera`, or the frame flipped at :func:`horizon_row`) up at
``(u + Strength * N.R, 2 * horizon - v + Strength * N.F)`` and mixes it in over the
water mask by the talk's Fresnel term (:func:`addon.core.fresnel.kawase`, E from
:func:`view_vectors`). The settings are :data:`SETTINGS` (not an effect of the chain).
Arrays follow Blender's pixel order (row 0 at the bottom). The lookup, the Fresnel
defaults for water and the node group: ``docs/effects/water_reflection.md``.
"""

import math

import numpy as np

from . import fresnel
from .image import CEILING, check_image, sample_bilinear, sanitize
from .params import Effect, Param, Port

#: Fresnel defaults for water from air: b = F0 = ((1.33 - 1) / (1.33 + 1))^2 = 0.02 and
#: s fitted to the exact curve with b kept (:func:`addon.core.fresnel.fit`, 0.891;
#: s = 1 - F0 reflects up to 0.13 too much at middle angles, which against a Cycles
#: render of the same water cost 2 dB).
WATER_F0 = fresnel.normal_reflectance(1.33)
WATER_S = round(fresnel.fit(1.33, keep_f0=True)[0], 3)

SETTINGS = Effect(
    name="water_reflection",
    label="Water Reflection",
    doc="Offset planar reflection on the water, mixed by the talk's Fresnel term",
    group="RTFX Water Reflection",
    passes=("normal",),
    ports=(
        Port("image", "Image", "RGBA", default=(0.0, 0.0, 0.0, 1.0),
             doc="The frame (the water's own colour)"),
        Port("reflection", "Reflection", "RGBA", default=(0.0, 0.0, 0.0, 1.0),
             doc="The mirror camera's render (Horizon 0.5), or the frame itself"),
        Port("normal", "Normal", "VECTOR", default=(0.0, 0.0, 1.0),
             doc="World normals (Normal pass)", feed="normal"),
        Port("mask", "Mask", default=1.0, min=0.0, max=1.0,
             doc="Water coverage: an object index or cryptomatte matte"),
        Port("right", "Camera Right", "VECTOR", default=(1.0, 0.0, 0.0),
             doc="The camera's local x axis in world space", camera="right", after="horizon"),
        Port("up", "Camera Up", "VECTOR", default=(0.0, 0.0, 1.0),
             doc="The camera's local y axis in world space", camera="up", after="horizon"),
        Port("back", "Camera Back", "VECTOR", default=(0.0, -1.0, 0.0),
             doc="The camera's local z axis in world space (it looks the other way)",
             camera="back", after="horizon"),
        Port("tan_x", "Tan Half Width", default=0.5, min=0.0, max=100.0,
             doc="Tangent of half the horizontal field of view", camera="tan_x",
             after="horizon"),
        Port("tan_y", "Tan Half Height", default=0.28125, min=0.0, max=100.0,
             doc="Tangent of half the vertical field of view", camera="tan_y",
             after="horizon"),
    ),
    params=(
        Param("strength", "float", 0.03, 0.0, 1.0, "fraction of frame width per unit tilt",
              "How far the water's normals move the reflection"),
        Param("fresnel_strength", "float", WATER_S, 0.0, 1.0,
              doc="The talk's s in (1 - N.E)^4 * s + b"),
        Param("fresnel_bias", "float", round(WATER_F0, 4), 0.0, 1.0,
              doc="The talk's b: reflectance looking straight down"),
        Param("horizon", "float", 0.5, -1.0, 2.0, "fraction of frame height",
              "Mirror row: 0.5 for a mirror camera's render, the horizon's row to flip the frame"),
    ),
)


def _finite(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return float(value)


def _axis(name, vector):
    v = np.asarray(vector, np.float64).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: expected a finite 3-vector, got {vector!r}")
    return v


def clean_normals(normal, shape):
    """Unit normals ``(H, W, 3)`` float64 from a normal pass (NaN and zero: flat, z up)."""
    n = check_image(normal, "normal", channels=(3, 4))[..., :3].astype(np.float64)
    if n.shape[:2] != shape:
        raise ValueError(f"normal: size {n.shape[:2]} is not the image's {shape}")
    n = np.nan_to_num(n, nan=0.0, posinf=1.0, neginf=-1.0)
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    flat = length[..., 0] < 1e-12
    n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    n[flat] = (0.0, 0.0, 1.0)
    return n


def pixel_uv(height, width):
    """``(u, v)`` of each pixel centre as fractions of the width and height, each
    ``(H, W)``; v = 0 at the bottom row (Blender's row 0)."""
    v, u = np.meshgrid((np.arange(height) + 0.5) / height, (np.arange(width) + 0.5) / width,
                       indexing="ij")
    return u, v


def view_vectors(height, width, *, right, up, back, tan_x, tan_y):
    """Unit vectors from each pixel towards the eye ``(H, W, 3)`` for a perspective
    camera with world axes ``right``, ``up``, ``back`` (its local x, y, z: it looks
    along -back) and ``tan_x``, ``tan_y`` the tangents of half its field of view across
    the width and the height."""
    r, t, b = _axis("right", right), _axis("up", up), _axis("back", back)
    tx, ty = _finite("tan_x", tan_x), _finite("tan_y", tan_y)
    u, v = pixel_uv(height, width)
    ray = ((2 * u - 1) * tx)[..., None] * r + ((2 * v - 1) * ty)[..., None] * t - b
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    return -ray


def plane_axes(right):
    """The camera's right axis flattened onto the water plane (z up) and the forward
    direction beside it, both unit 3-vectors (x and y axes when the camera looks
    straight down or up with its right axis vertical)."""
    r = _axis("right", right).copy()
    r[2] = 0.0
    n = np.linalg.norm(r)
    r = np.array([1.0, 0.0, 0.0]) if n < 1e-9 else r / n
    return r, np.array([-r[1], r[0], 0.0])


def offset_reflection(image, reflection, normal, mask, *, strength, fresnel_strength,
                      fresnel_bias, horizon=0.5, right=(1, 0, 0), up=(0, 0, 1),
                      back=(0, -1, 0), tan_x=0.5, tan_y=0.28125, ior=None):
    """The water with its offset reflection mixed in by the talk's Fresnel term.

    image: ``(H, W, 3 or 4)`` the frame (the water's own colour where ``mask`` is set).
    reflection: ``(h, w, 3 or 4)`` the mirror camera's render (upside down, horizon
      0.5) or the frame itself (horizon at the horizon's row); any size: it is sampled
      by fractional coordinates.
    normal: ``(H, W, 3)`` world normals (Blender's Normal pass).
    mask: ``(H, W)`` water coverage in [0, 1] (an object-index or cryptomatte matte).
    strength, fresnel_strength, fresnel_bias, horizon: see :data:`SETTINGS`.
    right, up, back, tan_x, tan_y: the camera (see :func:`view_vectors`); the defaults
      are a level camera looking along +y with a 53 degree, 16:9 view.
    ior: None for the talk's Fresnel form; a number uses the exact dielectric Fresnel
      of that index instead (beyond the talk: it separates the lookup's error from the
      Fresnel form's when comparing with a ray-traced render).
    Returns ``(H, W, C)`` float32 like ``image``; alpha is kept.
    """
    img = sanitize(check_image(image, "image", channels=(3, 4)))
    refl = sanitize(check_image(reflection, "reflection", channels=(3, 4)))
    if img.size == 0 or refl.size == 0:
        raise ValueError("image, reflection: need at least one pixel")
    settings = SETTINGS.settings({"strength": strength, "fresnel_strength": fresnel_strength,
                                  "fresnel_bias": fresnel_bias, "horizon": horizon})
    h, w = img.shape[:2]
    m = check_image(np.asarray(mask)[..., 0] if np.ndim(mask) == 3 else mask, "mask",
                    allow_2d=True)
    if m.shape != (h, w):
        raise ValueError(f"mask: shape {m.shape} is not the image's {(h, w)}")
    m = np.clip(np.nan_to_num(m, nan=0.0), 0.0, 1.0).astype(np.float64)
    n = clean_normals(normal, (h, w))
    r_axis, f_axis = plane_axes(right)
    k = settings["strength"]
    u, v = pixel_uv(h, w)
    su = u + k * (n @ r_axis)
    sv = 2.0 * settings["horizon"] - v + k * (n @ f_axis) * (w / h)
    rh, rw = refl.shape[:2]  # (u, v) in [0, 1], pixel centres at (i + 0.5) / n
    reflected = sample_bilinear(refl[..., :3].astype(np.float64), su * rw - 0.5, sv * rh - 0.5)
    eye = view_vectors(h, w, right=right, up=up, back=back, tan_x=tan_x, tan_y=tan_y)
    facing = np.einsum("hwc,hwc->hw", n, eye)
    if ior is None:
        r = fresnel.kawase(facing, s=settings["fresnel_strength"], b=settings["fresnel_bias"])
    else:
        r = fresnel.exact(facing, ior=ior)
    weight = (m * r)[..., None]
    out = img.copy()
    out[..., :3] = img[..., :3] + weight * (reflected - img[..., :3])
    np.clip(out, -CEILING, CEILING, out=out)
    return out


def horizon_row(*, up, back, tan_y):
    """The row (fraction of the height from the bottom) where the camera sees the
    horizon of a z-up world: where a far horizontal direction straight ahead
    projects. Flipping the frame there mirrors what is far away."""
    t, b = _axis("up", up), _axis("back", back)
    ty = _finite("tan_y", tan_y)
    ahead = -b.copy()
    ahead[2] = 0.0
    length = np.linalg.norm(ahead)
    if length < 1e-9 or ty <= 0:
        raise ValueError("horizon: the camera looks straight up or down; no horizon row")
    ahead /= length
    depth = float(ahead @ -b)
    return 0.5 + 0.5 * float(ahead @ t) / depth / ty


def mirror_camera(matrix_world, height):
    """The 4x4 world matrix of the mirror camera for a camera at ``matrix_world``
    (nested lists or an array, no scale) and a water plane at z = ``height``: the
    camera reflected in the plane, with its local y flipped so that the frame stays
    right-handed. Its render, flipped vertically (``horizon = 0.5``), is the planar
    reflection seen from the original camera (exact on the plane, for any roll)."""
    m = np.asarray(matrix_world, np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise ValueError(f"matrix_world: expected a finite 4x4 matrix, got shape {m.shape}")
    z = _finite("height", height)
    s = np.diag([1.0, 1.0, -1.0, 1.0])
    s[2, 3] = 2.0 * z
    flip = np.diag([1.0, -1.0, 1.0, 1.0])
    return s @ m @ flip

