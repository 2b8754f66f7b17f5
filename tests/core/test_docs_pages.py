"""The effect pages under docs/effects: their settings tables are what the generator
makes from the parameter table, their links resolve, the modules point at pages that
exist, and nothing in the repository points at files outside it."""

import os
import re
import subprocess
import sys

import pytest

from addon.core import effects, params
from addon.dev import REPO, docs

PAGES = docs.pages(docs.DEFAULT_DIR)


def test_committed_tables_match_the_generator():
    stale = [os.path.basename(p) for p, (old, new) in docs.generate(docs.DEFAULT_DIR).items()
             if old != new]
    assert not stale, f"run python -m addon.dev.docs: stale tables in {stale}"


def test_every_effect_of_the_table_has_a_settings_block():
    text = "".join(open(p, encoding="utf-8").read() for p in PAGES)
    blocks = re.findall(r"<!-- settings: ([a-z0-9_]+) -->", text)
    assert sorted(blocks) == sorted(docs.tables())
    assert set(effects.REGISTRY.names()) < set(docs.tables())


def _row(effect, name):
    line = next(r for r in docs.table(effects.REGISTRY.effect(effect)).splitlines()
                if r.startswith(f"| `{name}` |"))
    return [c.strip() for c in line.split("|")[1:-1]]


def test_table_rows_come_from_the_parameter_rows():
    glare = effects.REGISTRY.effect("glare")
    table = docs.table(glare).splitlines()
    assert table[0].startswith("Settings of `glare` (Glare; node group `RTFX Glare`; passes: "
                               "the image, `glare_weight` when weight_source = `aov`)")
    rows = [r for r in table if r.startswith("| `")]
    assert [r.split("|")[1].strip() for r in rows] == [f"`{p.name}`" for p in glare.params]
    assert _row("glare", "streaks") == [
        "`streaks`", "Streaks", "int", "4", "0, 2, 4, 6, 8", "directions", "socket; structural",
        "Number of star streak directions (0: no streaks)"]
    assert _row("glare", "glow_passes")[6] == "structural"
    assert _row("glare", "afterimage")[6] == "not on the node"
    assert _row("dof", "debug_view")[2:5] == ["bool", "off", "on, off"]
    assert _row("dof", "table_far")[4:6] == ["0.002 to 1e10", "m"]
    assert docs._number(1e6) == "1e6" and docs._number(2.5e-7) == "2.5e-7"
    assert docs._number(0.0005) == "0.0005" and docs._number(-1e10) == "-1e10"
    assert _row("dof", "f_stop")[6] == "socket; from the camera's `dof.aperture_fstop`"
    assert _row("dof", "near_blur")[6] == "socket (when built with `near`); structural"
    assert "passes: the image, `depth`)" in docs.table(effects.REGISTRY.effect("dof"))


def test_a_table_without_node_group_has_no_node_column():
    reduced = next(t for t in effects.TABLES if t.name == "reduced")
    table = docs.table(reduced).splitlines()
    assert "no node group" in table[0] and "passes" not in table[0]
    assert table[2] == "| setting | label | type | default | range | unit | what it does |"
    assert all(r.count(" | ") == 6 for r in table if r.startswith("| `"))


def _page(tmp_path, name, text):
    (tmp_path / name).write_text(text, encoding="utf-8")


def _one_effect(name="demo"):
    row = params.Param("size", "float", 0.5, 0.0, 1.0, "fraction of frame width", "How big | wide")
    return {name: params.Effect(name=name, label="Demo", params=(row,), group="RTFX Demo")}


def test_generator_fills_a_block_and_keeps_the_rest(tmp_path):
    _page(tmp_path, "demo.md", "# Demo\n\nbefore\n<!-- settings: demo -->\nold\n<!-- end settings -->\nafter\n")
    (path, (old, new)), = docs.generate(tmp_path, _one_effect()).items()
    assert new.startswith("# Demo\n\nbefore\n<!-- settings: demo -->\nSettings of `demo`")
    assert new.endswith("<!-- end settings -->\nafter\n")
    assert ("| `size` | Size | float | 0.5 | 0.0 to 1.0 | fraction of frame width | socket | "
            "How big \\| wide |") in new
    assert "old" not in new
    # Applying it again changes nothing.
    _page(tmp_path, "demo.md", new)
    assert docs.generate(tmp_path, _one_effect())[path] == (new, new)


