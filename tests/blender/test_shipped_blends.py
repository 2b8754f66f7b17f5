"""Every .blend the repository ships is saved by the oldest Blender RTFX supports
(the manifest's ``blender_version_min``): newer versions read older files fully,
while an older Blender opens a newer file only with a "written by newer Blender
binary, expect loss of data" warning. Each file is opened in a fresh process so
that what Blender prints while reading it can be checked."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.blender, pytest.mark.compat]

REPO = Path(__file__).resolve().parents[2]
SHIPPED = sorted(p.relative_to(REPO) for p in REPO.glob("example_blends/*.blend"))
OPEN = r"""
import sys, bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[-1], load_ui=False)
print("saved by", *bpy.data.version[:2])
"""
#: What Blender prints when a file does not read cleanly (newer file, missing data).
TROUBLE = re.compile(r"warning|error|newer|loss of data|missing", re.IGNORECASE)


def _oldest():
    text = (REPO / "blender_manifest.toml").read_text()
    major, minor = re.search(r'blender_version_min\s*=\s*"(\d+)\.(\d+)', text).groups()
    return int(major), int(minor)


def test_the_example_files_are_all_checked():
    assert {p.name for p in SHIPPED} >= {"night_street.blend", "water_pool.blend"}


@pytest.mark.parametrize("path", SHIPPED, ids=str)
def test_shipped_blend_is_saved_by_the_oldest_blender_and_opens_cleanly(bpy, path):
    proc = subprocess.run([sys.executable, "-c", OPEN, "--", str(REPO / path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-1500:]
    saved = re.search(r"saved by (\d+) (\d+)", proc.stdout)
    assert saved and tuple(map(int, saved.groups())) == _oldest(), (
        f"{path} was saved by Blender {saved and saved.groups()}; regenerate it with "
        f".venv/blender-4.5/bin/python {path.parent}/make_*.py")
    noise = [line for line in (proc.stdout + proc.stderr).splitlines() if TROUBLE.search(line)]
    assert noise == []
