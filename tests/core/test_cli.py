"""The CLI dispatcher: exit codes, and subcommands that need no Blender run without it."""

import subprocess
import sys

import pytest

from addon import cli

REPO = __file__.rsplit("/tests/", 1)[0]


def _without_bpy(code):
    """Run ``code`` in a fresh Python where importing bpy fails."""
    script = "import sys; sys.modules['bpy'] = None\n" + code
    return subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True,
                          text=True, timeout=120)


def test_version_and_help_need_no_subcommand_module(capsys):
    assert cli.main(["--version"]) == 0
    assert "rtfx " in capsys.readouterr().out
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in cli.SUBCOMMANDS:
        assert name in out


@pytest.mark.parametrize("argv", [[], ["nope"], ["bench", "--no-such-flag"]])
def test_bad_arguments_exit_2_with_a_message(argv, capsys):
    assert cli.main(argv) == 2
    assert "rtfx: error:" in capsys.readouterr().err


def test_blender_free_subcommands_run_without_bpy():
    got = _without_bpy(
        "from addon import cli\n"
        "assert cli.main(['--version']) == 0\n"
        "assert cli.main(['presets', 'list']) == 0\n"
        "assert cli.main(['bench', 'nope']) == 2\n"
    )
    assert got.returncode == 0, got.stderr
    assert "night_rain_city" in got.stdout
