"""RTFX Z Defocus, bokeh quality, as nodes: built from its spec, run by the
compositor, compared with the numpy core's bokeh on the same input (layers, disc
sizes, occlusion) and on a lone point light (disc radius, energy, anamorphic shape).
Groups are kept small (few bins): building one costs seconds."""

import math

import numpy as np
import pytest

pytestmark = [pytest.mark.blender, pytest.mark.compat]

H, W = 64, 128
#: The group against the core's bokeh on the test scene (PSNR after x / (1 + x)):
#: measured 41.16 dB on 4.5, 5.0 and 5.3 (the fast quality scores 30.8 dB against it).
#: The group has no highlight sprites (the most of what is left here: the group
#: without the open share, the frame extension or the edge rule scores the same)
#: and hard-edged discs; see nodes/specs/dof_bokeh.py.
GROUP_CORE_DB = 40.5
#: ... and it must be far closer to the core's bokeh than the fast quality is.
GROUP_OVER_FAST_DB = 8.0
#: A lone point light: the disc's area radius against the bin radius (px), the
#: energy it keeps, and (ratio 2) its width over its height.
POINT_RADIUS_PX = 0.6
POINT_ENERGY_REL = 0.02
ANAMORPHIC_ASPECT_TOL = 0.12


def _psnr(a, b):
    tm = lambda x: np.maximum(x, 0) / (1 + np.maximum(x, 0))  # noqa: E731
    return -10.0 * math.log10(float(np.mean((tm(a) - tm(b)) ** 2)))


