"""``presets apply-to`` and ``presets export`` on .blend files: the chain goes into a
new file (the input only with --overwrite), comes back out as the same preset, and
nothing half-written or registered is left behind."""

import hashlib
import json
import os

import pytest

from addon import cli, presets
from addon.core.effects import REGISTRY

pytestmark = [pytest.mark.blender, pytest.mark.compat]


@pytest.fixture
def shot(bpy, empty_scene, tmp_path):
    """A small saved scene with a camera and no RTFX chain."""
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    empty_scene.collection.objects.link(cam)
    empty_scene.camera = cam
    empty_scene.render.resolution_x, empty_scene.render.resolution_y = 64, 36
    path = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return path


def rtfx(capsys, *args):
    status = cli.main(["presets", *map(str, args)])
    out = capsys.readouterr()
    return status, out.out, out.err


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def full(chain):
    """A chain with every setting written out, for comparing."""
    return [(n, REGISTRY.effect(n).settings(s), e) for n, s, e in chain]


def scene_chain(bpy, path):
    """The chain stored in the .blend at ``path``, read with the chain registered."""
    from addon.scene import chain

    chain.register()
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
        scene = bpy.context.scene
        return chain.chain_from_scene(scene, include_disabled=True), sorted(scene.objects.keys())
    finally:
        chain.unregister()
        bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)


def leftovers(folder):
    return [f for f in os.listdir(folder) if f.startswith(".rtfx-tmp") or f.endswith(".blend1")]


@pytest.mark.parametrize("look", ["night_rain_city", "illustration"])
def test_apply_to_writes_a_new_file_and_leaves_the_input(bpy, capsys, shot, look):
    before = digest(shot)
    out = shot.parent / "look.blend"
    status, stdout, err = rtfx(capsys, "apply-to", shot, look, "-o", out)
    assert status == 0, err
    assert f"-> {out}" in stdout
    assert digest(shot) == before
    assert not leftovers(shot.parent)
    assert not hasattr(bpy.types.Scene, "rtfx_chain")  # registered for the run only
    stored, objects = scene_chain(bpy, out)
    wanted = presets.import_chain(presets.library_path(look), include_disabled=True)
    assert stored == full(wanted)  # disabled effects stay in the chain, switched off
    assert objects == ["Cam"]  # the rest of the scene is untouched


def test_export_gives_back_the_preset_and_round_trips_byte_for_byte(bpy, capsys, shot):
    folder = shot.parent
    assert rtfx(capsys, "apply-to", shot, "illustration", "-o", folder / "a.blend")[0] == 0
    (folder / "one").mkdir()
    (folder / "two").mkdir()
    status, stdout, err = rtfx(capsys, "export", folder / "a.blend", "-o", folder / "one" / "look.json",
                               "--description", "exported")
    assert status == 0, err
    exported = presets.load_preset(folder / "one" / "look.json")
    assert exported["name"] == "look" and exported["description"] == "exported"
    shipped = presets.import_chain(presets.library_path("illustration"), include_disabled=True)
    assert full(presets.to_chain(exported, include_disabled=True)) == full(shipped)
    assert [i["enabled"] for i in exported["chain"]] == [i[2] for i in shipped]
    # every setting is written out, so the look does not move if a default changes
    for item in exported["chain"]:
        assert set(item["settings"]) == {p.name for p in REGISTRY.effect(item["effect"]).params}

    assert rtfx(capsys, "apply-to", shot, folder / "one" / "look.json", "-o",
                folder / "b.blend")[0] == 0
    assert rtfx(capsys, "export", folder / "b.blend", "-o", folder / "two" / "look.json",
                "--description", "exported")[0] == 0
    assert (folder / "two" / "look.json").read_bytes() == (folder / "one" / "look.json").read_bytes()


def test_overwrite_replaces_the_input_whole(bpy, capsys, shot):
    status, _, err = rtfx(capsys, "apply-to", shot, "soft_dream")
    assert status == 2 and "--overwrite" in err
    status, _, err = rtfx(capsys, "apply-to", shot, "soft_dream", "--overwrite")
    assert status == 0, err
    assert not leftovers(shot.parent)
    stored, _ = scene_chain(bpy, shot)
    assert [n for n, _, _ in stored] == ["dof", "glare", "camera"]


def test_refusals_leave_files_as_they_were(bpy, capsys, shot, tmp_path):
    taken = tmp_path / "taken.blend"
    taken.write_bytes(shot.read_bytes())
    preset = tmp_path / "taken.json"
    preset.write_text("{}", encoding="utf-8")
    cases = [
        (["apply-to", shot, "soft_dream", "-o", taken], 2, "exists; add --overwrite"),
        (["apply-to", shot, "soft_dream", "-o", tmp_path / "x.blend", "--scene-name", "Nope"],
         2, "has no scene 'Nope'"),
        (["export", shot, "-o", tmp_path / "empty.json"], 2, "has no RTFX effects"),
        (["export", shot, "-o", preset], 2, "exists; add --overwrite"),
        (["apply-to", shot, "soft_dream", "-o", tmp_path / "taken.json" / "x.blend"],
         1, "cannot save the scene"),
    ]
    before = {p.name: digest(p) for p in tmp_path.iterdir() if p.is_file()}
    for args, code, named in cases:
        status, _, err = rtfx(capsys, *args)
        assert status == code and named in err, (args, err)
        assert not hasattr(bpy.types.Scene, "rtfx_chain")
    assert {p.name: digest(p) for p in tmp_path.iterdir() if p.is_file()} == before
    assert json.loads(preset.read_text()) == {}
