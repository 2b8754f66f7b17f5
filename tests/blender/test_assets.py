"""The RTFX node groups as an asset library: every group is an asset in the "RTFX"
catalog, the library reloads in a fresh Blender, the catalog file is valid (and an
existing one is extended, not replaced), and the open file is left as it was."""

import json
import os
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.blender, pytest.mark.compat]

#: Small groups for the tests that are not about the whole set (RTFX Glare takes
#: seconds to build; the module's one full export covers it).
SMALL = ("RTFX HDR Alpha Encode", "RTFX HDR Alpha Decode")

FRESH_SESSION = r"""
import hashlib, json, sys
import bpy
path = sys.argv[-1]
with bpy.data.libraries.load(path, assets_only=True) as (data_from, data_to):
    listed = sorted(data_from.node_groups)
bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
groups = {}
used = {}
def preview(g):
    p = g.preview
    if p is None or not p.image_size[0]:
        return None
    w, h = p.image_size
    px = [0.0] * (w * h * 4)
    p.image_pixels_float.foreach_get(px)
    rgb = [v for i, v in enumerate(px) if i % 4 != 3]
    mean = sum(rgb) / len(rgb)
    std = (sum((v - mean) ** 2 for v in rgb) / len(rgb)) ** 0.5
    digest = hashlib.sha1(repr([round(v, 3) for v in rgb]).encode()).hexdigest()
    return {"size": [w, h], "mean": mean, "std": std, "digest": digest}
for g in bpy.data.node_groups:
    a = g.asset_data
    used[g.name] = g.users
    groups[g.name] = None if a is None else {
        "catalog_id": a.catalog_id, "description": a.description, "author": a.author,
        "tags": [t.name for t in a.tags], "fake_user": g.use_fake_user,
        "inputs": len([i for i in g.interface.items_tree if getattr(i, "in_out", "") == "INPUT"]),
        "nodes": len(g.nodes), "kind": g.bl_idname, "preview": preview(g),
    }
print("RESULT " + json.dumps({"listed": listed, "groups": groups, "used": used}))
"""


