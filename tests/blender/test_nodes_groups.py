"""RTFX compositor node groups: built from their specs, run by the compositor on
saved images, and compared with the numpy core on the same input."""

import numpy as np
import pytest

pytestmark = [pytest.mark.blender, pytest.mark.compat]

#: Small, and even at every buffer level (glare buffer 16x32 and its halves, defocus
#: octaves): Blender places odd-sized buffers half a texel off (see nodes.specs.common).
H, W = 64, 128

#: The HDR-alpha groups are Math-node copies of the core: decoding is exact; encoded
#: values may differ by one 8-bit step where 255 * value is an exact tie (Blender's
#: Round goes half away from zero, numpy half to even), and rarely.
HDR_TOL = 1e-5
STEP_TOL = 1.0 / 255.0 + 1e-6
TIE_MEAN_TOL = 1e-4
#: Glare on 5.x: the core's passes node for node, float rounding only (relative to
#: the glare's peak). On 4.5 the Translate reads zero outside the buffer where the
#: core repeats the border texel, which dims the glow near the frame edges: there the
#: mean error is held to a fraction of the glare's mean instead.
GLARE_PEAK_REL = 1e-4
GLARE_MEAN_REL_45 = 0.1
GLARE_ENERGY_REL = 0.02


def _scene_image():
    """HDR highlights, hard edges and gradients; row 0 is the bottom row."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    img = np.ones((H, W, 4), np.float32)
    img[..., 0] = xx / W * 0.8
    img[..., 1] = yy / H * 0.5
    img[..., 2] = 0.2
    img[20:24, 32:36, :3] = 40.0
    img[40, 70, :3] = (200.0, 50.0, 10.0)
    img[10:44, 60:62, :3] = 3.0
    return img


@pytest.fixture
def nodes(bpy, empty_scene):
    from addon import api
    from addon.nodes import builder, run

    return api, builder, run


def test_hdr_alpha_encode_matches_core(nodes):
    from addon.core import hdr_alpha

    api, _, run = nodes
    img = _scene_image()
    out = run.run_group(api.ensure_node_group("RTFX HDR Alpha Encode"), {"Image": img},
                        output="Encoded")
    err = np.abs(out - hdr_alpha.encode(img))
    assert err.max() <= STEP_TOL
    assert err.mean() <= TIE_MEAN_TOL


def test_hdr_alpha_decode_matches_core(nodes):
    from addon.core import hdr_alpha

    api, _, run = nodes
    enc = hdr_alpha.encode(_scene_image(), scale=5.0)
    group = api.ensure_node_group("RTFX HDR Alpha Decode")
    out = run.run_group(group, {"Image": enc, "Scale": 5.0})
    assert np.abs(out[..., :3] - hdr_alpha.decode(enc, scale=5.0)).max() <= HDR_TOL


def test_hdr_alpha_encode_hard_inputs_are_finite(nodes):
    from addon.core import hdr_alpha

    api, _, run = nodes
    img = _scene_image()
    img[0, 0, 0], img[0, 1, 1], img[0, 2, 2], img[0, 3, 0] = np.nan, np.inf, -np.inf, 1e30
    out = run.run_group(api.ensure_node_group("RTFX HDR Alpha Encode"), {"Image": img},
                        output="Encoded")
    assert np.isfinite(out).all()
    assert np.abs(out - hdr_alpha.encode(img)).max() <= STEP_TOL


def _encoded_scene_image():
    """The scene image with the pixel Blender's PNG writer used to spoil: bytes
    [253, 197, 114, 29] (29 / 255 of the extra range at Scale 5 is 1.57x)."""
    img = _scene_image()
    factor = 1.0 + 5.0 * 29.0 / 255.0
    img[0, 0, :3] = np.array([253.0, 197.0, 114.0], np.float32) / 255.0 * factor
    return img


def test_hdr_alpha_encode_writes_its_bytes_to_a_real_png(nodes, bpy, tmp_path):
    """Encode's Image output rendered to an RGBA 8-bit PNG (Raw view) holds the core's
    bytes, read back raw: alpha straight, RGB neither un-premultiplied nor sRGB."""
    from addon import compat
    from addon.core import hdr_alpha, png

    api, _, run = nodes
    img = _encoded_scene_image()
    want = hdr_alpha.to_uint8(hdr_alpha.encode(img, scale=5.0))
    assert tuple(want[0, 0]) == (253, 197, 114, 29)
    with run.Scratch(W, H) as scratch:
        node = scratch.group(api.ensure_node_group("RTFX HDR Alpha Encode"),
                             {"Image": img, "Scale": 5.0})
        scratch.tree.links.new(node.outputs["Image"], compat.output_socket(scratch.tree))
        settings = scratch.scene.render.image_settings
        settings.file_format, settings.color_mode, settings.color_depth = "PNG", "RGBA", "8"
        scratch.scene.view_settings.view_transform = "Raw"
        scratch.scene.render.dither_intensity = 0.0
        path = str(tmp_path / "encoded.png")
        scratch.scene.render.filepath = path
        bpy.ops.render.render(write_still=True, scene=scratch.scene.name)
    got = png.read_rgba8(path)
    assert tuple(got[0, 0]) == (253, 197, 114, 29)
    steps = np.abs(got.astype(int) - want.astype(int))
    assert steps.max() <= 1 and (steps > 0).mean() <= TIE_MEAN_TOL * 255
    decoded = hdr_alpha.decode(got, scale=5.0)
    assert np.abs(decoded - hdr_alpha.decode(want, scale=5.0)).max() <= STEP_TOL * (1 + 5.0)


def test_hdr_alpha_decode_reads_a_real_png_as_written(nodes, tmp_path):
    """A PNG holding the core's bytes (alpha 0 with full colour, and alpha above 0),
    loaded with api.load_encoded_image and decoded by the group, is the core's decode."""
    from addon.core import hdr_alpha

    api, _, run = nodes
    enc = hdr_alpha.encode(_encoded_scene_image(), scale=5.0)
    path = hdr_alpha.save_png(tmp_path / "encoded.png", enc)
    image = api.load_encoded_image(str(path))
    with run.Scratch(W, H) as scratch:
        source = scratch.tree.nodes.new("CompositorNodeImage")
        source.image = image
        node = scratch.group(api.ensure_node_group("RTFX HDR Alpha Decode"), {"Scale": 5.0})
        scratch.tree.links.new(source.outputs["Image"], node.inputs["Image"])
        from addon import compat

        scratch.tree.links.new(node.outputs["Image"], compat.output_socket(scratch.tree))
        out, _ = scratch.render()
    want = hdr_alpha.decode(enc, scale=5.0)
    assert (enc[..., 3] == 0).mean() > 0.5 and (enc[..., 3] > 0).any()
    assert np.abs(out[..., :3] - want).max() <= HDR_TOL * want.max()


