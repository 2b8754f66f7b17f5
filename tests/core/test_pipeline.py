"""The pipeline: chain validation, the passes a chain needs, running effects in order,
and the --effects / --set parsers. A registry of fake effects keeps these tests
independent of the real effect modules (``fake`` is the pipeline over it); the last
tests use the real registry."""

import importlib.util
from functools import partial
from types import SimpleNamespace

import numpy as np
import pytest

from addon.core import effects, pipeline
from addon.core.params import Effect, Param

EXACT = 1e-6  # float32 arithmetic on values near 1

CALLS = []
#: Effect name -> the function its entry point calls (a test may swap one).
RUN = {}


def _entry(name):
    return lambda image, passes, /, **kwargs: RUN[name](image, passes, **kwargs)


TINT = Effect(
    "tint",
    "Tint",
    (
        Param("strength", "float", 1.0, 0.0, 10.0, doc="how much"),
        Param("offset", "float", 0.1, -1.0, 1.0, doc="added value"),
    ),
    strength="strength",
    entry=_entry("tint"),
)
SCALE = Effect("scale", "Scale", (Param("factor", "float", 2.0, 0.0, 100.0, doc="gain"),),
               entry=_entry("scale"))
DEPTHY = Effect(
    "depthy",
    "Depthy",
    (Param("amount", "float", 1.0, 0.0, 5.0, doc="depth mix"),),
    passes=("depth",),
    strength="amount",
    entry=_entry("depthy"),
)
GLOW = Effect(
    "glow",
    "Glow",
    (
        Param("strength", "float", 0.5, 0.0, 10.0, doc="glow amount"),
        Param("weight_source", "enum", "none", choices=("none", "aov"), doc="weight"),
        Param("passes", "int", 3, 1, 8, doc="passes"),
        Param("wrap", "bool", False, doc="tile"),
    ),
    optional_passes={"glare_weight": ("weight_source", "aov")},
    strength="strength",
    entry=_entry("glow"),
    stateful=True,
)

def run_tint(image, passes, *, strength, offset):
    CALLS.append(("tint", sorted(passes)))
    return image + np.float32(strength * offset)


def run_scale(image, passes, *, factor):
    CALLS.append(("scale", sorted(passes)))
    return image * np.float32(factor)


def run_depthy(image, passes, *, amount):
    CALLS.append(("depthy", sorted(passes)))
    return image + np.float32(amount) * passes["depth"][..., None]


def run_glow(image, given, /, *, strength, weight_source, passes, wrap, state=None):
    # A setting may be called "passes" (blur pass count): the passes dict is positional.
    assert isinstance(passes, int) and isinstance(wrap, bool)
    CALLS.append(("glow", sorted(given), state))
    w = given["glare_weight"][..., None] if weight_source == "aov" else np.float32(1.0)
    return image * (1 + np.float32(strength) * w)


FAKE = effects.Registry((TINT, SCALE, DEPTHY, GLOW))
#: The pipeline's functions over the fake registry.
fake = SimpleNamespace(**{
    name: partial(getattr(pipeline, name), registry=FAKE)
    for name in ("normalise", "active", "needed_passes", "run", "parse_effects", "parse_set",
                 "describe_passes", "is_identity")
})


@pytest.fixture(autouse=True)
def fake_effects():
    RUN.clear()
    RUN.update(tint=run_tint, scale=run_scale, depthy=run_depthy, glow=run_glow)
    CALLS.clear()
    yield


def frame(h=4, w=5, c=3, value=0.5):
    return np.full((h, w, c), value, np.float32)


# --- normalise -------------------------------------------------------------------


def test_normalise_fills_defaults_and_keeps_order():
    out = fake.normalise([("scale", {}), ("tint", {"offset": 0.25})])
    assert out == [("scale", {"factor": 2.0}), ("tint", {"strength": 1.0, "offset": 0.25})]


def test_normalise_drops_disabled_but_still_validates_them():
    assert fake.normalise([("tint", {}, False), ("scale", {})]) == [("scale", {"factor": 2.0})]
    with pytest.raises(ValueError, match=r"chain\[0\]: tint.strength: must be in \[0.0, 10.0\]"):
        fake.normalise([("tint", {"strength": 11.0}, False)])


