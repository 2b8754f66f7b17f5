"""The Flamenco job type builds command lines the CLI accepts, and its tasks cover
the frame range exactly once. The job script runs under node with stand-ins for
Flamenco's ``author``, ``frameChunker`` and ``print``."""

import json
import os
import shutil
import subprocess
import sys

import pytest

from addon import cli
from addon.passes import frames
from tests.blender._cli_scene import ROOT

pytestmark = pytest.mark.blender

JOB = os.path.join(ROOT, "farm", "rtfx_render.js")

# Flamenco's frameChunker splits "1-10, 20" into strings of at most chunk_size
# frames written as ranges ("1-5", "21-23, 40"); this stand-in does the same.
HARNESS = r"""
const fs = require("fs");
const tasks = [];
globalThis.print = () => {};
globalThis.author = {
  Task: (name, type) => ({ name, type, commands: [], addCommand(c) { this.commands.push(c); } }),
  Command: (name, params) => ({ name, params }),
};
globalThis.frameChunker = (text, size) => {
  const all = [];
  for (const part of String(text).split(",")) {
    const [a, b] = part.trim().split("-").map(Number);
    for (let f = a; f <= (b === undefined ? a : b); f++) all.push(f);
  }
  const out = [];
  for (let i = 0; i < all.length; i += size) {
    const c = all.slice(i, i + size);
    const runs = [];
    for (const f of c) {
      const last = runs[runs.length - 1];
      if (last && f === last[1] + 1) last[1] = f; else runs.push([f, f]);
    }
    out.push(runs.map(([a, b]) => (a === b ? `${a}` : `${a}-${b}`)).join(", "));
  }
  return out;
};
eval(fs.readFileSync(process.argv[process.argv.length - 2], "utf8") + "\n;globalThis.JOB_TYPE = JOB_TYPE; globalThis.compileJob = compileJob;");
const given = JSON.parse(process.argv[process.argv.length - 1]);
const job = { settings: given.settings, name: given.name, created: new Date(given.created),
              addTask: (t) => tasks.push(t) };
compileJob(job);
console.log(JSON.stringify({ tasks, keys: JOB_TYPE.settings.map((s) => s.key) }));
"""


JOB_NAME = "shot010 / take 2"
CREATED = "2026-12-17T10:20:30Z"
#: Where a submission of that job writes (outside Flamenco, which formats the time
#: in local time with formatTimestampLocal, the UTC time is written the same way).
FRESH = "/render/shot010/shot010 _ take 2/2026-12-17_10-20-30"


def _compile(settings, *, name=JOB_NAME, created=CREATED):
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed")
    job = {"settings": settings, "name": name, "created": created}
    proc = subprocess.run([node, "-e", HARNESS, "--", JOB, json.dumps(job)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


SETTINGS = {
    "frames": "1-23, 40",
    "chunk_size": 5,
    "afterimage_preroll": 20,
    "render_output_root": "/render/shot010",
    "rtfx_preset": "night_rain_city",
    "rtfx_effects": "glare,dof",
    "rtfx_set": "glare.strength=0.6  dof.use_camera=false dof.f_stop=2",
    "rtfx_module": "bl_ext.user_default.rtfx",
    "rtfx_scene": "Close-up",
    "blendfile": "/projects/shot010.blend",
}


def test_job_command_lines_parse_and_cover_the_frames_once(bpy):
    compiled = _compile(SETTINGS)
    assert {"frames", "chunk_size", "render_output_root", "blendfile"} <= set(compiled["keys"])
    covered = []
    parser = cli.build_parser()
    for task in compiled["tasks"]:
        (command,) = task["commands"]
        params = command["params"]
        assert command["name"] == "blender-render"
        assert params["blendfile"] == SETTINGS["blendfile"]
        args = params["args"]
        assert args[0] == "--python-expr" and "rtfx.cli as c" in args[1]
        assert "sys.exit(c.main())" in args[1]
        ours = args[args.index("--") + 1 :]
        parsed = parser.parse_args(ours)  # raises UsageError if the CLI refuses it
        assert parsed.command == "render" and parsed.scene == "-"
        assert not parsed.skip_existing and parsed.output == FRESH
        assert parsed.scene_name == "Close-up"
        assert parsed.preset == "night_rain_city" and parsed.effects == "glare,dof"
        assert parsed.overrides == ["glare.strength=0.6", "dof.use_camera=false", "dof.f_stop=2"]
        assert parsed.afterimage_preroll == 20
        covered += frames.parse_frames(parsed.frames)
    assert covered == frames.parse_frames("1-23,40")  # every frame once, in order


def test_each_submission_writes_a_fresh_folder_unless_resuming(bpy):
    def outputs(settings, **job):
        parsed = [cli.build_parser().parse_args(_ours(t)) for t in _compile(settings, **job)["tasks"]]
        return {(p.output, p.skip_existing) for p in parsed}

    assert outputs(SETTINGS) == {(FRESH, False)}
    later = outputs(SETTINGS, created="2026-12-17T11:00:00Z")
    assert later == {("/render/shot010/shot010 _ take 2/2026-12-17_11-00-00", False)}
    assert outputs({**SETTINGS, "resume": True}) == {("/render/shot010", True)}


def _ours(task):
    args = task["commands"][0]["params"]["args"]
    return args[args.index("--") + 1 :]


def test_job_without_optional_settings(bpy):
    settings = {k: v for k, v in SETTINGS.items() if not k.startswith("rtfx_")}
    settings["afterimage_preroll"] = 0
    settings["chunk_size"] = 100
    (task,) = _compile(settings)["tasks"]
    ours = task["commands"][0]["params"]["args"]
    ours = ours[ours.index("--") + 1 :]
    for option in ("--preset", "--set", "--effects", "--afterimage-preroll", "--scene",
                   "--skip-existing"):
        assert option not in ours
    assert "bl_ext.user_default.rtfx.cli" in task["commands"][0]["params"]["args"][1]
    parsed = cli.build_parser().parse_args(ours)
    assert frames.parse_frames(parsed.frames) == frames.parse_frames("1-23,40")


INSTALLED = r"""
import sys, bpy
from addon.dev import build
zip_path = build.build(sys.argv[-2])
assert bpy.ops.extensions.package_install_files(
    filepath=str(zip_path), repo="user_default", enable_on_install=True) == {"FINISHED"}
bpy.ops.wm.open_mainfile(filepath=sys.argv[-1])
sys.argv = [sys.argv[0], "--", "render", "-", "--frame", "1", "--effects", "glare,dof",
            "-o", sys.argv[-2] + "/frames", "--skip-existing"]
# The expression the job type hands to Blender, word for word.
exec(EXPR)
"""


def test_the_job_expression_runs_the_installed_extension(bpy, tmp_path):
    from tests.blender._cli_scene import make_scene

    compiled = _compile({**SETTINGS, "frames": "1", "rtfx_preset": "", "rtfx_set": ""})
    expr = compiled["tasks"][0]["commands"][0]["params"]["args"][1]
    scene = make_scene(tmp_path / "shot.blend")
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp_path / "user")}
    script = f"EXPR = {expr!r}\n" + INSTALLED
    proc = subprocess.run([sys.executable, "-c", script, "--", str(tmp_path), scene],
                          capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    assert proc.returncode == 0, proc.stdout[-1500:] + proc.stderr[-1500:]
    assert "frame 1: render" in proc.stdout
    assert (tmp_path / "frames" / "shot_0001.exr").is_file()
