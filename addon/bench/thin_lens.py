"""Depth of field against the truth a renderer gives: the pinhole frame and its Z
pass through RTFX and through Blender's Defocus node, beside Cycles rendering the same
frame through a real thin lens (see :func:`addon.bench.dof.thin_lens_rows`). Needs bpy;
renders with Cycles on the CPU (minutes at 640x360)."""

import tempfile

from .dof import thin_lens_rows


def run(quick=False):
    size = dict(width=160, height=90, pinhole_samples=8, lens_samples=32, blur_max_px=8) if (
        quick) else {}
    with tempfile.TemporaryDirectory(prefix="rtfx-thin-lens-") as folder:
        rows = thin_lens_rows(folder, **size)
    for row in rows:
        row["effect"] = "dof vs Cycles lens"
    return rows
