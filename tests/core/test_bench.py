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


#: Least margin (dB) by which the bokeh quality beats the sharp frame on the small scene
#: at 2 px (measured 4.2 dB: the reference is a disc scatter, which bokeh renders).
BOKEH_OVER_SHARP_DB = 2.0
#: The z table holds the focus distance in an entry: at most this far (dB) from the exact
#: CoC (measured 0.0 dB here, where Max Blur clamps most of the frame; 0.3-0.5 dB at
#: 1920x1080, 8 and 32 px). The w table lost 2.8 dB here, 6.6-14.9 at 1920x1080.
TABLE_Z_DB = 1.0


def test_dof_panel_has_every_quality_and_blur_table():
    from addon.dev.bench import sweeps
    from addon.dev.bench.dof import scene

    image, depth = scene(36, 64)
    rows, _ = sweeps.dof_rows(image, depth, 1, blurs=(2,), slow_repeats=1)
    by = {r["setting"]: r for r in rows}
    assert set(by) == {"reference", "none (sharp)"} | {p[0] for p in sweeps.DOF_CORE_POINTS}
    for label, extra, _ in sweeps.DOF_CORE_POINTS:
        r = by[label]
        assert math.isfinite(r["error"]["psnr_db"]) and r["seconds"] > 0, label
        assert (r["face"], r["quality"]) == ("core", extra.get("quality", "fast")), label
        assert r["lookup"] == extra.get("blur_lookup", "exact"), label
    psnr = {k: r["error"]["psnr_db"] for k, r in by.items()}
    sharp = psnr["none (sharp)"]
    assert psnr["bokeh"] > sharp + BOKEH_OVER_SHARP_DB
    assert psnr["bokeh + near blur 1"] > sharp + BOKEH_OVER_SHARP_DB
    # table_z is the exact CoC to within an entry; table_w, in view depth, blurs the
    # far background too much: the talk's mistake costs accuracy.
    assert abs(psnr["fast, table_z"] - psnr["fast"]) < TABLE_Z_DB
    assert psnr["fast, table_w"] < psnr["fast, table_z"] - 1.0
    # Each kind of point is drawn apart: bokeh from fast, tables from the exact CoC,
    # node group from the core, RTFX from Blender.
    kinds = {sweeps.style(by[k]) for k in ("fast", "fast, table_w", "bokeh")}
    group = dict(by["fast"], face="node group", lookup="exact")
    blender = {"family": "blender", "setting": "Defocus", "quality": None}
    assert len(kinds | {sweeps.style(group), sweeps.style(blender)}) == 5


def test_budget_table_recommends_bokeh_on_the_front():
    from addon.dev.bench import sweeps

    panel, err = "dof, max blur 8 px", lambda db: {"psnr_db": db}
    rows = [sweeps._row(panel, "rtfx", "fast", 0.05, "1920x1080", err(39.0)),
            sweeps._row(panel, "rtfx", "bokeh", 1.2, "1920x1080", err(42.0), quality="bokeh"),
            sweeps._row(panel, "rtfx", "bokeh + near blur 1", 1.5, "1920x1080", err(41.9),
                        quality="bokeh"),
            sweeps._row(panel, "blender", "Defocus max blur 8", 6.0, "1920x1080", err(44.0))]
    lines = sweeps.budget_table(rows).splitlines()[2:]
    picks = [(line.split(" | ")[1], line.split(" | ")[2]) for line in lines]
    # The bokeh point beaten by the plain bokeh (slower and worse) is never picked.
    assert picks == [("100 ms", "RTFX fast"), ("3000 ms", "RTFX bokeh"),
                     ("10000 ms", "Blender Defocus max blur 8")]