@pytest.mark.parametrize(
    "chain, message",
    [
        ("tint", r"chain: expected a list"),
        ([{"effect": "tint"}], r"chain\[0\]: expected \(effect, settings"),
        ([("tint", {}, True, 1)], r"chain\[0\]: .* got 4 values"),
        ([("tint", {}, 1)], r"chain\[0\] \(tint\): enabled must be true or false"),
        ([("tint", [1])], r"chain\[0\] \(tint\): settings must be a dict"),
        ([(3, {})], r"chain\[0\]: effect name must be text"),
        ([("scale", {}), ("nope", {})], r"chain\[1\]: unknown effect 'nope' \(known: tint"),
        ([("tint", {"strenght": 1.0})], r"chain\[0\]: tint: unknown setting 'strenght'"),
        ([("glow", {"passes": 2.5})], r"glow.passes: expected a whole number"),
        ([("glow", {"weight_source": "alpha"})], r"glow.weight_source: must be one of"),
        ([("tint", {"offset": float("nan")})], r"tint.offset: must be finite"),
    ],
)
def test_normalise_rejects_bad_chains(chain, message):
    with pytest.raises(ValueError, match=message):
        fake.normalise(chain)


def test_none_settings_mean_defaults():
    assert fake.normalise([("scale", None)]) == [("scale", {"factor": 2.0})]


# --- needed_passes ---------------------------------------------------------------


def test_empty_chain_needs_only_the_image():
    needed = fake.needed_passes([])
    assert list(needed) == ["image"] and needed["image"]


def test_needed_passes_follow_settings():
    assert list(fake.needed_passes([("glow", {})])) == ["image"]
    assert list(fake.needed_passes([("depthy", {})])) == ["image", "depth"]
    aov = fake.needed_passes([("glow", {"weight_source": "aov"})])
    assert list(aov) == ["image", "glare_weight"]
    assert "weight_source" in aov["glare_weight"][0]
    both = fake.needed_passes([("depthy", {}), ("glow", {"weight_source": "aov"})])
    assert set(both) == {"image", "depth", "glare_weight"}
    assert both["image"] == ["depthy: the rendered colour", "glow: the rendered colour"]


def test_inactive_effects_need_nothing():
    chain = [
        ("depthy", {"amount": 0.0}),
        ("glow", {"weight_source": "aov", "strength": 0.0}),
        ("depthy", {}, False),
    ]
    assert list(fake.needed_passes(chain)) == ["image"]
    assert fake.is_identity(chain)


def test_describe_passes_lines():
    lines = fake.describe_passes([("depthy", {})])
    assert lines[0].startswith("image: ") and lines[1].startswith("depth: depthy")


# --- run -------------------------------------------------------------------------


def test_order_is_respected():
    img = frame(value=0.5)
    a = fake.run([("tint", {"offset": 0.25}), ("scale", {"factor": 2.0})], {"image": img})
    b = fake.run([("scale", {"factor": 2.0}), ("tint", {"offset": 0.25})], {"image": img})
    np.testing.assert_allclose(a, (0.5 + 0.25) * 2.0, atol=EXACT)
    np.testing.assert_allclose(b, 0.5 * 2.0 + 0.25, atol=EXACT)
    assert [c[0] for c in CALLS] == ["tint", "scale", "scale", "tint"]


