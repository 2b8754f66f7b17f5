"""``presets list / check / show`` without Blender: what they print, exit codes, the
path of the first problem in a bad file, and that a preset is only ever data."""

import argparse
import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from addon import cli, presets
from addon.presets import cli_presets

REPO = Path(__file__).resolve().parents[2]
SHIPPED = presets.library()

#: Text that would do something if anything evaluated it.
PAYLOAD = "__import__('os').system('touch {sentinel}')"


def main(argv):
    """``rtfx presets ARGV`` as :func:`addon.cli.main` runs it, with only this
    subcommand loaded (the others may need Blender to import)."""
    parser = Parser(prog="rtfx presets")
    cli_presets.add_arguments(parser)
    try:
        return int(cli_presets.run(parser.parse_args(argv)) or 0)
    except cli.UsageError as exc:
        print(f"rtfx: error: {exc}", file=sys.stderr)
        return 2


class Parser(argparse.ArgumentParser):
    def error(self, message):
        raise cli.UsageError(message)


def rtfx(capsys, *args):
    status = main([str(a) for a in args])
    out = capsys.readouterr()
    return status, out.out, out.err


def write(path, data):
    path.write_text(data if isinstance(data, str) else json.dumps(data), encoding="utf-8")
    return path


def look(**over):
    data = {
        "rtfx_preset": 1,
        "name": "Test look",
        "chain": [{"effect": "glare", "settings": {"strength": 0.5}}],
    }
    data.update(over)
    return data


# --- list ----------------------------------------------------------------------------


def test_list_names_every_shipped_preset_with_its_title_and_effects(capsys):
    status, out, err = rtfx(capsys, "list")
    assert status == 0, err
    lines = out.splitlines()
    assert [ln.split(":")[0] for ln in lines] == SHIPPED and len(SHIPPED) >= 3
    night = next(ln for ln in lines if ln.startswith("night_rain_city:"))
    assert "Night rain city (dof, glare)" in night
    assert presets.library_path("night_rain_city") in night


def test_list_a_folder_marks_bad_files_and_ignores_other_files(capsys, tmp_path):
    write(tmp_path / "good.json", look(name="Mine"))
    write(tmp_path / "bad.json", look(chain=[{"effect": "bloom"}]))
    write(tmp_path / "notes.txt", "not a preset")
    (tmp_path / "folder.json").mkdir()
    status, out, err = rtfx(capsys, "list", tmp_path)
    assert status == 0, err
    rows = {ln.split(":")[0]: ln for ln in out.splitlines()}
    assert set(rows) == {*SHIPPED, "good", "bad"}
    assert "Mine (glare)" in rows["good"]
    assert "INVALID" in rows["bad"] and "chain[0].effect" in rows["bad"]
    assert str(tmp_path / "bad.json") in rows["bad"]


def test_list_a_missing_folder_is_a_usage_error(capsys, tmp_path):
    status, out, err = rtfx(capsys, "list", tmp_path / "nowhere")
    assert status == 2 and "no such folder" in err and out == ""


# --- check ---------------------------------------------------------------------------


def test_check_accepts_the_shipped_presets_by_name_and_path(capsys):
    status, out, err = rtfx(capsys, "check", *SHIPPED, presets.library_path(SHIPPED[0]))
    assert status == 0, err
    assert len(out.splitlines()) == len(SHIPPED) + 1
    assert all(": ok: " in ln for ln in out.splitlines())