def test_generator_refuses_unknown_and_missing_effects(tmp_path):
    _page(tmp_path, "a.md", "<!-- settings: nosuch -->\n<!-- end settings -->\n")
    with pytest.raises(ValueError, match="a.md: settings block for unknown effect 'nosuch'"):
        docs.generate(tmp_path, _one_effect())
    _page(tmp_path, "a.md", "no blocks here\n")
    with pytest.raises(ValueError, match="no page has a settings block for demo"):
        docs.generate(tmp_path, _one_effect())


def test_check_mode_reports_stale_pages_and_writes_nothing(tmp_path):
    blocks = "".join(f"<!-- settings: {n} -->\n<!-- end settings -->\n" for n in docs.tables())
    _page(tmp_path, "all.md", blocks)
    cmd = [sys.executable, "-m", "addon.dev.docs", "-o", str(tmp_path)]
    check = subprocess.run(cmd + ["--check"], cwd=REPO, capture_output=True, text=True)
    assert check.returncode == 1 and "stale" in check.stderr
    assert (tmp_path / "all.md").read_text(encoding="utf-8") == blocks
    write = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    assert write.returncode == 0, write.stderr
    again = subprocess.run(cmd + ["--check"], cwd=REPO, capture_output=True, text=True)
    assert again.returncode == 0 and "up to date" in again.stdout
    bad = subprocess.run(cmd[:-1] + [str(tmp_path / "nope")], cwd=REPO, capture_output=True, text=True)
    assert bad.returncode == 2 and "not a folder" in bad.stderr


LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


#: Every Markdown page of the repository's docs: the effect pages, the other docs
#: pages, the READMEs.
MARKDOWN = PAGES + sorted(
    os.path.join(REPO, p) for p in ("README.md", "farm/README.md",
                                    *(f"docs/{n}" for n in os.listdir(os.path.join(REPO, "docs"))
                                      if n.endswith(".md"))))


@pytest.mark.parametrize("page", MARKDOWN, ids=lambda p: os.path.relpath(p, REPO))
def test_links_on_the_pages_resolve(page):
    text = open(page, encoding="utf-8").read()
    targets = [t for t in LINK.findall(text) if "://" not in t]
    assert targets or page not in PAGES or page.endswith("README.md")
    missing = [t for t in targets if not os.path.exists(os.path.join(os.path.dirname(page), t))]
    assert not missing, missing


def _tracked_text():
    listed = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True)
    if listed.returncode != 0:
        pytest.skip("not a git checkout: no list of the repository's files")
    files = listed.stdout.split()
    for name in files:
        if name.endswith((".py", ".md", ".toml", ".sh", ".txt", ".yaml", ".yml", ".js")):
            with open(os.path.join(REPO, name), encoding="utf-8", errors="replace") as f:
                yield name, f.read()


def test_module_docstrings_point_at_pages_that_exist():
    pointers = {}
    for name, text in _tracked_text():
        for page in re.findall(r"docs/effects/([a-z_]+\.md)", text):
            pointers.setdefault(page, name)
    assert pointers, "nothing points at docs/effects"
    names = {os.path.basename(p) for p in PAGES}
    assert not {p: f for p, f in pointers.items() if p not in names}


#: Files that live outside this repository, which nothing in it may point at.
OUTSIDE = re.compile(r"DESIGN\.md|cedec2002_|/work/|shared/seed|\.\./shared")


def test_nothing_points_at_files_outside_the_repository():
    found = [f"{name}: {m.group(0)}" for name, text in _tracked_text()
             if name != "tests/core/test_docs_pages.py" for m in OUTSIDE.finditer(text)]
    assert not found, found
