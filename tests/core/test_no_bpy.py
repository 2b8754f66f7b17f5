"""The numpy core is a library in its own right: it must import and work without Blender.
Also package hygiene that needs no Blender: the manifest and addon/version.py carry the
same version, and the package imports itself only relatively (installed, it is
``bl_ext.<repository>.rtfx``) and has no legacy ``bl_info``."""

import ast
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

from addon.version import VERSION

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "addon"
CORE = PACKAGE / "core"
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


def _absolute_imports(paths, top_level_names):
    """``file:line name`` for every absolute import of one of ``top_level_names``,
    anywhere in the files (inside functions too, which importing would not run)."""
    found = []
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            found += [f"{path.relative_to(REPO)}:{node.lineno} {n}" for n in names
                      if n.partition(".")[0] in top_level_names]
    return found


def test_no_core_source_mentions_a_blender_module():
    assert not _absolute_imports(_core_modules(), BLENDER_ONLY)


def test_manifest_version_matches_the_package():
    with open(REPO / "blender_manifest.toml", "rb") as fh:
        manifest = tomllib.load(fh)
    assert manifest["version"] == VERSION
    assert manifest["id"] == "rtfx"
    assert manifest["blender_version_min"] == "4.5.0"
    major, minor, patch = (int(part) for part in VERSION.split("."))
    assert min(major, minor, patch) >= 0


def test_package_imports_itself_relatively_and_has_no_bl_info():
    # Installed, the package is bl_ext.<repository>.rtfx: "import addon" would not resolve.
    sources = [p for p in sorted(PACKAGE.rglob("*.py")) if "__pycache__" not in p.parts]
    assert not _absolute_imports(sources, {"addon"})
    init = ast.parse((PACKAGE / "__init__.py").read_text())
    assigned = {t.id for n in init.body if isinstance(n, ast.Assign) for t in n.targets
                if isinstance(t, ast.Name)}
    assert "bl_info" not in assigned