@pytest.fixture(scope="module")
def library(bpy, tmp_path_factory):
    """The library exported once from an empty file, and what a fresh Blender sees in it."""
    from addon.nodes import assets

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    folder = tmp_path_factory.mktemp("assets")
    result = assets.export_library(str(folder))
    left = sorted(g.name for g in bpy.data.node_groups)
    proc = subprocess.run(
        [sys.executable, "-c", FRESH_SESSION, "--", result["blend"]],
        capture_output=True, text=True, timeout=180, check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT "))
    return folder, result, json.loads(line[len("RESULT "):]), left


def test_every_group_is_an_asset_in_the_rtfx_catalog(library):
    from addon import api
    from addon.nodes import assets

    folder, result, fresh, left = library
    assert left == []  # the groups built for the export, nested ones too, are gone again
    names = sorted(api.group_names())
    assert sorted(result["groups"]) == names and len(names) >= 3
    assert {"RTFX Glare Weight", "RTFX Fresnel", "RTFX Water"} <= set(names)
    # Every asset shows what it does: a 128x128 picture with content, each its own.
    shown = {name: fresh["groups"][name]["preview"] for name in names}
    for name, preview in shown.items():
        assert preview and preview["size"] == [128, 128], name
        assert preview["std"] > 0.05 and 0.02 < preview["mean"] < 0.98, (name, preview)
    digests = [p["digest"] for p in shown.values()]
    assert len(set(digests)) == len(digests)
    assert fresh["listed"] == names  # the Asset Browser's view: assets only
    assets_written = sorted(n for n, data in fresh["groups"].items() if data is not None)
    assert assets_written == names
    # Anything else in the file is a group the assets are built from, and in use.
    for name, data in fresh["groups"].items():
        if data is None:
            assert name not in names and fresh["used"][name] > 0, name
    for name in names:
        data = fresh["groups"][name]
        assert data["catalog_id"] == assets.CATALOG_ID
        kind = {"CompositorNodeTree": "Compositor", "ShaderNodeTree": "Shader"}[data["kind"]]
        assert data["tags"] == ["RTFX", kind]
        assert data["author"] == assets.AUTHOR
        assert data["description"].startswith(name) and "Inputs: " in data["description"]
        assert data["fake_user"]  # kept when the library file is saved again
        assert data["inputs"] >= 1 and data["nodes"] > 2  # a built group, not an empty shell


def test_the_catalog_file_is_valid_and_defines_the_rtfx_catalog(library):
    from addon.nodes import assets

    folder, result, _, _ = library
    assert result["catalogs"] == str(folder / "blender_assets.cats.txt")
    text = (folder / "blender_assets.cats.txt").read_text(encoding="utf-8")
    entries = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    assert entries == ["VERSION 1", f"{assets.CATALOG_ID}:RTFX:RTFX"]
    assert assets.parse_catalogs(text) == [(assets.CATALOG_ID, "RTFX", "RTFX")]
    assert sorted(os.listdir(folder)) == ["blender_assets.cats.txt", "rtfx_node_groups.blend"]


def test_the_open_file_is_left_as_it_was(bpy, empty_scene, tmp_path):
    from addon import api
    from addon.nodes import assets

    mine = bpy.data.node_groups.new("My Grade", "CompositorNodeTree")
    decode = api.ensure_node_group(SMALL[1])  # the artist's own asset already
    decode.asset_mark()
    decode.asset_data.description = "my own words"
    decode.asset_data.tags.new("shot-12")
    decode.use_fake_user = False
    result = assets.export_library(str(tmp_path), names=SMALL)
    assert result["groups"] == list(SMALL)
    assert sorted(g.name for g in bpy.data.node_groups) == ["My Grade", SMALL[1]]
    assert mine.asset_data is None and not mine.use_fake_user
    assert decode.asset_data.description == "my own words"
    assert [t.name for t in decode.asset_data.tags] == ["shot-12"]
    assert decode.asset_data.catalog_id == "00000000-0000-0000-0000-000000000000"
    assert not decode.use_fake_user
    assert decode.preview is None or tuple(decode.preview.image_size) == (0, 0)
    # ... while the library file has both as RTFX assets.
    with bpy.data.libraries.load(result["blend"], assets_only=True) as (data_from, _):
        assert sorted(data_from.node_groups) == sorted(SMALL)


def test_an_existing_catalog_file_is_extended_and_its_rtfx_catalog_reused(bpy, empty_scene,
                                                                          tmp_path):
    from addon.nodes import assets

    theirs = "3e7f2d3c-9a4b-4c1e-8f60-0d5b2a7e9c11"
    cats = tmp_path / "blender_assets.cats.txt"
    cats.write_text(f"# mine\nVERSION 1\n\n{theirs}:Props/Lamps:Props-Lamps\n", encoding="utf-8")
    assets.export_library(str(tmp_path), names=SMALL[:1])
    text = cats.read_text(encoding="utf-8")
    assert text.startswith(f"# mine\nVERSION 1\n\n{theirs}:Props/Lamps:Props-Lamps\n")
    assert assets.parse_catalogs(text) == [
        (theirs, "Props/Lamps", "Props-Lamps"), (assets.CATALOG_ID, "RTFX", "RTFX")]

    # A library whose RTFX catalog has its own UUID keeps it; the assets go there.
    own = "6b1c0a52-2f4e-4d8a-9c3b-7e5f1a0d2c44"
    cats.write_text(f"VERSION 1\n{own}:RTFX:RTFX\n", encoding="utf-8")
    assert assets.catalog_text(cats.read_text()) == (f"VERSION 1\n{own}:RTFX:RTFX\n", own)


@pytest.mark.parametrize(
    "text, named",
    [
        ("1b2c:RTFX:RTFX\n", "expected 'VERSION 1'"),
        ("VERSION 2\n", "expected 'VERSION 1'"),
        ("# only comments\n", "no 'VERSION 1' line"),
        ("VERSION 1\nnot-a-uuid:Props:Props\n", "line 2: 'not-a-uuid' is not a UUID"),
        ("VERSION 1\n3e7f2d3c-9a4b-4c1e-8f60-0d5b2a7e9c11\n", "expected UUID:path:name"),
        ("VERSION 1\n3e7f2d3c-9a4b-4c1e-8f60-0d5b2a7e9c11::x\n", "empty catalog path"),
        ("VERSION 1\n3e7f2d3c-9a4b-4c1e-8f60-0d5b2a7e9c11:A:A\n"
         "3e7f2d3c-9a4b-4c1e-8f60-0d5b2a7e9c11:B:B\n", "used twice"),
    ],
)
def test_a_bad_catalog_file_is_refused_before_anything_is_written(bpy, empty_scene, tmp_path,
                                                                  text, named):
    from addon.nodes import assets

    cats = tmp_path / "blender_assets.cats.txt"
    cats.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match="blender_assets.cats.txt") as err:
        assets.export_library(str(tmp_path), names=SMALL)
    assert named in str(err.value)
    assert os.listdir(tmp_path) == ["blender_assets.cats.txt"]
    assert cats.read_text(encoding="utf-8") == text
    assert len(bpy.data.node_groups) == 0


