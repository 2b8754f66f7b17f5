"""``python -m addon build``: build and validate the extension zip with Blender's own tools.

The package is staged in a temporary folder (the ``addon/`` sources without caches or
tests, plus ``blender_manifest.toml`` at its top), built into ``dist/rtfx-<version>.zip``
by the builder that ships inside Blender (``addons_core/bl_pkg/cli/blender_ext.py``) and
then validated by the same tool with tag checking on (Blender's ``tags.py``). The zip is
written under a temporary name and moved into place only once it validated, so a failed
build never leaves a zip that looks finished.
"""

import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

from ..version import VERSION

PACKAGE_DIR = Path(__file__).resolve().parent.parent
REPO_ROOT = PACKAGE_DIR.parent
MANIFEST_NAME = "blender_manifest.toml"

# Left out of the zip: byte code, tool caches, tests, example scenes and the developer
# tools (addon/dev: this builder, the demo, the benchmarks), which nothing at runtime uses.
EXCLUDE = shutil.ignore_patterns(
    "__pycache__", "*.pyc", "*.pyo", ".*", "tests", "test_*.py", "example_blends", "dev",
    "*.blend", "*.blend[0-9]", "*.zip",
)


class BuildError(Exception):
    """The builder or validator rejected the package; the message says why."""


def blender_scripts_dir():
    """Blender's ``scripts`` folder: from the pip bpy wheel's files, or Blender's own."""
    spec = importlib.util.find_spec("bpy")
    if spec is not None and spec.origin and spec.origin not in ("built-in", "frozen"):
        # The wheel keeps the scripts in bpy/<major.minor>/scripts next to the module.
        for candidate in sorted(Path(spec.origin).parent.glob("*/scripts")):
            if (candidate / "addons_core").is_dir():
                return candidate
    try:
        import bpy  # inside Blender itself bpy is built in
    except ImportError as exc:
        raise BuildError("Blender's bpy module is needed to find its extension builder") from exc
    return Path(bpy.utils.system_resource("SCRIPTS"))


def blender_tools():
    """Paths of Blender's extension command line tool and its list of valid tags."""
    scripts = blender_scripts_dir()
    tool = scripts / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    tags = scripts / "modules" / "_bpy_internal" / "extensions" / "tags.py"
    for path in (tool, tags):
        if not path.is_file():
            raise BuildError(f"Blender's extension tools are incomplete: {path} is missing")
    return tool, tags


def manifest_version(manifest_path):
    """The manifest's version; it must equal addon/version.py's VERSION."""
    with open(manifest_path, "rb") as fh:
        version = tomllib.load(fh).get("version")
    if version != VERSION:
        raise BuildError(
            f"{manifest_path} has version {version!r} but addon/version.py has {VERSION!r}"
        )
    return version


def _run_tool(tool, *args):
    result = subprocess.run(
        [sys.executable, str(tool), *args], capture_output=True, text=True, check=False
    )
    if result.returncode != 0:
        output = (result.stdout + result.stderr).strip()
        raise BuildError(f"blender_ext {args[0]} failed:\n{output}")
    return result


def validate(zip_path, *, valid_tags=None):
    """Validate a package zip with Blender's validator (tags checked). Raises BuildError."""
    tool, tags = blender_tools()
    _run_tool(tool, "validate", "--valid-tags", str(valid_tags or tags), str(zip_path))


def stage(folder, *, source=PACKAGE_DIR, manifest=REPO_ROOT / MANIFEST_NAME):
    """Copy the package sources and the manifest into ``folder`` (the zip's layout)."""
    shutil.copytree(source, folder, ignore=EXCLUDE)
    shutil.copy2(manifest, Path(folder) / MANIFEST_NAME)
    return Path(folder)


def build(output_dir=REPO_ROOT / "dist", *, manifest=REPO_ROOT / MANIFEST_NAME):
    """Build, validate and return the path of ``<output_dir>/rtfx-<version>.zip``."""
    manifest = Path(manifest)
    if not manifest.is_file():
        raise BuildError(f"no {MANIFEST_NAME} at {manifest}: run the build from a checkout")
    version = manifest_version(manifest)
    tool, tags = blender_tools()
    output_dir = Path(output_dir).resolve()
    output_dir.mkdir(parents=True, exist_ok=True)
    final = output_dir / f"rtfx-{version}.zip"
    # The temporary zip lives beside the final one so that os.replace stays on one file system.
    partial = str(output_dir / f".{final.stem}-{os.getpid()}.zip")
    try:
        with tempfile.TemporaryDirectory(prefix="rtfx-build-") as tmp:
            source = stage(Path(tmp) / "rtfx", manifest=manifest)
            _run_tool(
                tool, "build", "--source-dir", str(source), "--output-filepath", partial,
                "--valid-tags", str(tags),
            )
        validate(partial, valid_tags=tags)
        os.replace(partial, final)
    finally:
        if os.path.exists(partial):
            os.unlink(partial)
    return final


def add_arguments(parser):
    parser.add_argument(
        "--output-dir", default=str(REPO_ROOT / "dist"),
        help="folder for rtfx-<version>.zip (default: dist/ in the checkout)",
    )


def run(args):
    try:
        path = build(args.output_dir)
    except (BuildError, OSError) as exc:
        print(f"rtfx build: {exc}", file=sys.stderr)
        return 1
    print(path)
    return 0