@pytest.mark.parametrize("streaks", [0, 4])
def test_glare_close_to_core(nodes, streaks):
    api, _, run = nodes
    _glare_matches_core(nodes, api.ensure_node_group("RTFX Glare", streaks=streaks), streaks)


@pytest.mark.parametrize("strength", [0.0, 2.5])
def test_streak_strength_is_the_cores(nodes, strength):
    api, _, _ = nodes
    _glare_matches_core(nodes, api.ensure_node_group("RTFX Glare"), 4, streak_strength=strength)


@pytest.mark.parametrize("streaks", [2, 6, 8])
def test_every_streaks_value_the_socket_allows_is_the_cores(nodes, streaks):
    """A group built for eight streaks takes every Streaks value of its socket's
    range: 8 lights eight full streaks, not eight-eighths of four."""
    from addon import compat

    api, _, _ = nodes
    group = api.ensure_node_group("RTFX Glare", streaks=8)
    sock = next(s for s in compat.interface_sockets(group, "INPUT") if s.name == "Streaks")
    assert (sock.min_value, sock.max_value) == (0, 8)
    _glare_matches_core(nodes, group, streaks)


def test_odd_streaks_give_a_full_star_of_that_many_directions(nodes):
    """The core takes even counts; the socket also allows odd ones, which light that
    many evenly spread streaks: the star carries the same energy as four streaks
    (each streak is normalised, the star is their mean), not a fraction of it."""
    api, _, run = nodes
    group = api.ensure_node_group("RTFX Glare")
    img = _scene_image()

    def star(n):
        inputs = {"Image": img, "Streaks": n, "Streak Angle": 10.0}
        glare = run.run_group(group, inputs, output="Glare")[..., :3]
        return glare - run.run_group(group, {**inputs, "Streaks": 0}, output="Glare")[..., :3]

    four, three = star(4), star(3)
    assert abs(three.sum() - four.sum()) <= 0.05 * four.sum()
    assert np.abs(three - four).sum() >= 0.1 * four.sum()  # other directions