@pytest.mark.parametrize(
    "content, named",
    [
        (look(chain=[{"effect": "glare", "settings": {"strength": -1}}]),
         "chain[0].settings.strength: must be in"),
        (look(chain=[{"effect": "glare", "settings": {"streaks": 2.5}}]),
         "chain[0].settings.streaks: expected a whole number"),
        (look(chain=[{"effect": "glare"}, {"effect": "dof", "enabled": "yes"}]),
         "chain[1].enabled: expected true or false"),
        (look(extra=1), "preset: unknown key 'extra'"),
        (look(rtfx_preset=99), "format version 99 is newer"),
        ('{"rtfx_preset": 1, "name": "x", "chain": [], "name": "y"}', "duplicate key 'name'"),
        ('{"rtfx_preset": 1, "name": "x", "chain": [{"effect": "glare", '
         '"settings": {"strength": NaN}}]}', "NaN is not allowed"),
        ("{'rtfx_preset': 1}", "not valid JSON"),
        ("", "not valid JSON"),
    ],
)
def test_check_names_the_file_and_the_path_of_the_problem(capsys, tmp_path, content, named):
    bad = write(tmp_path / "bad.json", content)
    status, out, err = rtfx(capsys, "check", bad)
    assert status == 2
    assert f"{bad}: " in err and named in err
    assert "1 of 1 preset files are invalid" in err and out == ""


def test_check_reports_every_file_and_fails_if_any_is_bad(capsys, tmp_path):
    good = write(tmp_path / "good.json", look())
    bad = write(tmp_path / "bad.json", look(chain="glare"))
    binary = tmp_path / "image.json"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    status, out, err = rtfx(capsys, "check", good, bad, binary, tmp_path / "missing.json")
    assert status == 2
    assert out.splitlines() == [f"{good}: ok: Test look (glare)"]
    assert "chain: expected a list, got text" in err
    assert f"{binary}: not UTF-8 text" in err
    assert f"{tmp_path / 'missing.json'}: cannot read the preset" in err
    assert "3 of 4 preset files are invalid" in err


def test_check_refuses_an_oversized_file_without_parsing_it(capsys, tmp_path):
    big = tmp_path / "big.json"
    big.write_text(" " * (presets.MAX_BYTES + 1) + "{}", encoding="utf-8")
    status, _, err = rtfx(capsys, "check", big)
    assert status == 2 and f"larger than {presets.MAX_BYTES} bytes" in err


# --- show ----------------------------------------------------------------------------


def _settings_lines(out):
    return {ln.split("=")[0].strip(): ln for ln in out.splitlines() if " = " in ln}


def test_show_prints_the_chain_every_setting_and_the_needed_passes(capsys):
    status, out, err = rtfx(capsys, "show", "night_rain_city")
    assert status == 0, err
    lines = out.splitlines()
    assert lines[0] == "name: Night rain city"
    assert "  0. dof: Depth of Field" in lines and "  1. glare: Glare" in lines
    rows = _settings_lines(out)
    assert rows["max_blur"].split("=")[1].split()[0] == "0.006" and "(default)" not in rows["max_blur"]
    assert rows["focal_length"].endswith("(default)")  # not in the file: the table's default
    assert rows["weight_source"].split("=")[1].strip() == '"image"'
    passes = lines[lines.index("passes:") + 1 :]
    assert [p.split(":")[0].strip() for p in passes] == ["image", "depth"]


def test_show_leaves_disabled_effects_out_of_the_passes(capsys, tmp_path):
    path = write(tmp_path / "aov.json", look(chain=[
        {"effect": "glare", "settings": {"weight_source": "aov"}},
        {"effect": "dof", "enabled": False},
    ]))
    status, out, err = rtfx(capsys, "show", path)
    assert status == 0, err
    assert "  1. dof: Depth of Field (disabled)" in out.splitlines()
    passes = out.splitlines()[out.splitlines().index("passes:") + 1 :]
    assert [p.split(":")[0].strip() for p in passes] == ["image", "glare_weight"]
    assert "weight_source" in passes[1]


def test_show_of_a_bad_file_is_a_usage_error(capsys, tmp_path):
    status, out, err = rtfx(capsys, "show", write(tmp_path / "x.json", look(name="")))
    assert status == 2 and "name: must not be empty" in err and out == ""
    status, _, err = rtfx(capsys, "show", "no_such_look")
    assert status == 2 and "no_such_look" in err


# --- presets are data ----------------------------------------------------------------