def test_zero_strength_and_disabled_effects_do_not_run(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("an inactive effect ran")

    monkeypatch.setitem(RUN, "tint", boom)
    monkeypatch.setitem(RUN, "depthy", boom)
    img = frame(value=0.3)
    out = fake.run(
        [("tint", {"strength": 0.0}), ("depthy", {}, False), ("scale", {"factor": 3.0})],
        {"image": img},  # no depth: the disabled effect must not ask for it
    )
    np.testing.assert_allclose(out, 0.9, atol=EXACT)


def test_missing_pass_is_named():
    with pytest.raises(ValueError, match=r"missing the 'depth' pass \(depthy: always uses"):
        fake.run([("depthy", {})], {"image": frame()})
    with pytest.raises(ValueError, match=r"missing the 'glare_weight' pass .*given: depth, image"):
        fake.run(
            [("glow", {"weight_source": "aov"})], {"image": frame(), "depth": np.ones((4, 5))}
        )
    with pytest.raises(ValueError, match=r"missing the 'image' pass"):
        fake.run([], {"depth": np.ones((4, 5))})
    with pytest.raises(ValueError, match=r"missing the 'depth' pass"):
        fake.run([("depthy", {})], {"image": frame(), "depth": None})


def test_effects_get_only_the_passes_they_need():
    weight = np.full((4, 5), 2.0, np.float32)
    passes = {"image": frame(value=1.0), "glare_weight": weight, "depth": np.ones((4, 5))}
    plain = fake.run([("glow", {"strength": 0.5})], passes)
    np.testing.assert_allclose(plain, 1.5, atol=EXACT)  # the weight was not used
    weighted = fake.run([("glow", {"strength": 0.5, "weight_source": "aov"})], passes)
    np.testing.assert_allclose(weighted, 2.0, atol=EXACT)
    assert CALLS[0][1] == [] and CALLS[1][1] == ["glare_weight"]


def test_scalar_passes_accept_a_channel_axis_and_sizes_must_match():
    depth = np.arange(20, dtype=np.float32).reshape(4, 5, 1)
    out = fake.run([("depthy", {"amount": 1.0})], {"image": frame(value=0.0), "depth": depth})
    np.testing.assert_allclose(out[..., 1], depth[..., 0], atol=EXACT)
    with pytest.raises(
        ValueError, match=r"passes\['depth'\]: size 5x4 \(HxW\) does not match the image, 4x5"
    ):
        fake.run([("depthy", {})], {"image": frame(), "depth": np.ones((5, 4))})
    with pytest.raises(
        ValueError, match=r"passes\['depth'\]: expected shape \(H, W\) or \(H, W, 1\)"
    ):
        fake.run([("depthy", {})], {"image": frame(), "depth": np.ones((4, 5, 3))})
    with pytest.raises(
        ValueError, match=r"passes\['image'\]: expected shape \(H, W, C\) with C = 3 or 4"
    ):
        fake.run([], {"image": np.ones((4, 5))})
    with pytest.raises(ValueError, match=r"passes: expected a dict"):
        fake.run([], [frame()])


def test_inputs_are_never_modified(monkeypatch):
    img = frame(value=0.5)
    img[0, 0, 0] = np.nan
    depth = np.ones((4, 5), np.float32)
    before_img, before_depth = img.copy(), depth.copy()

    def scribbler(image, passes, *, amount):
        passes["depth"][0, 0] = 99.0  # must fail: passes reach effects read-only
        return image

    out = fake.run([("depthy", {}), ("scale", {})], {"image": img, "depth": depth})
    assert out is not img
    np.testing.assert_array_equal(img, before_img)
    np.testing.assert_array_equal(depth, before_depth)
    monkeypatch.setitem(RUN, "depthy", scribbler)
    with pytest.raises(ValueError, match="read-only"):
        fake.run([("depthy", {})], {"image": img, "depth": depth})
    np.testing.assert_array_equal(depth, before_depth)


def test_identity_chain_returns_a_sanitised_copy():
    img = frame(value=0.25)
    img[1, 1] = [np.nan, np.inf, -np.inf]
    img[2, 2] = [1e30, -1e30, 7.0]
    out = fake.run([], {"image": img})
    assert out.dtype == np.float32 and out.shape == img.shape
    np.testing.assert_array_equal(out[1, 1], [0.0, 65504.0, 0.0])
    np.testing.assert_array_equal(out[2, 2], [65504.0, -65504.0, 7.0])
    assert np.all(out[0] == 0.25)


@pytest.mark.parametrize(
    "shape", [(1, 1, 3), (1, 7, 4), (7, 1, 3), (3, 5, 4), (0, 5, 3), (4, 0, 4)]
)
def test_hard_sizes(shape):
    img = np.full(shape, 0.5, np.float32)
    depth = np.full(shape[:2], 1e10, np.float32)
    chain = [("tint", {}), ("depthy", {"amount": 0.0}), ("glow", {}), ("scale", {})]
    out = fake.run(chain, {"image": img, "depth": depth})
    assert out.shape == shape and out.dtype == np.float32
    assert np.all(np.isfinite(out))
    if out.size:
        np.testing.assert_allclose(out, (0.5 + 0.1) * 1.5 * 2.0, rtol=EXACT)


def test_nan_and_inf_never_reach_the_output():
    img = frame(value=0.5)
    img[0, 0] = np.nan
    img[3, 4] = np.inf
    img[2, 2] = 1e30
    out = fake.run([("glow", {"strength": 10.0}), ("scale", {"factor": 100.0})], {"image": img})
    # sanitised to 65504, then x11 x100: still finite in float32
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out[0, 0], 0.0)
    np.testing.assert_allclose(out[1, 1], 0.5 * 11 * 100, rtol=EXACT)


