"""The node benchmark: its reference trees compute what they claim, and a quick run
reports every row with its ratio to the built-in measured in the same run."""

import numpy as np
import pytest

pytestmark = [pytest.mark.blender, pytest.mark.compat]

#: The glare group's fixed part (no glow, no streaks) is the bright pass area-averaged
#: into the buffer and magnified back: it keeps the bright pass's energy up to the
#: clamped border of the magnification.
FIXED_PART_ENERGY_REL = 0.02


@pytest.fixture
def bench(bpy, empty_scene):
    from addon.dev.bench import nodes

    return nodes


def test_edge_taps_tree_sums_four_bilinear_samples(bench):
    from addon.nodes import builder, run

    h, w, offset = 16, 32, 2.4
    img = np.zeros((h, w, 4), np.float32)
    x = np.arange(w, dtype=np.float32)
    img[..., 0] = (x * x)[None, :]
    img[..., 1] = np.arange(h, dtype=np.float32)[:, None]
    img[..., 3] = 1.0
    out = run.run_group(builder.ensure(bench._edge_taps_spec(offset)), {"Image": img})

    def bilinear(v, at):
        i = np.floor(at).astype(int)
        f = at - i
        return (1 - f) * v[np.clip(i, 0, len(v) - 1)] + f * v[np.clip(i + 1, 0, len(v) - 1)]

    inner = slice(4, w - 4)
    red = img[0, :, 0]
    want = bilinear(red, x + offset) + bilinear(red, x - offset) + 2 * red
    assert np.allclose(out[8, inner, 0], want[inner], rtol=1e-5)
    # Green varies along y only: the x pair leaves it, the y pair averages to it.
    assert np.allclose(out[4:12, inner, 1], 4 * img[4:12, inner, 1], rtol=1e-5)


def test_glare_fixed_part_keeps_the_bright_energy(bench):
    from addon.core import glare
    from addon.nodes import builder, run
    from addon.nodes.specs import glare as spec

    h, w = 64, 128
    img = np.full((h, w, 4), 0.2, np.float32)
    img[20:28, 40:56, :3] = 30.0
    group = builder.ensure(spec.fixed_part_spec())
    out = run.run_group(group, {"Image": img}, output="Glare")[..., :3]
    bright = glare.bright(img)
    assert np.isfinite(out).all()
    assert abs(out.sum() / bright.sum() - 1.0) <= FIXED_PART_ENERGY_REL


def test_quick_run_reports_every_row_with_ratios(bench):
    rows = bench.run(quick=True)
    paths = {(r["effect"], r["path"]) for r in rows}
    for want in (("glare", "node group"), ("glare", "fixed part"),
                 ("glare", "blender: Glare Bloom High"), ("dof", "node group"),
                 ("edges", "fixed part"), ("edges", "blender: Filter Sobel")):
        assert want in paths
    assert all(np.isfinite(r["seconds"]) and r["seconds"] >= 0 for r in rows)
    groups = {r["effect"]: r for r in rows if r["path"] == "node group"}
    assert "Bloom High (target <= 0.25x)" in groups["glare"]["note"]
    assert "of Defocus (target <= 1/30)" in groups["dof"]["note"]
    assert "Filter Sobel (target <= 3x)" in groups["edges"]["note"]
    # Every group equals the numpy core closely (relative to the image's peak).
    for effect in ("glare", "edges", "illustration", "camera", "projector"):
        assert groups[effect]["error"]["psnr_db"] > 40.0, effect


#: The node group rebuilds the numpy fast quality: its PSNR against the sweep's exact
#: reference is within this many dB of the core's (measured 1e-4 dB on 64x36 at 2 px,
#: 0.5 dB at 2 px and 0.7 at 4 px on 240x135).
GROUP_VS_CORE_DB = 1.5


def test_sweep_node_group_points_beside_the_core(bench):
    from addon.dev.bench import sweeps
    from addon.dev.bench.dof import scene

    image, depth = scene(36, 64)
    core, refs = sweeps.dof_rows(image, depth, 1, blurs=(2,), slow_repeats=1)
    rows = sweeps._group_dof_rows(image, depth, refs, 1)
    assert [(r["panel"], r["face"], r["quality"]) for r in rows] == [
        ("dof, max blur 2 px", "node group", "fast")]
    group = rows[0]["error"]["psnr_db"]
    fast = next(r for r in core if r["setting"] == "fast")["error"]["psnr_db"]
    sharp = next(r for r in core if r["setting"] == "none (sharp)")["error"]["psnr_db"]
    assert np.isfinite(group) and rows[0]["seconds"] >= 0
    assert abs(group - fast) < GROUP_VS_CORE_DB and group > sharp
