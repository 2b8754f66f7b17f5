"""The scene's effect chain: properties derived from the parameter table, round trips
to the plain chain and preset files, the panel's operators, clean unregistering."""

import json

import pytest

from addon.core import effects, pipeline
from addon.core.params import Effect, Param


def _unchanged(image, passes, **settings):
    return image


pytestmark = [pytest.mark.blender, pytest.mark.compat]

SPARK = Effect(
    "spark",
    "Spark",
    (
        Param("strength", "float", 0.5, 0.0, 10.0, unit="times", doc="How much"),
        Param("size", "float", 0.02, 0.0, 0.25, unit="fraction of frame height", doc="Radius"),
        Param("count", "int", 4, 0, 8, choices=(0, 2, 4, 8), doc="Rays"),
        Param("passes", "int", 3, 1, 6, doc="Blur passes"),
        Param("wrap", "bool", False, doc="Tile"),
        Param("source", "enum", "image", choices=("image", "aov"), doc="Weight"),
        Param("offset", "float", 0.0, doc="Unbounded"),
    ),
    optional_passes={"glare_weight": ("source", "aov")},
    strength="strength",
    entry=_unchanged,
)
BLUR = Effect(
    "blur",
    "Blur",
    (Param("radius", "float", 0.01, 0.0, 0.25, doc="Radius"),),
    passes=("depth",),
    strength="radius",
    entry=_unchanged,
)
FAKE = effects.Registry((SPARK, BLUR))


@pytest.fixture
def registered(bpy, empty_scene):
    """chain and chain_ui registered over a small fake effect table."""
    from addon.scene import chain
    from addon.scene import panel as chain_ui

    chain.register(FAKE)
    chain_ui.register()
    yield empty_scene
    chain_ui.unregister()
    chain.unregister()


def test_settings_properties_follow_the_table(registered, bpy):
    from addon.scene import chain

    item = chain.add_effect(registered, "spark")
    group = chain.settings_group(item)
    props = group.bl_rna.properties
    strength = props["strength"]
    assert (strength.hard_min, strength.hard_max) == (0.0, 10.0)
    assert strength.name == "Strength"
    assert strength.description == SPARK.param("strength").describe()
    assert props["passes"].type == "INT" and (
        props["passes"].hard_min,
        props["passes"].hard_max,
    ) == (1, 6)
    assert props["count"].type == "ENUM"
    assert [i.identifier for i in props["count"].enum_items] == ["0", "2", "4", "8"]
    assert [i.name for i in props["source"].enum_items] == ["Image", "AOV"]
    assert props["wrap"].type == "BOOLEAN"
    assert props["offset"].hard_min < -1e30 and props["offset"].hard_max > 1e30
    # small fractions of the frame keep their digits on screen
    assert (strength.precision, props["size"].precision, props["offset"].precision) == (3, 4, 3)
    assert item.effect == "spark" and item.enabled and item.name == "Spark"


def test_round_trip_to_the_plain_chain(registered):
    from addon.scene import chain

    given = [
        ("spark", {"strength": 0.6, "count": 8, "wrap": True, "source": "aov", "passes": 2}),
        ("blur", {"radius": 0.1}, False),
        ("spark", {"size": 0.123456, "offset": -3.7}),
    ]
    chain.chain_to_scene(registered, given)
    back = chain.chain_from_scene(registered, include_disabled=True)
    assert [(n, e) for n, _, e in back] == [("spark", True), ("blur", False), ("spark", True)]
    # Blender keeps floats in single precision; the shortest decimal comes back exactly.
    assert back[0][1] == SPARK.settings(given[0][1])
    assert back[1][1] == {"radius": 0.1}
    assert back[2][1]["size"] == 0.123456 and back[2][1]["offset"] == -3.7
    assert isinstance(back[0][1]["count"], int) and isinstance(back[0][1]["passes"], int)
    enabled = chain.chain_from_scene(registered)
    assert [n for n, _ in enabled] == ["spark", "spark"]
    assert pipeline.normalise(enabled, registry=FAKE) == pipeline.normalise(given, registry=FAKE)
    # and back into the scene once more: nothing drifts
    chain.chain_to_scene(registered, back)
    assert chain.chain_from_scene(registered, include_disabled=True) == back


