"""The registry of effects and what the rows say about where each setting goes:
registries of one's own, socket rows in interface order, specs that ask for rows by
name, and the places that once restated the table now deriving from it."""

import numpy as np
import pytest

from addon.core import effects
from addon.core.params import Effect, Param, Port
from addon.nodes.graph import Graph, interface


def _unchanged(image, passes, **settings):
    return image


DEMO = Effect(
    "demo", "Demo",
    (
        Param("amount", "float", 0.5, 0.0, 1.0, doc="How much"),
        Param("shape", "int", 2, 1, 4, doc="Passes built", socket=False, variant=True),
        Param("size", "float", 0.1, 0.0, 1.0, doc="Radius", variant=True),
        Param("spread", "float", 0.0, 0.0, 1.0, doc="Near spread", socket_when="near"),
        Param("history", "float", 0.0, 0.0, 0.9, doc="Render path only", socket=False),
    ),
    group="RTFX Demo",
    ports=(
        Port("image", "Image", "RGBA", default=(0.0, 0.0, 0.0, 1.0)),
        Port("fact", "Fact", "BOOLEAN", default=False, after="size", camera="type"),
        Port("depth", "Depth", default=1e10, min=0.0, feed="depth"),
    ),
    entry=_unchanged,
)


def test_a_registry_of_ones_own():
    reg = effects.Registry([DEMO])
    assert list(reg) == [DEMO] and len(reg) == 1 and "demo" in reg
    assert reg.effect("demo") is DEMO and reg.by_group("RTFX Demo") is DEMO
    with pytest.raises(ValueError, match=r"unknown effect 'glare' \(known: demo\)"):
        reg.effect("glare")
    with pytest.raises(ValueError, match="registered twice"):
        effects.Registry([DEMO, DEMO])
    with pytest.raises(ValueError, match="needs an entry point"):
        effects.Registry([Effect("bare", "Bare", ())])


def test_the_real_registry_in_pipeline_order():
    assert effects.REGISTRY.names() == (
        "dof", "heat_haze", "glare", "edges", "illustration", "camera", "projector")
    for effect in effects.REGISTRY:
        assert effect.group.startswith("RTFX ") and callable(effect.entry)
        assert effects.by_group(effect.group) is effect
    assert [e.name for e in effects.REGISTRY if e.stateful] == ["glare"]
    assert effects.by_group("RTFX Water Reflection").name == "water_reflection"
    assert effects.by_group("RTFX Fresnel") is None


def test_sockets_are_ports_first_then_socket_rows_with_their_ports():
    assert [r.name for r in DEMO.sockets()] == ["image", "depth", "amount", "size", "fact",
                                                "spread"]
    # A socket built only for some variants is left out where it is not.
    assert "spread" not in [r.name for r in DEMO.sockets({"near": False})]
    assert "spread" in [r.name for r in DEMO.sockets({"near": True})]
    assert DEMO.variant_settings() == ("shape", "size")
    assert DEMO.socket("fact").camera == "type"
    with pytest.raises(ValueError, match=r"'history' is not a socket of the group"):
        DEMO.socket("history")
    with pytest.raises(ValueError, match="follows unknown setting 'nope'"):
        Effect("x", "X", (), ports=(Port("p", "P", after="nope"),))
    with pytest.raises(ValueError, match="setting 'a' is listed twice"):
        Effect("x", "X", (Param("a", "float", 0.0), Param("a", "float", 0.0)))


def test_a_table_without_a_group_has_no_sockets():
    from addon.core import reduced

    assert reduced.SETTINGS.sockets() == ()


def test_a_spec_asks_for_rows_by_name_and_a_wrong_name_fails_naming_it():
    g = Graph(effect=DEMO)
    assert g.param("amount") == "in.Amount" and g.param("depth") == "in.Depth"
    with pytest.raises(ValueError, match=r"RTFX Demo: 'amout' is not a socket"):
        g.param("amout")
    with pytest.raises(ValueError, match="made without an effect"):
        Graph().param("amount")


def test_the_interface_is_the_socket_rows():
    inputs = interface(DEMO, {"near": True}, size={"name": "Size", "kind": "VALUE", "max": 0.5})
    assert [s["name"] for s in inputs] == ["Image", "Depth", "Amount", "Size", "Fact", "Spread"]
    assert inputs[3] == {"name": "Size", "kind": "VALUE", "max": 0.5}
    amount = inputs[2]
    assert (amount["min"], amount["max"], amount["default"]) == (0.0, 1.0, 0.5)
    assert amount["doc"] == DEMO.param("amount").describe() == "How much; range 0.0 to 1.0"
    with pytest.raises(ValueError, match="no socket row 'history'"):
        interface(DEMO, history={})


def test_one_tooltip_convention():
    p = Param("max_blur", "float", 0.01, 0.0, 0.25, "fraction of frame width", "Largest blur.")
    assert p.describe() == "Largest blur; in fraction of frame width; range 0.0 to 0.25"
    assert p.describe(low=0.0, high=0.0104, extra="built for 20 px") == (
        "Largest blur; in fraction of frame width; range 0 to 0.0104; built for 20 px")


def test_the_lens_rows_say_which_camera_field_fills_them():
    from addon.core import dof
    from addon.scene import camera  # no bpy at import

    assert camera.LENS_KEYS == tuple(p.name for p in dof.EFFECT.params if p.camera)
    assert {"focal_length", "f_stop", "focus_distance", "aperture_ratio"} <= set(camera.LENS_KEYS)
    assert dof.EFFECT.param("f_stop").camera == "dof.aperture_fstop"
    assert {p.feed: p.label for p in dof.EFFECT.ports if p.feed} == {"depth": "Depth"}


def test_settings_of_the_render_path_are_on_no_node():
    from addon.core import dof, glare

    off = {p.name for e in (dof.EFFECT, glare.EFFECT) for p in e.params
           if not p.socket and not p.variant}
    assert off == {"blur_lookup", "table_near", "table_far", "use_camera", "afterimage"}


def test_the_pipeline_runs_the_entry_point_of_the_effect_it_is_given():
    seen = []

    def entry(image, passes, **settings):
        seen.append(settings)
        return image * np.float32(2.0)

    reg = effects.Registry([Effect("double", "Double", (Param("k", "float", 1.0),),
                                   entry=entry)])
    from addon.core import pipeline

    out = pipeline.run([("double", {})], {"image": np.ones((2, 3, 3), np.float32)}, registry=reg)
    assert np.all(out == 2.0) and seen == [{"k": 1.0}]


def test_every_pass_an_effect_can_need_feeds_one_of_its_sockets():
    """The passes an effect needs (always, or for some settings) and the group inputs
    they feed are declared apart (the pipeline needs the first, the node group the
    second): they must name the same passes."""
    for effect in (*effects.REGISTRY, *effects.TABLES):
        if not effect.group:
            continue
        can_need = set(effect.passes) | set(effect.optional_passes)
        fed = {p.feed for p in effect.ports if p.feed}
        assert can_need == fed, effect.name
        for _, (param, value) in effect.optional_passes.items():
            assert value in effect.param(param).choices or effect.param(param).kind == "bool"