def test_rgba_keeps_its_channels():
    img = frame(c=4, value=0.5)
    out = fake.run([("scale", {"factor": 3.0})], {"image": img})
    assert out.shape == (4, 5, 4)


def test_result_never_aliases_the_input(monkeypatch):
    img = frame(value=0.5)
    monkeypatch.setitem(RUN, "scale", lambda image, passes, **k: image)
    for chain in ([], [("scale", {})]):
        out = fake.run(chain, {"image": img})
        assert not np.may_share_memory(out, img) and out.flags.writeable
        out[...] = 7.0
        assert np.all(img == 0.5)


def test_wrong_shape_from_an_effect_is_reported(monkeypatch):
    monkeypatch.setitem(RUN, "scale", lambda image, passes, **k: image[:1])
    with pytest.raises(RuntimeError, match=r"scale: returned shape \(1, 5, 3\)"):
        fake.run([("scale", {})], {"image": frame()})


def test_afterimage_goes_only_to_effects_that_take_it():
    state = object()
    fake.run([("glow", {}), ("scale", {})], {"image": frame()}, afterimage=state)
    assert CALLS[0] == ("glow", [], state)
    fake.run([("glow", {})], {"image": frame()})
    assert CALLS[-1] == ("glow", [], None)


# --- parse_effects / parse_set ----------------------------------------------------


def test_parse_effects():
    assert fake.parse_effects("tint, glow,depthy") == ["tint", "glow", "depthy"]
    assert fake.parse_effects("  ") == []
    with pytest.raises(ValueError, match=r"--effects: unknown effect 'blom' \(known: tint"):
        fake.parse_effects("tint,blom")
    with pytest.raises(ValueError, match="empty effect name"):
        fake.parse_effects("tint,,glow")
    with pytest.raises(ValueError, match="'tint' is listed twice"):
        fake.parse_effects("tint,tint")


def test_parse_set_parses_with_the_table_and_leaves_the_chain_alone():
    chain = [("glow", {"strength": 1.0}), ("tint", {}, False), ("glow", {})]
    out = fake.parse_set(
        ["glow.strength=0.6", "glow.wrap=true", "glow.weight_source=aov", "tint.offset=-0.5"], chain
    )
    assert chain == [("glow", {"strength": 1.0}), ("tint", {}, False), ("glow", {})]
    expected_glow = {"strength": 0.6, "wrap": True, "weight_source": "aov"}
    assert out == [
        ("glow", expected_glow),
        ("tint", {"offset": -0.5}, False),
        ("glow", expected_glow),
    ]
    assert fake.parse_set("glow.passes=4", chain)[0][1]["passes"] == 4


@pytest.mark.parametrize(
    "item, message",
    [
        ("glow.strength", r"expected effect.setting=value"),
        ("strength=1", r"expected effect.setting=value"),
        ("glow.a.b=1", r"expected effect.setting=value"),
        ("blom.strength=1", r"unknown effect 'blom'"),
        ("glow.strenght=1", r"glow: unknown setting 'strenght' \(known: strength, weight_source"),
        ("glow.strength=abc", r"glow.strength: expected a number \(plain decimal, .*got 'abc'"),
        ("glow.strength=11", r"glow.strength: must be in \[0.0, 10.0\], got 11.0"),
        ("glow.strength=nan", r"glow.strength: expected a number .*got 'nan'"),
        ("glow.strength=1_0", r"glow.strength: expected a number .*got '1_0'"),
        ("glow.strength=\uff11", r"glow.strength: expected a number"),
        ("glow.passes=2.5", r"glow.passes: expected a whole number"),
        ("glow.wrap=maybe", r"glow.wrap: expected true or false"),
        ("glow.weight_source=alpha", r"glow.weight_source: must be one of \['none', 'aov'\]"),
        ("depthy.amount=1", r"effect 'depthy' is not in the chain \(glow\)"),
    ],
)
def test_parse_set_rejects(item, message):
    with pytest.raises(ValueError, match=message) as info:
        fake.parse_set([item], [("glow", {})])
    assert str(info.value).startswith(f"--set {item!r}: ")


# --- the real effect table ----------------------------------------------------------

REAL = all(importlib.util.find_spec(f"addon.core.{m}") for m in ("dof", "glare", "filters"))
real_table = pytest.mark.skipif(not REAL, reason="the effect modules are not all present yet")


@pytest.fixture
def real():
    """The real registry (the default of every pipeline function)."""
    return effects.REGISTRY