def test_code_in_text_fields_stays_text(capsys, tmp_path):
    sentinel = tmp_path / "ran"
    payload = PAYLOAD.format(sentinel=sentinel)
    path = write(tmp_path / "sly.json", look(name=payload, description=payload))
    assert presets.load_preset(path)["name"] == payload
    for action in ("check", "show", "list"):
        status, out, err = rtfx(capsys, action, path if action != "list" else tmp_path)
        assert status == 0, err
        assert payload in out
    assert not sentinel.exists()


@pytest.mark.parametrize(
    "data, named",
    [
        (look(chain=[{"effect": PAYLOAD}]), "chain[0].effect: unknown effect"),
        (look(chain=[{"effect": "glare", "settings": {"weight_source": PAYLOAD}}]),
         "chain[0].settings.weight_source"),
        (look(chain=[{"effect": "glare", "settings": {PAYLOAD: 1}}]),
         "chain[0].settings: unknown setting"),
        (look(chain=[{"effect": "glare", "settings": {"strength": PAYLOAD}}]),
         "chain[0].settings.strength: expected a number"),
        (look(__class__="os.system", __reduce__=[PAYLOAD]), "unknown key '__class__'"),
        (look(rtfx_preset=PAYLOAD), "expected a format version"),
    ],
)
def test_code_where_a_value_belongs_is_refused(capsys, tmp_path, data, named):
    sentinel = tmp_path / "ran"
    text = json.dumps(data).replace("{sentinel}", str(sentinel))
    status, _, err = rtfx(capsys, "check", write(tmp_path / "sly.json", text))
    assert status == 2 and named in err
    assert not sentinel.exists()


def test_the_preset_modules_evaluate_nothing():
    # Reading a preset must never reach an evaluator, a loader of code or objects.
    banned_calls = {"eval", "exec", "compile", "__import__", "import_module", "literal_eval"}
    banned_modules = {"pickle", "marshal", "shelve", "yaml", "importlib", "runpy", "dill"}
    found = []
    for name in ("schema.py", "files.py", "cli_presets.py"):
        path = REPO / "addon" / "presets" / name
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Call):
                fn = node.func
                called = fn.id if isinstance(fn, ast.Name) else getattr(fn, "attr", "")
                if called in banned_calls:
                    found.append(f"{name}:{node.lineno} {called}()")
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                modules = [a.name for a in node.names] if isinstance(node, ast.Import) else [
                    node.module or ""]
                found += [f"{name}:{node.lineno} import {m}" for m in modules
                          if m.partition(".")[0] in banned_modules]
    assert not found


# --- the command line itself ---------------------------------------------------------


@pytest.mark.parametrize(
    "args, named",
    [
        ([], "choose an action"),
        (["bogus"], "invalid choice"),
        (["check"], "FILE"),
        (["export", "scene.blend"], "-o"),
    ],
)
def test_bad_arguments_exit_2(capsys, args, named):
    status, out, err = rtfx(capsys, *args)
    assert status == 2 and named in err


