"""The benchmarks run (quick sizes) and produce well-formed rows and a report.

Timings are printed, never asserted; what is asserted is the shape of the rows and
the errors that the fast paths must keep against their references."""

import json
import math

import pytest

from addon import bench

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