def test_bad_chain_leaves_the_scene_alone(registered):
    from addon.scene import chain

    chain.chain_to_scene(registered, [("blur", {"radius": 0.2})])
    for bad, message in [
        ([("spark", {}), ("blur", {"radius": 0.3})], r"chain\[1\]: blur.radius: must be in"),
        ([("nope", {})], r"chain\[0\]: unknown effect 'nope'"),
        ([("spark", {"count": 3})], r"spark.count: must be one of"),
    ]:
        with pytest.raises(ValueError, match=message):
            chain.chain_to_scene(registered, bad)
        assert chain.chain_from_scene(registered) == [("blur", {"radius": 0.2})]


def test_operators_add_move_remove(registered, bpy):
    from addon.scene import chain

    assert bpy.ops.rtfx.chain_add(effect="spark") == {"FINISHED"}
    assert bpy.ops.rtfx.chain_add(effect="blur") == {"FINISHED"}
    assert registered.rtfx_chain_index == 1
    assert bpy.ops.rtfx.chain_move(direction="UP") == {"FINISHED"}
    assert [n for n, _ in chain.chain_from_scene(registered)] == ["blur", "spark"]
    assert registered.rtfx_chain_index == 0
    assert bpy.ops.rtfx.chain_move(direction="UP") == {"CANCELLED"}  # already first
    assert bpy.ops.rtfx.chain_remove() == {"FINISHED"}
    assert [n for n, _ in chain.chain_from_scene(registered)] == ["spark"]
    assert bpy.ops.rtfx.chain_remove() == {"FINISHED"}
    assert not bpy.ops.rtfx.chain_remove.poll()  # nothing left to remove


def test_preset_export_and_import_operators(registered, bpy, tmp_path):
    from addon.scene import chain

    given = [("blur", {"radius": 0.05}), ("spark", {"count": 2}, False)]
    chain.chain_to_scene(registered, given)
    path = str(tmp_path / "look.json")
    result = bpy.ops.rtfx.chain_export_preset(filepath=path, preset_name="Look", description="d")
    assert result == {"FINISHED"}
    data = json.loads(open(path, encoding="utf-8").read())
    assert data["name"] == "Look" and data["chain"][1]["enabled"] is False
    assert data["chain"][1]["settings"] == SPARK.settings({"count": 2})

    chain.chain_to_scene(registered, [])
    assert bpy.ops.rtfx.chain_import_preset(filepath=path) == {"FINISHED"}
    back = chain.chain_from_scene(registered, include_disabled=True)
    assert back == [
        ("blur", {"radius": 0.05}, True),
        ("spark", SPARK.settings({"count": 2}), False),
    ]

    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"rtfx_preset": 1, "name": "b", "chain": [{"effect": "x"}]}))
    # An operator's error report reaches a Python caller as RuntimeError; the chain stays.
    with pytest.raises(RuntimeError, match=r"chain\[0\]\.effect: unknown effect 'x'"):
        bpy.ops.rtfx.chain_import_preset(filepath=str(bad))
    assert chain.chain_from_scene(registered, include_disabled=True) == back
    with pytest.raises(RuntimeError, match="cannot read the preset"):
        bpy.ops.rtfx.chain_import_preset(filepath=str(tmp_path / "missing.json"))


def test_register_twice_leaves_nothing_behind(bpy):
    from addon.scene import chain
    from addon.scene import panel as chain_ui

    for _ in range(2):
        chain.register(FAKE)
        chain_ui.register()
        assert hasattr(bpy.types.Scene, "rtfx_chain")
        assert hasattr(bpy.ops.rtfx, "chain_add")
        chain_ui.unregister()
        chain.unregister()
        assert not hasattr(bpy.types.Scene, "rtfx_chain")
        assert not hasattr(bpy.types.Scene, "rtfx_chain_index")
        for name in ("RTFX_PG_chain_item", "RTFX_PG_spark", "RTFX_PT_chain", "RTFX_UL_chain"):
            assert not hasattr(bpy.types, name), name
        assert "rtfx_chain" not in bpy.types.Scene.bl_rna.properties