def test_apply_and_export_check_their_arguments_before_opening_blender(capsys, tmp_path):
    scene = tmp_path / "shot.blend"
    scene.write_bytes(b"BLENDER-v405" + bytes(64))  # looks like a .blend; never opened
    good = write(tmp_path / "look.json", look())
    bad = write(tmp_path / "bad.json", look(chain=[{"effect": "bloom"}]))
    taken = write(tmp_path / "taken.json", look())
    cases = [
        (["apply-to", scene, good], "-o OUT.blend is required"),
        (["apply-to", scene, good, "-o", scene], "is SCENE itself; add --overwrite"),
        (["apply-to", scene, good, "-o", tmp_path / "out.png"], "expected a .blend file"),
        (["apply-to", scene, bad, "-o", tmp_path / "out.blend"], "chain[0].effect"),
        (["apply-to", tmp_path / "look.json", good, "-o", tmp_path / "o.blend"],
         "not a .blend file"),
        (["export", scene, "-o", taken], "exists; add --overwrite"),
        (["export", scene, "-o", tmp_path / "look.txt"], "expected a .json file"),
        (["export", tmp_path / "none.blend", "-o", tmp_path / "n.json"], "no such file"),
    ]
    before = sorted(p.name for p in tmp_path.iterdir())
    for args, named in cases:
        status, _, err = rtfx(capsys, *args)
        assert status == 2 and named in err, (args, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


BLOCKED_RUN = r"""
import sys

class Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in ("bpy", "mathutils", "bmesh", "gpu"):
            raise ImportError(f"{name} is blocked")
        return None

sys.meta_path.insert(0, Blocker())
from tests.core.test_cli_presets import main
codes = [main(a.split("|")) for a in sys.argv[1:]]
leaked = [n for n in sys.modules if n.partition(".")[0] == "bpy"]
print("CODES", codes, leaked)
"""


def test_list_check_and_show_run_without_blender(tmp_path):
    bad = write(tmp_path / "bad.json", look(chain=[{"effect": "bloom"}]))
    proc = subprocess.run(
        [sys.executable, "-c", BLOCKED_RUN, "list", "check|night_rain_city",
         "show|soft_dream", f"check|{bad}"],
        cwd=REPO, capture_output=True, text=True, timeout=120, check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.splitlines()[-1] == "CODES [0, 0, 0, 2] []"


# --- hostile files: each a clear error and exit 2, never a traceback or a hang ----------

HUGE = "1" + "0" * 399  # a 400-digit integer: no float holds it


@pytest.mark.parametrize("text, says", [
    ('{"rtfx_preset": 1, "name": "x", "chain": [{"effect": "glare", "settings": '
     '{"strength": HUGE}}]}', "a number of 400 digits is too large"),
    ('{"rtfx_preset": HUGE, "name": "x", "chain": []}', "400 digits"),
    ('{"rtfx_preset": 1, "name": "x", "chain": [{"effect": "glare", "settings": '
     '{"passes": -HUGE}}]}', "400 digits"),
    ('{"rtfx_preset": 1, "name": "bad \\ud800 name", "chain": []}',
     r"name: contains a lone surrogate \('\\ud800'\)"),
    ('{"rtfx_preset": 1, "name": "x", "description": "\\udfff", "chain": []}',
     "description: contains a lone surrogate"),
    ('{"rtfx_preset": 1, "name": "x", "chain": [{"effect": "gl\\ud800are"}]}',
     r"unknown effect 'gl\\ud800are'"),
])
@pytest.mark.parametrize("action", ["check", "show", "list"])
def test_hostile_values_are_clear_errors(tmp_path, capsys, text, says, action):
    import re

    path = tmp_path / "hostile.json"
    path.write_text(text.replace("HUGE", HUGE), encoding="utf-8")
    args = [action, tmp_path] if action == "list" else [action, path]
    status, out, err = rtfx(capsys, *args)
    if action == "list":  # list goes on, marking the bad file
        assert status == 0 and re.search(f"hostile: INVALID: .*{says}", out), out
        return
    assert status == 2 and re.search(says, err), err
    assert str(path) in err


def test_schema_numbers_too_large_for_a_float(tmp_path):
    # The same through validate() on Python data (the UI's import, scripts).
    data = look(chain=[{"effect": "glare", "settings": {"strength": 10**400}}])
    with pytest.raises(ValueError, match=r"chain\[0\]\.settings\.strength: 1000.* is too large"):
        presets.validate(data)


@pytest.mark.skipif(not hasattr(__import__("os"), "mkfifo"), reason="no FIFOs here")
def test_check_on_a_fifo_refuses_without_waiting(tmp_path, capsys):
    import os

    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    code = ("import sys; sys.path.insert(0, sys.argv[1]); from addon import cli; "
            "sys.exit(cli.main(['presets', 'check', sys.argv[2]]))")
    proc = subprocess.run([sys.executable, "-c", code, str(REPO), str(fifo)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert f"{fifo}: not a regular file, not a preset" in proc.stderr
    status, _, err = rtfx(capsys, "show", tmp_path)
    assert status == 2 and "a folder, not a preset" in err
