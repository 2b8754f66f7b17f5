"""One look on every Blender: each group's mean on the reference frame of the
asset previews (night street in miniature, 128x128) against the numpy core, which is
the same on every version. CI runs this on 4.5, 5.0 and 5.3, so groups within
SAME_MEAN of the core on each agree with one another within twice that.

Where a version cannot: two Blender behaviours make the same nodes compute different
things (measured, and kept as strict expected failures, so a Blender that changes
either shows up here):

- Blender 4.5's Translate has no Extension option (only wrap): taps outside the
  buffer read zero where 5.x repeats the border texel. The glare's coarse glow
  levels reach the frame border, so bright lights near it glow less on 4.5 (0.35% of
  the mean with the reference frame's lamps 9 px from the top; 0.015% with every
  pixel within 16 px of the border at most white).
- Odd image sizes: Scale to a size that is not an exact ratio realises the image at
  a placement that differs per version (357 -> 178 px lands 1.0 source px off on 4.5
  and 5.0 and 0.5 px on 5.3; 201 -> 101 exact on 4.5 and 5.0, 1.5 px off on 5.3). The
  glare's buffer chain is even at every level only when the frame's height is a
  multiple of 16 (at Buffer Size 1/4): at 135 px the glare's mean differs by 2% between
  5.0 and 5.3.
"""

import numpy as np
import pytest

pytestmark = [pytest.mark.blender, pytest.mark.compat]

#: Relative difference of a group's mean from the core's on the same frame.
SAME_MEAN = 5e-4
SIZE = 128


def _frame(size=SIZE, *, calm_border=True):
    from addon.nodes import previews

    img, depth = previews.reference_frame(size)
    if calm_border:  # nothing above white within 16 px of the border (see above)
        band = np.ones(img.shape[:2], bool)
        band[16:-16, 16:-16] = False
        img[band, :3] = np.minimum(img[band, :3], 1.0)
    return img, depth


def _core(name, img):
    from addon.core import filters, glare, hdr_alpha

    if name == "RTFX Glare":
        return glare.glare(img)[0]
    if name == "RTFX HDR Alpha Encode":
        return hdr_alpha.encode(img)
    if name == "RTFX HDR Alpha Decode":
        return hdr_alpha.decode(hdr_alpha.encode(img))
    fn = {"RTFX Edges": "apply_edges", "RTFX Illustration": "apply_illustration",
          "RTFX Camera": "apply_camera", "RTFX Projector": "apply_projector"}[name]
    return getattr(filters, fn)(img, {})


def _group_mean(bpy, name, img, output="Image"):
    from addon import api
    from addon.core import hdr_alpha
    from addon.nodes import run

    source = hdr_alpha.encode(img) if name == "RTFX HDR Alpha Decode" else img
    out = run.run_group(api.ensure_node_group(name), {"Image": source}, output=output)
    return float(out[..., :3].astype(np.float64).mean())


@pytest.mark.parametrize("name", ["RTFX Glare", "RTFX Edges", "RTFX Illustration",
                                  "RTFX Camera", "RTFX Projector", "RTFX HDR Alpha Encode",
                                  "RTFX HDR Alpha Decode"])
def test_group_mean_is_the_cores_on_every_version(bpy, empty_scene, name):
    img, _ = _frame()
    output = "Encoded" if name == "RTFX HDR Alpha Encode" else "Image"
    got = _group_mean(bpy, name, img, output)
    want = float(np.asarray(_core(name, img))[..., :3].astype(np.float64).mean())
    assert abs(got - want) <= SAME_MEAN * want, (name, got, want)


def test_glare_near_the_border_on_4_5_reads_zero_outside(bpy, empty_scene):
    """Lamps 9 px from the border: 5.x holds the core's mean; 4.5 glows less there."""
    from addon import compat
    from addon.core import glare

    img, _ = _frame(calm_border=False)
    got = _group_mean(bpy, "RTFX Glare", img)
    want = float(glare.glare(img)[0][..., :3].astype(np.float64).mean())
    if compat.has_extend():
        assert abs(got - want) <= SAME_MEAN * want
    else:
        assert want * 0.99 < got < want * (1 - SAME_MEAN)  # dimmer, by less than 1%


def test_glare_at_an_odd_frame_height_agrees_with_the_core(bpy, empty_scene):
    """At 135 px (a 34-row buffer, levels of 17 and 8 rows) every version holds the
    core's mean: the group builds the core's sizes and resamples texel by texel."""
    from addon.core import glare

    img, _ = _frame(135)
    got = _group_mean(bpy, "RTFX Glare", img)
    want = float(glare.glare(img)[0][..., :3].astype(np.float64).mean())
    assert abs(got - want) <= SAME_MEAN * want
