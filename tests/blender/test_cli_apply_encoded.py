"""``apply`` on an RGBA8 luminance-in-alpha PNG: with glare's weight from the image
alpha, the file is read as its raw bytes (alpha straight, RGB as stored), so the
command line computes what the core computes on the encoding itself."""

import numpy as np
import pytest

from tests.blender._cli_scene import rtfx

pytestmark = [pytest.mark.blender, pytest.mark.compat]

#: Float EXR output of the same numpy core on the same values: rounding only.
TOL = 1e-5


def _hdr():
    h, w = 36, 64
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    img = np.ones((h, w, 4), np.float32)
    img[..., 0], img[..., 1], img[..., 2] = x / w, y / h, 0.3
    img[10:14, 20:24, :3] = (5.0, 4.0, 2.0)  # above white: alpha carries the excess
    img[25, 40, :3] = (1.3 * 253 / 255, 1.3 * 197 / 255, 1.3 * 114 / 255)
    return img


def test_apply_reads_an_encoded_png_as_raw_bytes(bpy, tmp_path):
    from addon.core import hdr_alpha, pipeline
    from addon.passes.read import load_pixels

    enc = hdr_alpha.encode(_hdr())
    path = hdr_alpha.save_png(tmp_path / "encoded.png", enc)
    out = tmp_path / "glare.exr"
    look = ["--effects", "glare", "--set", "glare.weight_source=alpha",
            "--set", "glare.streaks=0", "--set", "glare.alpha_scale=5"]
    proc = rtfx("apply", path, "-o", out, *look)
    assert proc.returncode == 0, proc.stderr[-1500:]
    got = load_pixels(str(out))[..., :3]
    chain = [("glare", {"weight_source": "alpha", "streaks": 0, "alpha_scale": 5.0})]
    want = pipeline.run(chain, {"image": enc})[..., :3]
    assert np.abs(got - want).max() <= TOL * max(1.0, float(want.max()))
    # Read as a picture (sRGB decoded, alpha premultiplied away) it would glare otherwise.
    as_picture = pipeline.run(chain, {"image": load_pixels(str(path))})[..., :3]
    assert np.abs(as_picture - want).mean() > 100 * TOL