def _scene():
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    img = np.ones((H, W, 4), np.float32)
    img[..., 0] = xx / W * 0.8 + 0.3 * ((xx // 4 + yy // 4) % 2)
    img[..., 1] = yy / H * 0.5
    img[..., 2] = 0.2
    img[20:24, 32:36, :3] = 40.0
    img[40, 70, :3] = (200.0, 50.0, 10.0)
    img[10:44, 60:62, :3] = 3.0
    depth = np.broadcast_to(1.0 + 19.0 * xx[0] / W, (H, W)).copy()
    depth[:, :8] = 1e10
    return img, depth


SETTINGS = dict(focal_length=50.0, f_stop=0.15, focus_distance=5.0, max_blur=0.08,
                quality="bokeh", near_blur=1.0)
SOCKETS = {"Focal Length": 50.0, "F-Stop": 0.15, "Focus Distance": 5.0, "Max Blur": 0.08,
           "Near Blur": 1.0}


@pytest.fixture
def nodes(bpy, empty_scene):
    from addon import api
    from addon.nodes import run

    return api, run


def test_bokeh_group_close_to_core(nodes):
    from addon.core import dof

    api, run = nodes
    img, depth = _scene()
    group = api.ensure_node_group("RTFX Z Defocus", width=W, **SETTINGS)
    out = run.run_group(group, {"Image": img, "Depth": depth, **SOCKETS})
    ref = dof.apply(img, {"depth": depth}, **SETTINGS)
    fast = dof.apply(img, {"depth": depth}, **{**SETTINGS, "quality": "fast"})
    got = _psnr(out[..., :3], ref[..., :3])
    assert got >= GROUP_CORE_DB
    assert got >= _psnr(fast[..., :3], ref[..., :3]) + GROUP_OVER_FAST_DB
    assert np.abs(out[..., 3] - 1.0).max() <= 1e-6  # the image's own alpha
    # Hard inputs stay finite; Max Blur 0 and a tiny aperture leave the image as is.
    img[5, 5, 0], img[6, 6, 1], img[8, 8, :3] = np.nan, np.inf, 1e30
    depth[10, 10], depth[11, 11], depth[12, 12], depth[13, 13] = 0.0, np.nan, -np.inf, np.inf
    for extra in ({}, {"Focus Distance": 0.0}, {"Debug View": True}):
        out = run.run_group(group, {"Image": img, "Depth": depth, **SOCKETS, **extra})
        assert np.isfinite(out).all(), extra
    clean, depth = _scene()
    for extra in ({"Max Blur": 0.0}, {"F-Stop": 1000.0}, {"Orthographic": True}):
        out = run.run_group(group, {"Image": clean, "Depth": depth, **SOCKETS, **extra})
        assert np.abs(out[..., :3] - clean[..., :3]).max() <= 1e-3 * np.abs(clean).max(), extra


def _point_light(ratio):
    """A point of 100 on a flat 0.1 background, all at 1e10 m, with the f-stop that
    puts the background's blur radius exactly on a bin (so one disc, no hat blend)."""
    from addon.core import dof, dof_bokeh

    img = np.full((H, W, 4), 0.1, np.float32)
    img[..., 3] = 1.0
    img[H // 2, W // 2, :3] = 100.0
    depth = np.full((H, W), 1e10, np.float32)
    target = float(dof_bokeh.bin_radii(10.0)[-3])  # 7.43 px
    s = dict(focal_length=50.0, f_stop=1.0, focus_distance=5.0, max_blur=0.08,
             quality="bokeh", aperture_ratio=ratio)
    r1 = float(dof.signed_radius(depth, dof.EFFECT.settings(s))[0, 0])
    s["f_stop"] = r1 / target
    return img, depth, s, target


def _disc_stats(out):
    """Energy, area radius and width over height (from second moments) of a disc."""
    e = out[..., :3].mean(axis=2).astype(np.float64) - 0.1
    inside = e > 0.5 * e.max()
    yy, xx = np.mgrid[0 : e.shape[0], 0 : e.shape[1]]
    var = [float((e * (v - (e * v).sum() / e.sum()) ** 2).sum() / e.sum()) for v in (xx, yy)]
    return float(e.sum()), math.sqrt(inside.sum() / math.pi), math.sqrt(var[0] / var[1])


@pytest.mark.parametrize("ratio", [1.0, 2.0])
def test_bokeh_group_point_light_is_the_cores_disc(nodes, ratio):
    from addon.core import dof

    api, run = nodes
    img, depth, s, target = _point_light(ratio)
    group = api.ensure_node_group("RTFX Z Defocus", width=W, **s)
    out = run.run_group(group, {"Image": img, "Depth": depth, "Focal Length": 50.0,
                                "F-Stop": s["f_stop"], "Focus Distance": 5.0,
                                "Max Blur": 0.08})
    energy, radius, aspect = _disc_stats(out)
    core_energy, core_radius, core_aspect = _disc_stats(dof.apply(img, {"depth": depth}, **s))
    assert energy == pytest.approx(100.0 - 0.1, rel=POINT_ENERGY_REL)
    assert core_energy == pytest.approx(100.0 - 0.1, rel=POINT_ENERGY_REL)
    assert abs(radius - target / math.sqrt(ratio)) <= POINT_RADIUS_PX
    assert abs(radius - core_radius) <= POINT_RADIUS_PX
    assert aspect == pytest.approx(1.0 / ratio, rel=ANAMORPHIC_ASPECT_TOL)
    assert aspect == pytest.approx(core_aspect, rel=ANAMORPHIC_ASPECT_TOL)


def test_bokeh_group_variant_and_refusals(nodes, bpy):
    from addon import compat
    from addon.nodes import builder
    from addon.nodes.specs import dof as spec

    api, _ = nodes
    group = api.ensure_node_group("RTFX Z Defocus", width=W, quality="bokeh", max_blur=0.03)
    variant = builder.meta(group)["variant"]
    assert variant["quality"] == "bokeh" and variant["blur_px"] == math.ceil(0.03 * W)
    socket = next(s for s in compat.interface_sockets(group, "INPUT") if s.name == "Max Blur")
    assert socket.max_value == pytest.approx(spec.built_limit(variant["blur_px"], W), rel=1e-6)
    assert "Near Blur" not in [s.name for s in compat.interface_sockets(group, "INPUT")]
    blurs = [n for n in group.nodes if n.bl_idname == "CompositorNodeBlur"]
    assert blurs and all(not n.inputs["Separable"].default_value for n in blurs)
    # Polygons: drawn by Bokeh Blur on 5.x, refused by name where it is unusable
    # (4.5) and with an anamorphic ratio; blades 1 and 2 are a circle (as in the core
    # and Cycles).
    for blades in (3, 6):
        with pytest.raises(ValueError, match=f"aperture_blades={blades} with aperture_ratio"):
            api.ensure_node_group("RTFX Z Defocus", width=W, quality="bokeh",
                                  max_blur=0.03, aperture_blades=blades, aperture_ratio=2.0)
        assert builder.meta(builder.find(spec.NAME))["variant"] == variant  # left as it was
    if not compat.HAS_USABLE_BOKEH_BLUR:
        with pytest.raises(ValueError, match="aperture_blades=6 needs Blender's Bokeh Blur"):
            api.ensure_node_group("RTFX Z Defocus", width=W, quality="bokeh",
                                  max_blur=0.03, aperture_blades=6)
    else:
        from addon.core import dof_bokeh
        from addon.nodes.specs import dof_bokeh as bokeh_spec

        polygon = api.ensure_node_group("RTFX Z Defocus", width=W, quality="bokeh",
                                        max_blur=0.06, aperture_blades=6,
                                        aperture_rotation=15.0)
        assert builder.meta(polygon)["variant"]["blades"] == 6
        # One Bokeh Blur per bin from POLYGON_MIN_PX on; the smaller bins are discs.
        bins = dof_bokeh.bin_radii(float(builder.meta(polygon)["variant"]["blur_px"]))
        drawn = [n for n in polygon.nodes if n.bl_idname == "CompositorNodeBokehBlur"]
        assert len(drawn) == sum(abs(b) >= bokeh_spec.POLYGON_MIN_PX for b in bins) >= 2
        discs = [n for n in polygon.nodes if n.bl_idname == "CompositorNodeBlur"]
        # ... and the open share's: one per radius under OPEN_LIMIT (+s and -s in one:
        # six blades are their own turn by 180 degrees)
        shares = {abs(b) for b in bins if 0 < abs(b) < dof_bokeh.OPEN_LIMIT}
        assert len(discs) == sum(0 < abs(b) < bokeh_spec.POLYGON_MIN_PX for b in bins) + len(
            shares)
    circle = api.ensure_node_group("RTFX Z Defocus", width=W, quality="bokeh", max_blur=0.03,
                                   aperture_blades=2, aperture_rotation=40.0)
    assert builder.meta(circle)["variant"] == variant  # rotation means nothing to a circle
    with pytest.raises(ValueError, match="quality"):
        api.ensure_node_group("RTFX Z Defocus", quality="best")
    # The fast quality ignores the aperture, as the core's fast path does.
    fast = api.ensure_node_group("RTFX Z Defocus", width=W, max_blur=0.03, aperture_blades=6)
    assert "quality" not in builder.meta(fast)["variant"]
    # Add Effect reaches the variant, and the aperture settings are not sockets.
    node = api.add_effect(bpy.context.scene, "RTFX Z Defocus", quality="bokeh",
                          max_blur=0.01, aperture_ratio=1.5, f_stop=2.0)
    assert builder.meta(node.node_tree)["variant"]["ratio"] == 1.5
    assert node.inputs["F-Stop"].default_value == 2.0


#: The Bokeh Blur node's Size against the polygon a point spreads into: the fitted
#: circumradius (px) within this of compat.bokeh_blur_radius (4.5's is relative to
#: the image and only roughly linear: measured 2.5, 3.5, 6.5 px at 64 px, 7.5 at 128).
BOKEH_BLUR_FIT_PX = 0.6


@pytest.mark.parametrize("size, n", [(4.0, 64), (6.0, 64), (10.0, 64), (6.0, 128)])
def test_bokeh_blur_size_is_calibrated_per_version(nodes, bpy, size, n):
    """A point through Bokeh Blur with a 5-blade Bokeh Image: the mask of its spread
    fitted by Cycles' pentagon (the core's inside_aperture) over radii; the radius
    compat.bokeh_blur_size maps to this Size, and the orientation bokeh_image_angle
    gives, fit best."""
    from addon import compat
    from addon.core import dof_bokeh
    from addon.nodes.specs import dof_bokeh as spec

    _, run = nodes
    arr = np.zeros((n, n, 4), np.float32)
    arr[..., 3] = 1.0
    arr[n // 2, n // 2, :3] = 1.0
    rotation = 10.0
    with run.Scratch(n, n) as scratch:
        image = scratch.tree.nodes.new("CompositorNodeBokehImage")
        image.inputs["Flaps"].default_value = 5
        image.inputs["Angle"].default_value = spec.bokeh_image_angle(5, rotation)
        if hasattr(image, "flaps"):  # 4.5 keeps them as properties too
            image.flaps, image.angle = 5, spec.bokeh_image_angle(5, rotation)
        node = scratch.tree.nodes.new("CompositorNodeBokehBlur")
        scratch.tree.links.new(scratch.source("point", arr), node.inputs["Image"])
        scratch.tree.links.new(image.outputs["Image"], node.inputs["Bokeh"])
        node.inputs["Size"].default_value = size
        scratch.tree.links.new(node.outputs["Image"], compat.output_socket(scratch.tree))
        out = scratch.render()[0][..., 0]
    assert out.sum() == pytest.approx(1.0, rel=1e-3)
    mask = out > 0.5 * out.max()
    yy, xx = np.mgrid[0:n, 0:n]
    fits = []
    for radius in np.arange(0.5, 1.5, 0.01) * size:
        for rot in (rotation, rotation + 180.0):
            inside = dof_bokeh.inside_aperture((xx - n // 2) / radius, (yy - n // 2) / radius,
                                               5, math.radians(rot), 1.0)
            fits.append((int((inside != mask).sum()), float(radius), rot))
    best = min(fits)
    near_best = [f[1] for f in fits if f[0] == best[0] and f[2] == best[2]]
    assert best[2] == rotation  # the far field's polygon as the camera sees it
    want = compat.bokeh_blur_radius(size, n)
    assert abs(float(np.mean(near_best)) - want) <= BOKEH_BLUR_FIT_PX
    if compat.HAS_USABLE_BOKEH_BLUR:
        assert compat.bokeh_blur_size(want) == pytest.approx(size)


#: A point light through a polygon aperture (5.x): the group's spread against the
#: core's, L1 of the difference over the core's L1, at most this (measured on 5.0:
#: 0.22 hexagon, 0.26 pentagon, 0.33 pentagon in the near field).
POLYGON_L1 = 0.35
#: ... and closer to it than to the polygon turned by half a side (measured 0.25,
#: 0.32, 0.36) or to the circle (0.35, 0.49, 0.52) by this factor: the spread is 3.6
#: texels in radius at its octave, and Bokeh Blur draws whole-pixel sizes, so shapes
#: are coarse there.
POLYGON_APART = 0.95


@pytest.mark.parametrize("blades, rotation, near", [(6, 15.0, False), (5, 0.0, False),
                                                    (5, 0.0, True)])
def test_bokeh_group_polygon_is_the_cores(nodes, blades, rotation, near):
    from addon import compat
    from addon.core import dof

    if not compat.HAS_USABLE_BOKEH_BLUR:
        pytest.skip("polygons are refused where Bokeh Blur is unusable (tested above)")
    api, run = nodes
    img, depth, s, target = _point_light(1.0)
    s.update(aperture_blades=blades, aperture_rotation=rotation)
    if near:  # in front of the focus plane (on the same bin): the polygon turned by 180
        depth[:] = 2.0
        s.update(near_blur=1.0, f_stop=1.0)
        r1 = float(dof.signed_radius(depth, dof.EFFECT.settings(s))[0, 0])
        s["f_stop"] = -r1 / target
    sockets = {"Focal Length": 50.0, "F-Stop": s["f_stop"], "Focus Distance": 5.0,
               "Max Blur": 0.08, **({"Near Blur": 1.0} if near else {})}
    group = api.ensure_node_group("RTFX Z Defocus", width=W, **s)
    out = run.run_group(group, {"Image": img, "Depth": depth, **sockets})

    def spread(pic):
        return pic[..., :3].mean(axis=2).astype(np.float64) - 0.1

    def diff(settings):
        ref = spread(dof.apply(img, {"depth": depth}, **settings))
        return np.abs(spread(out) - ref).sum() / np.abs(ref).sum()

    got = diff(s)
    assert got <= POLYGON_L1
    # ... and it tells the polygon's orientation and shape apart
    assert got <= POLYGON_APART * diff({**s, "aperture_rotation": rotation + 180.0 / blades})
    assert got <= POLYGON_APART * diff({**s, "aperture_blades": 0})
    assert _disc_stats(out)[0] == pytest.approx(100.0 - 0.1, rel=POINT_ENERGY_REL)


@pytest.mark.parametrize("k", [1, 2, 3, 4, 6])
def test_blur_disc_whole_size_takes_the_same_texels(nodes, k):
    """The Blur node's flat disc at Size k holds the texels with x**2 + y**2 <= k**2,
    the same as at sqrt(k**2 + 1/2) (whose bounding square is a ring larger): the
    group's disc_size uses k there."""
    from addon import compat
    from addon.nodes.specs import dof_bokeh as spec

    _, run = nodes
    n = 2 * k + 7
    arr = np.zeros((n, n, 4), np.float32)
    arr[n // 2, n // 2] = 1.0
    outs = []
    for size in (float(k), math.sqrt(k * k + 0.5)):
        with run.Scratch(n, n) as scratch:
            node = scratch.tree.nodes.new("CompositorNodeBlur")
            compat.set_option(node, "filter_type", "FLAT")
            compat.set_blur_disc(node, True)
            node.inputs["Size"].default_value = (size, size)
            scratch.tree.links.new(scratch.source("point", arr), node.inputs["Image"])
            scratch.tree.links.new(node.outputs["Image"], compat.output_socket(scratch.tree))
            outs.append(scratch.render()[0][..., 0])
    yy, xx = np.mgrid[0:n, 0:n] - n // 2
    inside = xx**2 + yy**2 <= k * k
    assert np.array_equal(outs[0] > 0, inside)
    assert np.allclose(outs[0], outs[1], atol=1e-7)
    assert float(outs[0].sum()) == pytest.approx(1.0, rel=1e-5)
    assert spec._texel_size(k * k) == float(k)
    assert spec._texel_size(25) == pytest.approx(math.sqrt(25.5))  # (3, 4) on the circle


#: Frames of several sizes, a smooth pattern at Blender's 1e10 depth blurred by about
#: 13 px (two octaves down): the group against the core, largest difference at most
#: this (measured 0.0012-0.0031 on 5.0; a grid one row off, as the 360-row frame was
#: before the extended frame's size was made exact, 0.059).
IN_PLACE_ATOL = 0.005


def test_bokeh_group_keeps_frames_of_any_size_in_place(nodes):
    from addon import compat
    from addon.core import dof

    api, run = nodes
    # 18 px at 128 wide: two octaves, the frame extended by at least 19 px per side
    # (5.x; 4.5 cannot extend it, so its border differs from the core's, as tested
    # below: there only the inside is compared).
    inside = np.s_[:, :] if compat.HAS_EXTEND else np.s_[20:-20, 20:-20]
    settings = dict(focal_length=50.0, f_stop=0.4, focus_distance=5.0, max_blur=18.0 / W)
    group = api.ensure_node_group("RTFX Z Defocus", width=W, quality="bokeh", **settings)
    sockets = {"Focal Length": 50.0, "F-Stop": 0.4, "Focus Distance": 5.0,
               "Max Blur": 18.0 / W}
    for h, w in ((H, W), (90, 160), (360, 640), (75, 131)):
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        img = np.ones((h, w, 4), np.float32)
        img[..., 0] = 0.5 + 0.4 * np.sin(yy / 5.0)
        img[..., 1] = 0.5 + 0.4 * np.sin(xx / 5.0)
        img[..., 2] = 0.3
        depth = np.full((h, w), 1e10, np.float32)
        s = dict(settings, max_blur=18.0 / w)  # the same pixels at every width
        out = run.run_group(group, {"Image": img, "Depth": depth, **sockets,
                                    "Max Blur": s["max_blur"]})
        ref = dof.apply(img[..., :3], {"depth": depth}, quality="bokeh", **s)
        assert np.abs(out[inside][..., :3] - ref[inside]).max() <= IN_PLACE_ATOL, (h, w)


#: A far background blurred by 11 px with a blurred near square (radius -3.7 px) in
#: front of it: 6 px and more inside the square, the background (0.8 against the
#: square's 0.1) shows by at most this (measured 0.0007 on 5.0; 0.058 without the
#: open share, with the jump rule alone).
HIDDEN_ATOL = 0.005
#: A far frame whose colour grows along x: within 12 px of the border, against the
#: core (which extends the frame by its edge pixels), mean over rows at most this
#: (measured 1.1e-4 on 5.0; the Blur node repeating each octave's edge texel instead,
#: as on 4.5 where nothing else can extend it, 0.0056).
BORDER_ATOL = 5e-4
BORDER_ATOL_45 = 0.01


def test_bokeh_group_occlusion_and_border_follow_the_core(nodes):
    from addon import compat
    from addon.core import dof

    api, run = nodes
    h, w = 96, 160
    camera = dict(focal_length=50.0, f_stop=0.25, focus_distance=2.0, max_blur=0.08)
    sockets = {"Focal Length": 50.0, "F-Stop": 0.25, "Focus Distance": 2.0,
               "Max Blur": 0.08, "Near Blur": 1.0}
    group = api.ensure_node_group("RTFX Z Defocus", width=w, quality="bokeh", near_blur=1.0,
                                  **camera)
    image = np.ones((h, w, 4), np.float32)
    image[..., :3] = 0.8
    depth = np.full((h, w), 1e10, np.float32)
    image[28:68, 50:110, :3] = 0.1
    depth[28:68, 50:110] = 1.5
    assert float(dof.signed_radius(depth, dof.EFFECT.settings(camera))[48, 80]) == \
        pytest.approx(-3.7, abs=0.1)
    out = run.run_group(group, {"Image": image, "Depth": depth, **sockets})
    assert np.abs(out[34:62, 56:104, :3] - 0.1).max() <= HIDDEN_ATOL
    # Past the frame the lens sees the frame's edge pixels continued, as in the core.
    ramp = np.ones((h, w, 4), np.float32)
    ramp[..., :3] = np.linspace(0.0, 1.0, w, dtype=np.float32)[None, :, None]
    far = np.full((h, w), 1e10, np.float32)
    out = run.run_group(group, {"Image": ramp, "Depth": far, **sockets})
    ref = dof.apply(ramp[..., :3], {"depth": far}, quality="bokeh", near_blur=1.0, **camera)
    assert np.abs(out[:, 40:52, :3] - ref[:, 40:52]).max() <= 1e-5  # a ramp stays a ramp
    err = np.abs(out[..., :3] - ref).mean(axis=(0, 2))
    border = max(err[:12].max(), err[-12:].max())
    assert border <= (BORDER_ATOL if compat.HAS_EXTEND else BORDER_ATOL_45)