def test_streaks_beyond_the_socket_range_clamp_to_it(nodes):
    from addon.core import glare

    api, _, run = nodes
    group = api.ensure_node_group("RTFX Glare", streaks=8)
    img = _scene_image()
    many = run.run_group(group, {"Image": img, "Streaks": 12}, output="Glare")[..., :3]
    none = run.run_group(group, {"Image": img, "Streaks": -3}, output="Glare")[..., :3]
    _, eight = glare.glare(img, streaks=8)
    _, zero = glare.glare(img, streaks=0)
    assert np.abs(many - eight).mean() <= 0.01 * eight.mean()
    assert np.abs(none - zero).mean() <= 0.01 * zero.mean()


def _glare_matches_core(nodes, group, streaks, image=None, **settings):
    from addon import compat
    from addon.core import glare

    _, _, run = nodes
    img = _scene_image() if image is None else image
    inputs = {glare.EFFECT.param(k).label: v for k, v in settings.items()
              if glare.EFFECT.param(k).socket}
    out = run.run_group(group, {"Image": img, "Streaks": streaks, **inputs},
                        output="Glare")[..., :3]
    _, ref = glare.glare(img, streaks=streaks, **settings)
    err = np.abs(out - ref)
    if compat.has_extend():
        assert err.max() <= GLARE_PEAK_REL * ref.max()
    else:
        assert err.mean() <= GLARE_MEAN_REL_45 * ref.mean()
    assert abs(out.sum() - ref.sum()) <= GLARE_ENERGY_REL * ref.sum()


def test_glare_composite_adds_strength_times_glare(nodes):
    api, _, run = nodes
    img = _scene_image()
    group = api.ensure_node_group("RTFX Glare", streaks=0)
    inputs = {"Image": img, "Streaks": 0, "Strength": 0.7}
    comp = run.run_group(group, inputs, output="Image")
    only = run.run_group(group, inputs, output="Glare")
    assert np.abs(comp[..., :3] - (img[..., :3] + 0.7 * only[..., :3])).max() <= 1e-3
    assert np.array_equal(comp[..., 3], img[..., 3])


def test_glare_hard_inputs_are_finite(nodes):
    api, _, run = nodes
    img = _scene_image()
    img[5, 5, 0], img[6, 6, 1], img[7, 7, 2], img[8, 8, :3] = np.nan, np.inf, -np.inf, 1e30
    weight = np.full((H, W), 0.5, np.float32)
    weight[3, 3], weight[4, 4] = np.nan, np.inf
    group = api.ensure_node_group("RTFX Glare", streaks=4)
    for inputs in ({"Image": img}, {"Image": img, "Glare Weight": weight},
                   {"Image": img, "Buffer Size": 0.01}, {"Image": img, "Buffer Size": 0.0}):
        out = run.run_group(group, inputs, output="Image")
        assert np.isfinite(out).all(), inputs.keys()


def test_glare_builds_the_streak_branches_its_streaks_ask_for(nodes):
    from addon import compat
    from addon.nodes.specs import glare

    api, _, _ = nodes

    def streak_passes(group):
        return sum(1 for n in group.nodes if getattr(n, "node_tree", None)
                   and n.node_tree.name == glare.STREAK_PASS)

    for streaks in (0, 2, 4, 8):
        group = api.ensure_node_group("RTFX Glare", streaks=streaks)
        assert streak_passes(group) == streaks * glare.core.STREAK_PASSES
        sock = next(s for s in compat.interface_sockets(group, "INPUT") if s.name == "Streaks")
        assert (sock.min_value, sock.max_value) == (0, streaks)


#: Frames whose glare buffer, glow start and levels have odd sides and ratios that
#: are no power of two, tiny frames, and every Buffer Size tier: the group computes
#: the core's sizes from the frame and its sockets, so one build per variant is
#: held to the same tolerance at all of them. ``start`` is how many times the core
#: halves the buffer before the glow (glow_start), so that the case is what it says.
GLARE_SIZES = [
    ((333, 197), {}, 0, False),                                    # buffer 83x49, levels 42x24, 21x12
    ((240, 135), {"glow_size": 0.25}, 1, True),                    # 60x34 -> start 30x17
    ((101, 77), {"buffer_size": 0.5, "streaks": 6, "streak_angle": 10.0}, 0, False),
    ((120, 68), {"buffer_size": 1.0, "glow_size": 0.25}, 2, True),  # 68 -> 34 -> 17 rows
    ((160, 120), {"buffer_size": 1.0, "glow_size": 0.25}, 3, True),  # 120 -> 60 -> 30 -> 15
    ((150, 90), {"buffer_size": 0.3}, 0, False),                   # 45x27, ratio 3.33
    ((97, 61), {"buffer_size": 0.1}, 0, True),                     # 10x6, tier of 18 taps
    ((5, 4), {"buffer_size": 0.5}, 0, True),                       # Blender's smallest frames
    ((4, 9), {"buffer_size": 1.0, "glow_size": 0.25}, 0, True),
]

