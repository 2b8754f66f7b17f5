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

from ..atomic import atomic_path, write_text

# group -> modules of this package, in print order. "core" needs only numpy.
GROUPS = {
    "core": ("glare", "dof", "water", "filters", "gloss"),
    "roofline": ("roofline",),
    "nodes": ("nodes",),
    "thin-lens": ("thin_lens",),
    "render": ("render",),
    "water-blender": ("water_blender",),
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
    from ..cli import UsageError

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


def write_report(rows, folder, *, title="RTFX speed and error"):
    """Write report.json, report.md and speed_vs_error.png into ``folder``."""
    os.makedirs(folder, exist_ok=True)
    info = machine()
    write_text(os.path.join(folder, "report.json"),
                  json.dumps({"machine": info, "rows": rows}, indent=1, default=float))
    md = f"# {title}\n\nMeasured on {info}.\n\n{table(rows)}\n"
    plot = plot_speed_error(rows, os.path.join(folder, "speed_vs_error.png"))
    if plot:
        md += f"\n![speed against error]({os.path.basename(plot)})\n"
    write_text(os.path.join(folder, "report.md"), md)
    return folder


def plot_speed_error(rows, path):
    """Scatter of time against PSNR (dB) for the rows measured against an exact
    reference: fast paths, references and Blender's nodes of each effect. Node
    group rows are left out: their PSNR is against the numpy core they rebuild
    (the table has it). Returns the path, or "" when nothing has a PSNR or
    matplotlib is missing."""
    points = [r for r in rows if "psnr_db" in r["error"] and r["seconds"] > 0
              and r["path"] != "node group"]
    if not points:
        return ""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return ""
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    for i, effect in enumerate(sorted({r["effect"] for r in points})):
        mine = [r for r in points if r["effect"] == effect]
        xs = [r["seconds"] for r in mine]
        ys = [min(r["error"]["psnr_db"], 99.0) for r in mine]
        ax.scatter(xs, ys, label=effect, color=f"C{i}")
        for r, x, y in zip(mine, xs, ys, strict=True):
            ax.annotate(r["path"], (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_xlabel("seconds per frame (log)")
    ax.set_ylabel("PSNR against the exact reference (dB)")
    ax.set_title("RTFX: speed against error")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp)
    finally:
        plt.close(fig)
    return path


def run(args):
    rows = run_modules(_modules(args.groups), quick=args.quick)
    print(f"\nMeasured on {machine()}.\n")
    print(table(rows))
    if args.output:
        print("report written to", write_report(rows, args.output))
    return 1 if any(r["path"] == "failed" for r in rows) else 0