def test_the_operator_and_the_command_line(bpy, empty_scene, tmp_path, capsys, monkeypatch):
    from addon import cli
    from addon.nodes import assets

    monkeypatch.setattr(assets.api, "group_names", lambda: SMALL)

    def in_export_menu():
        return assets._menu in getattr(bpy.types.TOPBAR_MT_file_export.draw, "_draw_funcs", [])

    assets.register()
    try:
        assert in_export_menu()
        target = tmp_path / "lib"
        assert bpy.ops.rtfx.export_assets(directory=str(target)) == {"FINISHED"}
        library = target / assets.LIBRARY_FILE
        assert library.is_file()
        written = library.stat().st_mtime_ns
        # An existing library is kept unless Overwrite is ticked.
        with pytest.raises(RuntimeError, match="already holds an RTFX asset library"):
            bpy.ops.rtfx.export_assets(directory=str(target))
        assert library.stat().st_mtime_ns == written
        assert bpy.ops.rtfx.export_assets(directory=str(target), overwrite=True) == {"FINISHED"}
        assert library.stat().st_mtime_ns != written
        blocker = tmp_path / "a file"
        blocker.write_text("x")
        # Errors are reported, never raised (bpy turns an ERROR report into RuntimeError).
        with pytest.raises(RuntimeError, match="not a folder"):
            bpy.ops.rtfx.export_assets(directory=str(blocker))
        assert len(bpy.data.node_groups) == 0
    finally:
        assets.unregister()
    assert not hasattr(bpy.types, "RTFX_OT_export_assets") and not in_export_menu()

    status = cli.main(["presets", "assets", "-o", str(tmp_path / "cli")])
    out = capsys.readouterr()
    assert status == 0, out.err
    assert f"{SMALL[0]}: asset in catalog 'RTFX'" in out.out
    assert (tmp_path / "cli" / assets.CATALOG_FILE).is_file()
    status = cli.main(["presets", "assets", "-o", str(blocker)])
    assert status == 2 and "not a folder" in capsys.readouterr().err


def test_the_command_line_keeps_an_existing_library_unless_asked(bpy, empty_scene, tmp_path,
                                                                 capsys, monkeypatch):
    from addon import cli
    from addon.nodes import assets

    monkeypatch.setattr(assets.api, "group_names", lambda: SMALL)
    target = tmp_path / "lib"
    assert cli.main(["presets", "assets", "-o", str(target)]) == 0, capsys.readouterr().err
    blend = target / assets.LIBRARY_FILE
    before = blend.read_bytes()
    blend.write_bytes(before + b"user edits")  # stands for a library the user changed
    assert cli.main(["presets", "assets", "-o", str(target)]) == 2
    assert "already holds an RTFX asset library" in capsys.readouterr().err
    assert blend.read_bytes() == before + b"user edits"
    assert cli.main(["presets", "assets", "-o", str(target), "--overwrite"]) == 0
    assert blend.read_bytes() != before + b"user edits"
    assert [p.name for p in target.iterdir() if p.name.startswith(".rtfx-tmp-")] == []


def test_the_gloss_environment_swatch_shows_levels_and_leaves_its_slots_empty(bpy, empty_scene):
    """The asset form of RTFX Gloss Environment has empty level slots; its swatch fills
    them with levels of a preview sky for the render (a missing texture would render
    magenta: R = B = 1, G = 0) and empties them again."""
    import numpy as np

    from addon import api
    from addon.nodes import previews

    group = api.ensure_node_group("RTFX Gloss Environment")
    slots = [n for n in group.nodes if n.bl_idname == "ShaderNodeTexEnvironment"]
    assert slots and all(n.image is None for n in slots)
    pixels = previews.shader_preview(group, size=32, samples=2)
    rgb = pixels[..., :3].reshape(-1, 3)
    red, green, blue = rgb.mean(axis=0)
    assert green > 0.5 * min(red, blue), (red, green, blue)  # not the missing-texture magenta
    assert float(np.std(rgb)) > 0.02
    assert all(n.image is None for n in slots)
    assert not [i.name for i in bpy.data.images if i.name.startswith(".rtfx-swatch")]