#: On 4.5, where the glow is as wide as the buffer (``border`` above), the
#: Translate's zero outside loses light from everywhere: 3.5% (97x61) to 41% (4x9)
#: of the core's glare. There the group is held to be dimmer, never brighter, and
#: by less than half.
GLARE_BORDER_LOSS_45 = 0.5


@pytest.mark.parametrize("size, settings, start, border", GLARE_SIZES)
def test_glare_matches_core_at_any_frame_size(nodes, size, settings, start, border):
    from addon import compat
    from addon.core import glare as core
    from addon.core.image import buffer_size
    from addon.nodes.specs import glare

    api, _, run = nodes
    s = core.EFFECT.settings(settings)
    h0, _ = buffer_size(size[1], size[0], s["buffer_size"])
    assert glare._glow_start_steps(size[1], h0, s)[0] == start
    assert glare.not_exact(settings, size) == ""
    group = api.ensure_node_group("RTFX Glare", **settings)
    img = _sized_image(*size)
    if border and not compat.has_extend():
        inputs = {core.EFFECT.param(k).label: v for k, v in settings.items()}
        out = run.run_group(group, {"Image": img, **inputs}, output="Glare")[..., :3]
        want = core.glare(img, **s)[1].sum()
        assert (1 - GLARE_BORDER_LOSS_45) * want < out.sum() < want
        return
    rest = {k: v for k, v in settings.items() if k != "streaks"}
    _glare_matches_core(nodes, group, s["streaks"], image=img, **rest)


#: Where :func:`not_exact` names a reason the group really is off the core (beyond
#: its tolerance; 3e-4 of the peak with one halving short at 400x240): more
#: glow-start halvings than it unrolls, and a buffer side that single precision
#: rounds the other way (95 * 0.3 = 28.5 in double, 28.500001 in float32).
@pytest.mark.parametrize("size, settings, reason", [
    ((400, 240), {"buffer_size": 1.0, "glow_size": 0.25}, "halved 4 times"),
    ((190, 95), {"buffer_size": 0.3}, "rounds to 28 texels"),
])
def test_glare_is_off_the_core_where_not_exact_says_so(nodes, size, settings, reason):
    from addon import compat
    from addon.core import glare as core
    from addon.nodes.specs import glare

    if not compat.has_extend():
        pytest.skip("4.5's group is off the core at every size (zero outside the buffer)")
    api, _, run = nodes
    assert reason in glare.not_exact(settings, size)
    img = _sized_image(*size)
    s = core.EFFECT.settings(settings)
    group = api.ensure_node_group("RTFX Glare", **settings)
    inputs = {core.EFFECT.param(k).label: v for k, v in settings.items()}
    out = run.run_group(group, {"Image": img, **inputs}, output="Glare")[..., :3]
    _, ref = core.glare(img, **s)
    assert np.abs(out - ref).max() > GLARE_PEAK_REL * ref.max()


