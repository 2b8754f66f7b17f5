"""The benchmarks run (quick sizes) and produce well-formed rows and a report.

Timings are printed, never asserted; what is asserted is the shape of the rows and
the errors that the fast paths must keep against their references."""

import json
import math

import pytest

from addon.dev import bench

CORE_ROWS = bench.run_modules(bench.GROUPS["core"], quick=True, log=lambda *_: None)


def test_every_core_module_gives_rows_without_failures():
    modules = {r["module"] for r in CORE_ROWS}
    assert modules == set(bench.GROUPS["core"])
    assert not [r for r in CORE_ROWS if r["path"] == "failed"]


@pytest.mark.parametrize("row", CORE_ROWS, ids=lambda r: f"{r['effect']}/{r['path']}")
def test_rows_are_well_formed(row):
    assert set(bench.COLUMNS) <= set(row)
    assert math.isfinite(row["seconds"]) and row["seconds"] >= 0
    assert all(math.isfinite(v) for v in row["error"].values())


def test_fast_paths_beat_doing_nothing():
    # Each effect's fast path is closer to its reference than the unprocessed frame.
    dof = {r["path"]: r["error"] for r in CORE_ROWS if r["effect"] == "dof"}
    assert dof["fast"]["psnr_db"] > dof["none (sharp frame)"]["psnr_db"] + 3.0


def test_report_files(tmp_path):
    folder = bench.write_report(CORE_ROWS, str(tmp_path / "report"))
    data = json.loads((tmp_path / "report" / "report.json").read_text())
    assert len(data["rows"]) == len(CORE_ROWS) and "cores" in data["machine"]
    md = (tmp_path / "report" / "report.md").read_text()
    assert md.count("\n|") >= len(CORE_ROWS) + 1
    png = tmp_path / "report" / "speed_vs_error.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert folder == str(tmp_path / "report")


def test_a_failing_module_is_a_row_not_a_crash():
    rows = bench.run_modules(["no_such_module"], log=lambda *_: None)
    assert rows[0]["path"] == "failed" and "no_such_module" in rows[0]["note"]


def test_pareto_front_keeps_only_unbeaten_points():
    from addon.dev.bench import sweeps

    points = [(1.0, 30.0), (2.0, 29.0), (2.0, 35.0), (0.5, 20.0), (3.0, 35.0), (4.0, 40.0)]
    # (2, 29) loses to (1, 30); (3, 35) to (2, 35); the rest trade time for error.
    assert sweeps.pareto(points) == [3, 0, 2, 5]
    assert sweeps.pareto([(1.0, 5.0)]) == [0]


def test_sweep_rows_plots_and_budget_table(tmp_path):
    from addon.dev.bench import sweeps
    from addon.dev.bench.dof import scene

    image, depth = scene(36, 64)
    rows = sweeps.glare_rows(image, 1)
    dof_rows, refs = sweeps.dof_rows(image, depth, 1, blurs=(2,))
    rows += dof_rows
    assert set(refs) == {2}
    panels = {r["panel"] for r in rows}
    assert panels == {"glare", "dof, max blur 2 px"}
    assert len([r for r in rows if r["panel"] == "glare"]) == 1 + len(
        sweeps.BUFFER_SIZES) * len(sweeps.GLOW_PASSES)
    fast = {r["setting"]: r["error"]["psnr_db"] for r in dof_rows}
    assert fast["fast"] > fast["none (sharp)"]  # blurring beats doing nothing
    folder = bench.write_report(rows, str(tmp_path / "r"))
    for name in ("sweep_glare.png", "sweep_dof.png"):
        assert (tmp_path / "r" / name).read_bytes()[:4] == b"\x89PNG"
    budget = (tmp_path / "r" / "budget.md").read_text()
    assert "| glare |" in budget and "commit" in budget and folder
    md = (tmp_path / "r" / "report.md").read_text()
    assert "at commit" in md and "sweep_dof.png" in md
