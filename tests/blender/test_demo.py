"""The main job end to end at a tiny size: every picture and the report are written."""

import json
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.blender

REPO = __file__.rsplit("/tests/", 1)[0]
PICTURES = ["night_street_plain.png", "night_street_rtfx.png", "night_street_before_after.png",
            "water_pool.png"] + [f"effects/{n}.png" for n in (
                "dof", "dof_debug", "glare", "edges", "illustration", "camera", "projector")]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    proc = subprocess.run([sys.executable, "-m", "addon", "demo", "--quick", "--no-build",
                           "-o", str(out)], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (out / "stdout.txt").write_text(proc.stdout)
    return out


def _png(path):
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"), np.float32) / 255.0


def test_every_picture_is_written_at_the_render_size(demo):
    for name in PICTURES:
        w, h = (160 * 2 + 4, 90) if "before_after" in name else (160, 90)
        assert _png(demo / name).shape == (h, w, 3), name
    assert not list(demo.rglob(".rtfx-tmp-*"))


CHANGED_MEAN = 1e-4  # edges at 160x90 touch few pixels; the others change far more
CHANGED_MAX = 0.05


def test_effects_change_the_picture(demo):
    plain = _png(demo / "night_street_plain.png")
    for name in PICTURES[1:2] + PICTURES[4:]:
        diff = np.abs(_png(demo / name) - plain)
        assert diff.mean() > CHANGED_MEAN and diff.max() > CHANGED_MAX, name


def test_report_has_rows_and_a_plot(demo):
    data = json.loads((demo / "report" / "report.json").read_text())
    assert {r["module"] for r in data["rows"]} >= {"glare", "dof", "water", "filters"}
    assert (demo / "report" / "speed_vs_error.png").stat().st_size > 1000


def test_the_job_ends_saying_where_everything_is(demo):
    tail = (demo / "stdout.txt").read_text().split("demo: done in", 1)[1].splitlines()
    listed = {line.strip() for line in tail}
    assert set(PICTURES) <= listed
    assert any(line.endswith(str(demo / "report" / "report.md")) for line in tail)
    assert any("python -m addon bench all" in line for line in tail)
    data = json.loads((demo / "report" / "report.json").read_text())
    # The demo's report is the core's alone; the node groups are `bench all`'s.
    from addon.dev import bench

    assert {r["module"] for r in data["rows"]} == set(bench.GROUPS["core"])