def _sized_image(width, height):
    """HDR spots (some a texel wide, some at the border) on gradients, any size."""
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    img = np.ones((height, width, 4), np.float32)
    img[..., 0] = xx / width * 0.8
    img[..., 1] = yy / height * 0.5
    img[..., 2] = 0.2
    for fy, fx, value in ((0.3, 0.2, 40.0), (0.7, 0.65, 200.0), (0.0, 0.95, 25.0)):
        y, x = int(fy * (height - 1)), int(fx * (width - 1))
        img[y: y + max(1, height // 20), x: x + 1, :3] = value
    return img


#: The filters are the core's formulas node for node; only float rounding differs
#: (4.5 reads zero outside the frame where 5.x repeats the border: interior only).
FILTER_TOL = 1e-3
EDGE_MARGIN = 4

FILTERS = [("RTFX Edges", "apply_edges", "EDGES"),
           ("RTFX Illustration", "apply_illustration", "ILLUSTRATION"),
           ("RTFX Camera", "apply_camera", "CAMERA"),
           ("RTFX Projector", "apply_projector", "PROJECTOR")]


def _filter_image():
    img = _scene_image()
    img[:, 70:, :3] = (0.0, 0.398, 0.0)  # green | magenta of equal luminance
    img[:, 100:, :3] = (1.0, 0.0, 1.0)
    return img


@pytest.mark.parametrize("name, fn, effect", FILTERS)
def test_filters_match_core(nodes, name, fn, effect):
    from addon.core import filters

    api, _, run = nodes
    eff = getattr(filters, effect)
    settings = {p.name: p.default for p in eff.params}
    for p in eff.params:  # wide enough to reach past one pixel
        if p.name in ("thickness", "jitter") or p.name.endswith("_offset"):
            settings[p.name] = p.default * 3
    inputs = {"Image": _filter_image()}
    inputs.update({p.label: settings[p.name] for p in eff.params})
    out = run.run_group(api.ensure_node_group(name), inputs)
    ref = getattr(filters, fn)(inputs["Image"], {}, **settings)
    m = EDGE_MARGIN
    err = np.abs(out[m:-m, m:-m, :3] - ref[m:-m, m:-m, :3])
    assert err.max() <= FILTER_TOL * max(1.0, float(np.abs(ref).max()))
    assert np.abs(out[m:-m, m:-m, :3] - inputs["Image"][m:-m, m:-m, :3]).max() > 0.05


@pytest.mark.parametrize("name, fn, effect", FILTERS)
def test_filters_hard_inputs_are_finite(nodes, name, fn, effect):
    api, _, run = nodes
    img = _filter_image()
    img[5, 5, 0], img[6, 6, 1], img[7, 7, 2], img[8, 8, :3] = np.nan, np.inf, -np.inf, 1e30
    out = run.run_group(api.ensure_node_group(name), {"Image": img})
    assert np.isfinite(out).all()


#: Z Defocus builds the core's levels (minimum-radius pyramid, weighted blur with the
#: weight in alpha, passes from the Soften filter and box blurs) node for node: on
#: 5.x it equals the core to float rounding, relative to the image's peak, at sizes
#: that stay even at every octave. 4.5 reads zero outside a magnified buffer (no
#: Extend) where the core repeats the border texel, darkening the frame's border.
DOF_PEAK_REL = 1e-5
DOF_MEAN_REL_45 = 0.01


def _dof_inputs():
    img = _scene_image()
    xx = np.arange(W, dtype=np.float32)[None, :]
    depth = np.broadcast_to(1.0 + 19.0 * xx / W, (H, W)).copy()
    depth[:, :8] = 1e10
    settings = dict(focal_length=50.0, f_stop=0.15, focus_distance=5.0, max_blur=0.05)
    sockets = {"Focal Length": 50.0, "F-Stop": 0.15, "Focus Distance": 5.0,
               "Max Blur": 0.05}
    return img, depth, settings, sockets


@pytest.mark.parametrize("near_blur, fit", [(0.0, "AUTO"), (0.5, "AUTO"), (0.0, "VERTICAL")])
def test_defocus_close_to_core(nodes, near_blur, fit):
    from addon import compat
    from addon.core import dof

    api, _, run = nodes
    img, depth, settings, sockets = _dof_inputs()
    if fit == "VERTICAL":  # the sensor spans the 64 rows instead of the 128 columns
        settings["sensor_width"] = sockets["Sensor Width"] = 18.0
    group = api.ensure_node_group("RTFX Z Defocus", width=W, near_blur=near_blur, **settings)
    extra = {"Near Blur": near_blur} if near_blur else {}
    extra["Sensor Fit"] = dof.SENSOR_FITS.index(fit)
    out = run.run_group(group, {"Image": img, "Depth": depth, **sockets, **extra})[..., :3]
    ref = dof.apply(img, {"depth": depth}, near_blur=near_blur, sensor_fit=fit,
                    **settings)[..., :3]
    err = np.abs(out - ref)
    blurred = np.abs(ref - img[..., :3]).mean()
    if compat.has_extend():
        assert err.max() <= DOF_PEAK_REL * np.abs(ref).max()
        assert err.mean() <= 1e-4 * blurred  # exact where blurring changes a lot
    else:
        assert err.mean() <= DOF_MEAN_REL_45 * np.abs(ref).mean()
        assert err.mean() <= 0.1 * blurred


def test_defocus_orthographic_camera_does_not_blur(nodes):
    from addon.core import dof

    api, _, run = nodes
    img, depth, settings, sockets = _dof_inputs()
    group = api.ensure_node_group("RTFX Z Defocus", width=W, **settings)
    out = run.run_group(group, {"Image": img, "Depth": depth, **sockets, "Orthographic": True})
    ref = dof.apply(img, {"depth": depth}, ortho=True, **settings)
    assert np.abs(ref[..., :3] - img[..., :3]).max() == 0.0
    assert np.abs(out[..., :3] - img[..., :3]).max() <= 1e-6 * np.abs(img).max()


def test_defocus_hard_inputs_are_finite(nodes):
    api, _, run = nodes
    img, depth, settings, sockets = _dof_inputs()
    img[5, 5, 0], img[6, 6, 1], img[8, 8, :3] = np.nan, np.inf, 1e30
    depth[10, 10], depth[11, 11], depth[12, 12], depth[13, 13] = 0.0, np.nan, -np.inf, np.inf
    group = api.ensure_node_group("RTFX Z Defocus", width=W, near_blur=0.5, **settings)
    for extra in ({}, {"Focus Distance": 0.0}, {"F-Stop": 1000.0}, {"Max Blur": 0.0},
                  {"Near Blur": 1.0, "Debug View": True}):
        out = run.run_group(group, {"Image": img, "Depth": depth, **sockets, **extra})
        assert np.isfinite(out).all(), extra


#: Resolution independence: the glare of one scene at 448x256 and 896x512, compared
#: after resampling the small one up, changes by this fraction of its L1 at most
#: (the numpy core itself: 0.085 between 480x270 and 960x540, 0.45 at 128x64, where
#: the glow is a texel or two; Blender's own Bloom changes by more than 100%, see
#: the node benchmark). Half of 960x540 keeps the test fast; the buffers stay even.
GLARE_RESOLUTION_L1 = 0.15
RES_H, RES_W = 256, 448


def _highlights(height, width):
    img = np.zeros((height, width, 4), np.float32)
    img[..., 3] = 1.0
    img[..., :3] = 0.1
    s = height // 16
    for fy, fx in ((0.25, 0.25), (0.5, 0.6), (0.75, 0.8)):
        y, x = int(fy * height), int(fx * width)
        img[y: y + s, x: x + s, :3] = 30.0
    return img


def test_glare_is_resolution_independent(nodes):
    from addon.core import image

    api, _, run = nodes
    group = api.ensure_node_group("RTFX Glare", streaks=4)
    h, w = RES_H, RES_W
    small = run.run_group(group, {"Image": _highlights(h, w)}, output="Glare")[..., :3]
    big = run.run_group(group, {"Image": _highlights(2 * h, 2 * w)}, output="Glare")[..., :3]
    up = image.resample(small, 2 * h, 2 * w)
    assert np.abs(big - up).sum() <= GLARE_RESOLUTION_L1 * np.abs(big).sum()


#: Z Defocus at two sizes: the group changes between them no more than the numpy core
#: does (it equals the core at sizes even at every octave), within this many dB.
DOF_RESOLUTION_SLACK_DB = 0.5


def test_defocus_is_as_resolution_independent_as_the_core(nodes):
    from addon.core import dof
    from addon.core.image import area_downsample
    from addon.dev.bench import dof as scenes

    api, _, run = nodes
    sockets = {"Focal Length": 50.0, "Sensor Width": 36.0, "F-Stop": 1.0,
               "Focus Distance": 5.0, "Max Blur": scenes.SETTINGS["max_blur"]}
    group = api.ensure_node_group("RTFX Z Defocus", width=512, **scenes.SETTINGS)
    change = {}
    for label in ("group", "core"):
        out = {}
        for h, w in ((128, 256), (256, 512)):
            image, depth = scenes.scene(h, w)
            if label == "group":
                out[w] = run.run_group(group, {"Image": image, "Depth": depth, **sockets})
            else:
                out[w] = dof.apply(image, {"depth": depth}, **scenes.SETTINGS)
            out[w] = out[w][..., :3]
        change[label] = scenes.psnr(area_downsample(out[512], 128, 256), out[256])
    assert change["group"] >= change["core"] - DOF_RESOLUTION_SLACK_DB
