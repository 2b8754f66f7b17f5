"""The numpy core is a library in its own right: it must import and work without Blender.
Also: the manifest and addon/version.py carry the same version."""

import ast
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

from addon.version import VERSION

REPO = Path(__file__).resolve().parents[2]
CORE = REPO / "addon" / "core"
# Modules that only exist inside Blender (or the pip bpy wheel).
BLENDER_ONLY = (
    "bpy", "bpy_extras", "bmesh", "mathutils", "gpu", "gpu_extras", "bl_math", "blf",
    "bgl", "aud", "idprop", "imbuf", "freestyle", "addon_utils", "bl_ui", "bl_operators",
)

IMPORT_ALL_WITHOUT_BLENDER = textwrap.dedent(
    """
    import importlib, pkgutil, sys

    BLOCKED = set(sys.argv[1].split(","))

    class Blocker:
        def find_spec(self, name, path=None, target=None):
            if name.partition(".")[0] in BLOCKED:
                raise ImportError(f"{name} is blocked: addon.core must not need Blender")
            return None

    sys.meta_path.insert(0, Blocker())
    for name in BLOCKED:
        sys.modules.pop(name, None)
    try:
        import bpy  # noqa: F401
    except ImportError:
        pass
    else:
        raise SystemExit("the blocker does not work")

    import addon.core
    names = [m.name for m in pkgutil.walk_packages(addon.core.__path__, "addon.core.")]
    for name in names:
        importlib.import_module(name)
    leaked = sorted(n for n in sys.modules if n.partition(".")[0] in BLOCKED)
    if leaked:
        raise SystemExit(f"Blender modules were loaded: {leaked}")
    print(len(names))
    """
)


def _core_modules():
    return sorted(p for p in CORE.rglob("*.py") if "__pycache__" not in p.parts)


def test_every_core_module_imports_with_blender_blocked():
    result = subprocess.run(
        [sys.executable, "-c", IMPORT_ALL_WITHOUT_BLENDER, ",".join(BLENDER_ONLY)],
        cwd=REPO, capture_output=True, text=True, timeout=120, check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    # Every module file under addon/core was imported (the package itself is not counted).
    assert int(result.stdout.split()[-1]) == len(_core_modules()) - 1


def test_no_core_source_mentions_a_blender_module():
    # Catches imports inside functions too, which importing the modules would not run.
    offenders = []
    for path in _core_modules():
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            offenders += [
                f"{path.relative_to(REPO)}:{node.lineno} {n}"
                for n in names
                if n.partition(".")[0] in BLENDER_ONLY
            ]
    assert not offenders


def test_manifest_version_matches_the_package():
    with open(REPO / "blender_manifest.toml", "rb") as fh:
        manifest = tomllib.load(fh)
    assert manifest["version"] == VERSION
    assert manifest["id"] == "rtfx"
    assert manifest["blender_version_min"] == "4.5.0"
    major, minor, patch = (int(part) for part in VERSION.split("."))
    assert min(major, minor, patch) >= 0