@real_table
def test_needed_passes_of_the_real_effects(real):
    assert list(pipeline.needed_passes([("glare", {"weight_source": "image"})])) == ["image"]
    assert list(pipeline.needed_passes([("dof", {})])) == ["image", "depth"]
    weighted = pipeline.needed_passes([("glare", {"weight_source": "aov"})])
    assert list(weighted) == ["image", "glare_weight"]
    assert list(pipeline.needed_passes([("dof", {"max_blur": 0.0})])) == ["image"]
    assert list(pipeline.needed_passes([("glare", {"weight_source": "aov", "strength": 0.0})])) == [
        "image"
    ]


def test_extra_arguments_reach_their_effect(monkeypatch):
    seen = []

    def scale_with_bias(image, passes, *, factor, bias=0.0):
        seen.append(bias)
        return image * np.float32(factor) + np.float32(bias)

    monkeypatch.setitem(RUN, "scale", scale_with_bias)
    chain = [("scale", {"factor": 1.0}), ("tint", {}), ("scale", {"factor": 1.0})]
    out = fake.run(chain, {"image": frame(value=0.0)}, extra={"scale": {"bias": 1.0}})
    np.testing.assert_allclose(out, 2.1, atol=EXACT)
    assert seen == [1.0, 1.0]
    with pytest.raises(ValueError, match=r"extra\['scale'\]: 'factor' is a setting of the chain"):
        fake.run(chain, {"image": frame()}, extra={"scale": {"factor": 3.0}})
    with pytest.raises(ValueError, match=r"unknown effect 'nope'"):
        fake.run(chain, {"image": frame()}, extra={"nope": {}})
    with pytest.raises(ValueError, match=r"extra: expected a dict"):
        fake.run(chain, {"image": frame()}, extra=[1])


def scene(h=27, w=48):
    """A small synthetic frame: grey ramp, one very bright lamp, depth from 1 m to the
    1e10 background, and a glare-weight mask on the lamp."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    img = np.repeat((0.2 + 0.3 * x / w)[..., None], 3, axis=2)
    img[h // 2 - 1 : h // 2 + 2, w // 3 - 1 : w // 3 + 2] = 40.0
    depth = 1.0 + 30.0 * x / w
    depth[:, -5:] = 1e10
    weight = np.zeros((h, w), np.float32)
    weight[h // 2 - 1 : h // 2 + 2, w // 3 - 1 : w // 3 + 2] = 1.0
    return {"image": img, "depth": depth.astype(np.float32), "glare_weight": weight}


def all_effects():
    return [(name, {}) for name in effects.REGISTRY.names()]


@real_table
def test_shipped_presets_run(real):
    from addon import presets

    passes = scene()
    for name in presets.library():
        chain = presets.to_chain(presets.load_library(name))
        out = pipeline.run(chain, passes)
        assert out.shape == passes["image"].shape and np.all(np.isfinite(out)), name
        assert np.abs(out - passes["image"]).max() > 0.01, f"{name} changed nothing"


@real_table
def test_dispatch_reaches_the_real_entry_points(real):
    from addon.core import glare

    passes = scene()
    chain = [("glare", {"weight_source": "aov", "strength": 1.0})]
    direct = glare.apply(
        passes["image"], {"glare_weight": passes["glare_weight"]}, strength=1.0, weight_source="aov"
    )
    np.testing.assert_array_equal(pipeline.run(chain, passes), direct)
    # DOF with an orthographic camera has no depth blur: the frame comes back as it was.
    out = pipeline.run([("dof", {"max_blur": 0.05})], passes, extra={"dof": {"ortho": True}})
    np.testing.assert_allclose(out, passes["image"], atol=1e-5)


@real_table
@pytest.mark.parametrize("shape", [(1, 1), (1, 9), (9, 1), (5, 7), (0, 4)])
def test_every_real_effect_on_hard_input(real, shape):
    img = np.full(shape + (4,), 0.5, np.float32)
    if img.size:
        img.reshape(-1, 4)[0] = [np.nan, np.inf, -np.inf, 1.0]
        img.reshape(-1, 4)[-1] = [1e30, 0.0, 2.0, 0.0]
    depth = np.zeros(shape, np.float32)  # z = 0 everywhere but the background
    if depth.size:
        depth.reshape(-1)[-1] = 1e10
    passes = {"image": img, "depth": depth, "glare_weight": np.ones(shape, np.float32)}
    out = pipeline.run(all_effects(), passes)
    assert out.shape == img.shape and np.all(np.isfinite(out))
