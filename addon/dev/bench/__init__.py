"""Benchmarks: speed against error for every effect, printed as a table and written
as a report (``report.json``, ``report.md`` and a speed-against-error plot).

``python -m addon bench [GROUP ...] [--quick] [-o DIR]``. Each area is a module of
this package with ``run(quick=False) -> list[dict]``; a row has the keys ``effect``,
``path`` ("fast", "reference", "node group", "blender: ..."), ``seconds`` (median),
``size``, ``error`` (metric -> value against the exact reference) and ``note``.
Figures are measurements on the machine that runs them, not asserted timings.
"""

import importlib
import json
import os
import platform
import sys
import time

from ...util.atomic import write_text
from .measure import save_figure

# group -> modules of this package, in print order. "core" needs only numpy.
GROUPS = {
    "core": ("glare", "dof", "water", "filters", "gloss", "haze"),
    "roofline": ("roofline",),
    "sweeps": ("sweeps",),
    "nodes": ("nodes",),
    "thin-lens": ("thin_lens",),
    "render": ("render",),
    "water-blender": ("water_blender",),
    "reduced": ("reduced",),
    "water-reflection": ("reflection",),
}
COLUMNS = ("effect", "path", "size", "seconds", "error", "note")


def add_arguments(parser):
    parser.add_argument(
        "groups",
        nargs="*",
        default=["core"],
        metavar="GROUP",
        help="what to measure: " + ", ".join(GROUPS) + " or all (default: core)",
    )
    parser.add_argument("--quick", action="store_true", help="small sizes, a few seconds")
    parser.add_argument("-o", "--output", default="", help="folder for report.json/.md and plots")


def _modules(groups):
    from ...cli import UsageError

    names = list(GROUPS) if "all" in groups else groups
    for g in names:
        if g not in GROUPS:
            raise UsageError(f"bench: unknown group {g!r} (known: {', '.join(GROUPS)}, all)")
    return [m for g in names for m in GROUPS[g]]


def run_modules(modules, *, quick=False, log=print):
    """Run the named bench modules and return all their rows, each tagged with its
    module. A module that fails is reported as a row with the error in ``note``."""
    rows = []
    for name in modules:
        started = time.perf_counter()
        try:
            module = importlib.import_module(f"{__package__}.{name}")
            got = module.run(quick=quick)
        except Exception as exc:  # a benchmark failing must not hide the others
            got = [dict(effect=name, path="failed", seconds=float("nan"), size="",
                        error={}, note=f"{type(exc).__name__}: {exc}")]
        for row in got:
            row.setdefault("note", "")
            row.setdefault("error", {})
            row["module"] = name
        rows.extend(got)
        log(f"bench {name}: {len(got)} rows in {time.perf_counter() - started:.1f} s")
    return rows


def _fmt_error(error):
    return ", ".join(f"{k} {v:.4g}" for k, v in error.items()) if error else ""


def table(rows):
    """The rows as a Markdown table."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        cells = [r["effect"], r["path"], r.get("size", ""), f"{r['seconds']:.4f}",
                 _fmt_error(r["error"]), r["note"]]
        lines.append("| " + " | ".join(str(c).replace("|", "/") for c in cells) + " |")
    return "\n".join(lines)


def machine():
    """One line naming the machine and software the figures come from."""
    import numpy

    bits = [platform.machine(), f"{os.cpu_count()} cores", f"Python {platform.python_version()}",
            f"numpy {numpy.__version__}"]
    if "bpy" in sys.modules:
        bits.append(f"Blender {sys.modules['bpy'].app.version_string}")
    return ", ".join(bits)


def header():
    """The report's first line: date (UTC), commit and machine."""
    when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    return (f"Measured {when} at commit {commit()} on {machine()}, a machine shared with "
            "other work: every figure is a median of fresh runs in one process, and ratios "
            "(copies, speed-ups, costs beyond a pass-through) are of runs interleaved with "
            "their baseline, which a busy spell slows alike.")


def commit():
    """The source tree's git commit (short), with ``+changes`` when it has local edits;
    ``unknown`` outside a git checkout."""
    import subprocess

    from .. import REPO as root
    try:
        rev = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=10, check=True).stdout
        dirty = subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev.strip() + (" +changes" if dirty.strip() else "")


def write_report(rows, folder, *, title="RTFX speed and error"):
    """Write report.json, report.md and speed_vs_error.png into ``folder``; with
    sweep rows (:mod:`addon.dev.bench.sweeps`) also ``sweep_<effect>.png`` and
    ``budget.md``."""
    from . import sweeps

    os.makedirs(folder, exist_ok=True)
    info = header()
    write_text(os.path.join(folder, "report.json"),
                  json.dumps({"machine": machine(), "header": info, "rows": rows}, indent=1,
                             default=float))
    md = f"# {title}\n\n{info}\n\n{table(rows)}\n"
    plot = plot_speed_error(rows, os.path.join(folder, "speed_vs_error.png"))
    if plot:
        md += f"\n![speed against error]({os.path.basename(plot)})\n"
    if any("panel" in r for r in rows):
        for path in sweeps.plot(rows, folder):
            md += f"\n![{os.path.basename(path)}]({os.path.basename(path)})\n"
        budget = (f"# Which setting for which budget\n\n{info}\n\n"
                  "For each plot panel and time budget per 1920x1080 frame, the most accurate "
                  "setting measured within it (from the sweeps; PSNR against the panel's "
                  "reference, see the report).\n\n" + sweeps.budget_table(rows) + "\n")
        write_text(os.path.join(folder, "budget.md"), budget)
        md += "\nWhich setting for which budget: [budget.md](budget.md).\n"
    write_text(os.path.join(folder, "report.md"), md)
    return folder


def plot_speed_error(rows, path):
    """Time against PSNR (dB), one panel per effect, for the rows measured against an
    exact reference (each panel has one reference: never two on one axis): fast
    paths, references and Blender's nodes of each effect. Node group rows are left
    out: their PSNR is against the numpy core they rebuild (the table has it), and so
    are sweep rows (their own plots). Returns the path, or "" when nothing has a
    PSNR or matplotlib is missing."""
    points = [r for r in rows if "psnr_db" in r["error"] and r["seconds"] > 0
              and r["path"] != "node group" and "panel" not in r]
    if not points:
        return ""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return ""
    effects = sorted({r["effect"] for r in points})
    fig, axes = plt.subplots(1, len(effects), figsize=(4.6 * len(effects), 4.2), dpi=100,
                             squeeze=False)
    for i, (ax, effect) in enumerate(zip(axes[0], effects, strict=True)):
        mine = [r for r in points if r["effect"] == effect]
        xs = [r["seconds"] for r in mine]
        ys = [min(r["error"]["psnr_db"], 99.0) for r in mine]
        ax.scatter(xs, ys, color=f"C{i}")
        for r, x, y in zip(mine, xs, ys, strict=True):
            ax.annotate(r["path"], (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_xlabel("seconds per frame (log)")
        ax.set_ylabel("PSNR (dB) against " + ("a Cycles thin lens" if "Cycles" in effect
                                               else "the exact reference"))
        ax.set_title(effect, fontsize=10)
        ax.grid(True, alpha=0.3)
    return save_figure(fig, path)


def run(args):
    rows = run_modules(_modules(args.groups), quick=args.quick)
    print(f"\n{header()}\n")
    print(table(rows))
    if args.output:
        print("report written to", write_report(rows, args.output))
    return 1 if any(r["path"] == "failed" for r in rows) else 0