class FakeLayout:
    """Stands in for a UI layout: records what the panel draws and checks that every
    property and operator it names exists (the panel cannot be drawn headless)."""

    def __init__(self, bpy, log):
        self.bpy, self.log = bpy, log

    def _child(self, *args, **kwargs):
        return FakeLayout(self.bpy, self.log)

    row = column = box = _child

    def separator(self, **kwargs):
        pass

    def label(self, *, text="", icon="NONE"):
        self.log.append(("label", text))

    def prop(self, data, name, **kwargs):
        assert name in data.bl_rna.properties, name
        self.log.append(("prop", name))

    def _operator(self, idname):
        group, name = idname.split(".")
        assert hasattr(getattr(self.bpy.ops, group), name), idname
        self.log.append(("operator", idname))

    def operator(self, idname, **kwargs):
        self._operator(idname)
        return type("Props", (), {})()

    def operator_menu_enum(self, idname, prop, **kwargs):
        self._operator(idname)

    def template_list(self, list_type, list_id, data, prop, active_data, active_prop, **kw):
        assert hasattr(self.bpy.types, list_type), list_type
        assert prop in data.bl_rna.properties and active_prop in active_data.bl_rna.properties
        self.log.append(("list", prop))


def test_panel_draws_the_active_effects_settings(registered, bpy):
    from types import SimpleNamespace

    from addon.scene import chain
    from addon.scene import panel as chain_ui

    chain.chain_to_scene(registered, [("blur", {}), ("spark", {"count": 2})])
    registered.rtfx_chain_index = 1
    log = []
    panel = SimpleNamespace(layout=FakeLayout(bpy, log))
    context = SimpleNamespace(scene=registered)
    assert chain_ui.RTFX_PT_chain.poll(context)
    chain_ui.RTFX_PT_chain.draw(panel, context)
    drawn = [name for kind, name in log if kind == "prop"]
    assert drawn == [p.name for p in SPARK.params]
    assert ("list", "rtfx_chain") in log and ("label", "Spark") in log
    assert ("operator", "rtfx.chain_export_preset") in log
    registered.rtfx_chain_index = 5  # out of range: the list only
    log.clear()
    chain_ui.RTFX_PT_chain.draw(panel, context)
    assert not [entry for entry in log if entry[0] == "prop"]


def test_real_table_round_trip_and_shipped_presets(bpy, empty_scene):
    from addon import presets
    from addon.scene import chain
    from addon.scene import panel as chain_ui

    chain.register()  # the real registry
    chain_ui.register()
    try:
        for name in presets.library():
            assert bpy.ops.rtfx.chain_load_preset(preset=name) == {"FINISHED"}
            want = presets.to_chain(presets.load_library(name), include_disabled=True)
            got = chain.chain_from_scene(empty_scene, include_disabled=True)
            assert [(n, e) for n, _, e in got] == [(n, e) for n, _, e in want]
            for (n, full, _), (_, partial, _) in zip(got, want, strict=True):
                assert full == effects.REGISTRY.effect(n).settings(partial), (name, n)
    finally:
        chain_ui.unregister()
        chain.unregister()


def test_import_preset_reports_hostile_files(registered, bpy, tmp_path):
    """Numbers no float holds, lone surrogates and FIFOs are reported by the operator
    (bpy turns an ERROR report into RuntimeError), never raised from it, and the
    scene's chain stays as it was."""
    import os

    from addon.scene import chain

    chain.chain_to_scene(registered, [("blur", {"radius": 0.05})])
    before = chain.chain_from_scene(registered, include_disabled=True)
    huge = tmp_path / "huge.json"
    huge.write_text('{"rtfx_preset": 1, "name": "h", "chain": [{"effect": "blur", '
                    '"settings": {"radius": 1' + "0" * 399 + '}}]}')
    lone = tmp_path / "lone.json"
    lone.write_text('{"rtfx_preset": 1, "name": "\\ud800", "chain": []}')
    cases = [(huge, "400 digits is too large"), (lone, "lone surrogate")]
    if hasattr(os, "mkfifo"):
        fifo = tmp_path / "pipe.json"
        os.mkfifo(fifo)
        cases.append((fifo, "not a regular file"))
    for path, says in cases:
        with pytest.raises(RuntimeError, match=says):
            bpy.ops.rtfx.chain_import_preset(filepath=str(path))
        assert chain.chain_from_scene(registered, include_disabled=True) == before
