"""The extension zip: built and validated by Blender's tools, installed into the isolated
user folder, enabled, and enabled/disabled repeatedly without leaving anything behind."""

import importlib.util
import tomllib
import zipfile
from pathlib import Path

import pytest

from addon import cli
from addon.dev import build

pytestmark = [pytest.mark.blender, pytest.mark.compat]

if importlib.util.find_spec("bpy") is None:
    pytest.skip("Blender's extension tools come with the bpy module", allow_module_level=True)

MODULE = "bl_ext.user_default.rtfx"
CYCLES = 20
FORBIDDEN_FOLDERS = {"__pycache__", "tests", "example_blends", ".pytest_cache", ".ruff_cache"}
FORBIDDEN_SUFFIXES = (".pyc", ".pyo", ".blend", ".blend1", ".zip")


@pytest.fixture(scope="module")
def built_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    return build.build(out)


def test_cli_build_prints_the_zip_path(tmp_path, capsys):
    assert cli.main(["build", "--output-dir", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed == str(tmp_path.resolve() / f"rtfx-{build.VERSION}.zip")
    assert Path(printed).is_file()
    # Only the finished zip is left: the temporary name was moved into place.
    assert [p.name for p in tmp_path.iterdir()] == [Path(printed).name]


def test_zip_validates_with_tags(built_zip):
    build.validate(built_zip)  # raises BuildError on any complaint


def test_zip_holds_exactly_the_package_sources(built_zip):
    names = zipfile.ZipFile(built_zip).namelist()
    for name in names:
        parts = name.split("/")
        assert not FORBIDDEN_FOLDERS & set(parts[:-1]), name
        assert not parts[-1].startswith("test_") and not name.endswith(FORBIDDEN_SUFFIXES), name
    sources = {
        p.relative_to(build.PACKAGE_DIR).as_posix()
        for p in build.PACKAGE_DIR.rglob("*.py")
        if "__pycache__" not in p.parts and p.parts[len(build.PACKAGE_DIR.parts)] != "dev"
    }
    # Everything but the developer tools, which nothing at runtime imports.
    assert {n for n in names if n.endswith(".py")} == sources
    assert not any(n.startswith("dev/") for n in names)
    assert "blender_manifest.toml" in names
    manifest = tomllib.loads(zipfile.ZipFile(built_zip).read("blender_manifest.toml").decode())
    assert manifest["id"] == "rtfx" and manifest["version"] == build.VERSION


@pytest.mark.parametrize(
    "field, value, complaint",
    [
        ("tags", ["Compositing", "Post Effects"], "Post Effects"),
        ("tagline", "Glare and depth of field.", "punctuation"),
        ("tagline", "x" * 65, "64"),
        ("blender_version_min", "4.5", "blender_version_min"),
    ],
)
def test_broken_manifest_fails_validation(tmp_path, field, value, complaint):
    folder = build.stage(tmp_path / "rtfx")
    manifest_path = folder / build.MANIFEST_NAME
    text = manifest_path.read_text()
    old = tomllib.loads(text)[field]
    text = text.replace(_toml(old), _toml(value), 1)
    assert tomllib.loads(text)[field] == value
    manifest_path.write_text(text)
    with pytest.raises(build.BuildError, match=complaint):
        build.validate(folder)


def test_build_with_a_bad_tag_fails_and_leaves_no_zip(tmp_path):
    manifest = tmp_path / build.MANIFEST_NAME
    text = (build.REPO_ROOT / build.MANIFEST_NAME).read_text()
    manifest.write_text(text.replace('"Render"]', '"Rendering"]'))
    with pytest.raises(build.BuildError, match="Rendering"):
        build.build(tmp_path / "dist", manifest=manifest)
    assert list((tmp_path / "dist").iterdir()) == []


def test_version_mismatch_refuses_to_build(tmp_path):
    manifest = tmp_path / build.MANIFEST_NAME
    text = (build.REPO_ROOT / build.MANIFEST_NAME).read_text()
    manifest.write_text(text.replace(f'version = "{build.VERSION}"', 'version = "9.9.9"'))
    with pytest.raises(build.BuildError, match="9.9.9"):
        build.build(tmp_path / "dist", manifest=manifest)
    assert not (tmp_path / "dist").exists() or not any((tmp_path / "dist").iterdir())


def _toml(value):
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return f'"{value}"'


# --- installed into the isolated user folder ------------------------------------------


@pytest.fixture(scope="module")
def installed(bpy, built_zip):
    import addon_utils

    assert MODULE not in bpy.context.preferences.addons
    result = bpy.ops.extensions.package_install_files(
        filepath=str(built_zip), repo="user_default", enable_on_install=False
    )
    assert result == {"FINISHED"}
    yield addon_utils
    addon_utils.disable(MODULE, default_set=True)
    repos = bpy.context.preferences.extensions.repos
    index = next(i for i, r in enumerate(repos) if r.module == "user_default")
    bpy.ops.extensions.package_uninstall(repo_index=index, pkg_id="rtfx")


def test_installed_in_the_isolated_user_folder(bpy, installed, user_resources):
    folder = Path(bpy.utils.user_resource("EXTENSIONS", path="user_default")) / "rtfx"
    assert (folder / "__init__.py").is_file()
    assert Path(user_resources) in folder.parents


def test_enable_registers_and_cycles_leave_nothing(bpy, installed, blender_state,
                                                   package_classes):
    addon_utils = installed
    errors = []
    baseline = blender_state()
    classes = set()
    for cycle in range(CYCLES):
        module = addon_utils.enable(MODULE, default_set=True, handle_error=errors.append)
        assert module is not None and not errors, (cycle, errors)
        assert addon_utils.check(MODULE) == (True, True)
        assert MODULE in bpy.context.preferences.addons
        assert bpy.context.preferences.addons[MODULE].preferences is not None
        enabled = blender_state()
        if cycle == 0:
            first_enabled = enabled
        assert enabled == first_enabled, cycle  # nothing accumulates from cycle to cycle
        for name, functions in enabled["handlers"].items():
            keys = [(getattr(f, "__module__", None), getattr(f, "__qualname__", f)) for f in functions]
            assert len(keys) == len(set(keys)), (cycle, name, keys)
        classes |= package_classes(MODULE)
        assert classes, "the package defines no Blender classes"
        unregistered = [c.__name__ for c in classes if not c.is_registered]
        assert not unregistered, (cycle, unregistered)
        addon_utils.disable(MODULE, default_set=True, handle_error=errors.append)
        assert not errors, (cycle, errors)
        assert addon_utils.check(MODULE) == (False, False)
        leftover = [c.__name__ for c in classes if c.is_registered]
        assert not leftover, (cycle, leftover)
        state = blender_state()
        for key in baseline:
            assert state[key] == baseline[key], (cycle, key)


def test_installed_cli_says_the_developer_tools_are_left_out(bpy, installed, capsys):
    import importlib

    cli = importlib.import_module(MODULE + ".cli")
    for command in (["bench", "core"], ["demo"], ["build"]):
        assert cli.main(command) == 2, command
        assert "developer tool" in capsys.readouterr().err, command
    assert cli.main(["presets", "list"]) == 0  # the artist's subcommands are there
