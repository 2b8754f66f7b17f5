"""Preset files: strict validation with paths in the errors, atomic saves, round trips,
and the shipped presets checked against the real parameter table."""

import importlib.util
import json
import os
from functools import partial
from types import SimpleNamespace

import pytest

from addon import presets
from addon.core import effects, pipeline
from addon.core.params import Effect, Param


def _unchanged(image, passes, **settings):
    return image


SPARK = Effect(
    "spark",
    "Spark",
    (
        Param("strength", "float", 0.5, 0.0, 10.0, doc="amount"),
        Param("count", "int", 4, 0, 8, choices=(0, 2, 4, 8), doc="rays"),
        Param("passes", "int", 3, 1, 6, doc="passes"),
        Param("wrap", "bool", False, doc="tile"),
        Param("source", "enum", "image", choices=("image", "aov"), doc="weight"),
    ),
    optional_passes={"glare_weight": ("source", "aov")},
    strength="strength",
    entry=_unchanged,
)
BLUR = Effect(
    "blur", "Blur", (Param("radius", "float", 0.01, 0.0, 0.25, doc="r"),), passes=("depth",),
    entry=_unchanged,
)
FAKE = effects.Registry((SPARK, BLUR))
#: The presets functions over the fake registry.
fake = SimpleNamespace(**{
    name: partial(getattr(presets, name), registry=FAKE)
    for name in ("validate", "parse", "dumps", "save_preset", "load_preset", "export_chain",
                 "import_chain", "to_chain", "from_chain")
})


def preset(**over):
    data = {
        "rtfx_preset": 1,
        "name": "Test look",
        "description": "two effects",
        "chain": [
            {"effect": "spark", "enabled": True, "settings": {"strength": 0.6, "count": 8}},
            {"effect": "blur", "settings": {}},
        ],
    }
    data.update(over)
    return data


def item(**settings):
    return preset(chain=[{"effect": "spark", "settings": settings}])


# --- validation --------------------------------------------------------------------


def test_validate_gives_the_canonical_form():
    out = fake.validate(preset(description=None) | {"description": "x"})
    assert out == {
        "rtfx_preset": 1,
        "name": "Test look",
        "description": "x",
        "chain": [
            {"effect": "spark", "enabled": True, "settings": {"strength": 0.6, "count": 8}},
            {"effect": "blur", "enabled": True, "settings": {}},
        ],
    }
    minimal = fake.validate({"rtfx_preset": 1, "name": "m", "chain": []})
    assert minimal["description"] == "" and minimal["chain"] == []
    assert isinstance(fake.validate(item(strength=1))["chain"][0]["settings"]["strength"], float)


BAD = [
    ([], r"^preset: expected an object, got a list"),
    ({"name": "a", "chain": []}, r"^preset: missing key 'rtfx_preset'"),
    (preset(extra=1), r"^preset: unknown key 'extra' \(allowed: rtfx_preset, name"),
    (preset(rtfx_preset=2), r"^rtfx_preset: format version 2 is newer than this RTFX reads \(1\)"),
    (preset(rtfx_preset=True), r"^rtfx_preset: expected a format version"),
    (preset(rtfx_preset="1"), r"^rtfx_preset: expected a format version"),
    (preset(name=""), r"^name: must not be empty"),
    (preset(name=3), r"^name: expected text, got a number"),
    (preset(name="x" * 101), r"^name: longer than 100 characters"),
    (preset(name="a\x00b"), r"^name: contains control characters"),
    (preset(description=["x"]), r"^description: expected text, got a list"),
    (preset(chain={"effect": "spark"}), r"^chain: expected a list, got an object"),
    (preset(chain=[{"effect": "spark"}] * 65), r"^chain: 65 effects, at most 64"),
    (preset(chain=["spark"]), r"^chain\[0\]: expected an object, got text"),
    (preset(chain=[{"settings": {}}]), r"^chain\[0\]: missing key 'effect'"),
    (preset(chain=[{"effect": "spark", "on": True}]), r"^chain\[0\]: unknown key 'on'"),
    (preset(chain=[{"effect": 1}]), r"^chain\[0\]\.effect: expected text"),
    (
        preset(chain=[{"effect": "spark"}, {"effect": "bloom"}]),
        r"^chain\[1\]\.effect: unknown effect 'bloom' \(known: spark, blur\)",
    ),
    (preset(chain=[{"effect": "spark", "enabled": 1}]), r"^chain\[0\]\.enabled: expected true"),
    (
        preset(chain=[{"effect": "spark", "settings": []}]),
        r"^chain\[0\]\.settings: expected an object",
    ),
    (
        item(strenght=1.0),
        r"^chain\[0\]\.settings: unknown setting 'strenght' for spark \(known: strength",
    ),
    (item(strength=11.0), r"^chain\[0\]\.settings\.strength: must be in \[0.0, 10.0\], got 11.0$"),
    (item(strength=-0.1), r"^chain\[0\]\.settings\.strength: must be in"),
    (item(strength="0.5"), r"^chain\[0\]\.settings\.strength: expected a number, got '0.5'"),
    (item(strength=True), r"^chain\[0\]\.settings\.strength: expected a number, got True"),
    (item(strength=None), r"^chain\[0\]\.settings\.strength: expected a number, got None"),
    (item(passes=2.0), r"^chain\[0\]\.settings\.passes: expected a whole number, got 2.0"),
    (item(passes=7), r"^chain\[0\]\.settings\.passes: must be in \[1, 6\], got 7"),
    (item(count=3), r"^chain\[0\]\.settings\.count: must be one of \[0, 2, 4, 8\], got 3"),
    (item(wrap=1), r"^chain\[0\]\.settings\.wrap: expected true or false, got 1"),
    (item(source="alpha"), r"^chain\[0\]\.settings\.source: must be one of \['image', 'aov'\]"),
    (item(source=1), r"^chain\[0\]\.settings\.source: expected text"),
]


@pytest.mark.parametrize("data, message", BAD)
def test_bad_presets_name_the_path(data, message):
    with pytest.raises(ValueError, match=message):
        fake.validate(data)


def test_second_item_errors_point_at_it():
    data = preset()
    data["chain"][1]["settings"] = {"radius": 0.5}
    with pytest.raises(
        ValueError, match=r"^chain\[1\]\.settings\.radius: must be in \[0.0, 0.25\]"
    ):
        fake.validate(data)


# --- parsing text -----------------------------------------------------------------


@pytest.mark.parametrize(
    "text, message",
    [
        ('{"rtfx_preset": 1, "name": "a", "name": "b", "chain": []}', r"duplicate key 'name'"),
        (
            '{"rtfx_preset": 1, "name": "a", "chain": [{"effect": "spark", "settings": {"strength": NaN}}]}',
            r"NaN is not allowed",
        ),
        (
            '{"rtfx_preset": 1, "name": "a", "chain": [{"effect": "blur", "settings": {"radius": Infinity}}]}',
            r"Infinity is not allowed",
        ),
        ('{"rtfx_preset": 1, "name": "a", "chain": [}', r"not valid JSON"),
        ("[" * 100000 + "]" * 100000, r"nested too deeply|expected an object"),
        ("\"__import__('os')\"", r"preset: expected an object, got text"),
        (" " * (presets.MAX_BYTES + 1), r"larger than 262144 bytes"),
    ],
)
def test_parse_rejects(text, message):
    with pytest.raises(ValueError, match=message):
        fake.parse(text)


# --- files --------------------------------------------------------------------------


def test_save_load_round_trip(tmp_path):
    path = tmp_path / "look.json"
    saved = fake.validate(preset(name="Nuit pluvieuse — 夜"))
    assert fake.save_preset(str(path), saved) == str(path)
    assert fake.load_preset(str(path)) == saved
    assert path.read_text(encoding="utf-8").endswith("}\n")
    assert json.loads(path.read_text(encoding="utf-8"))["name"] == "Nuit pluvieuse — 夜"
    assert os.listdir(tmp_path) == ["look.json"]  # no temporary file left


def test_chain_round_trip_keeps_order_flags_and_full_settings(tmp_path):
    chain = [("blur", {"radius": 0.02}), ("spark", {"count": 2}, False), ("spark", {})]
    path = str(tmp_path / "c.json")
    fake.export_chain(path, chain, name="c")
    back = fake.import_chain(path, include_disabled=True)
    assert [(n, e) for n, _, e in back] == [("blur", True), ("spark", False), ("spark", True)]
    assert back[0][1] == {"radius": 0.02}
    assert back[1][1] == SPARK.settings({"count": 2})  # written in full
    assert fake.import_chain(path) == [("blur", {"radius": 0.02}), ("spark", SPARK.defaults())]
    assert pipeline.normalise(back, registry=FAKE) == pipeline.normalise(chain, registry=FAKE)


def test_invalid_preset_is_never_written(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text("old contents", encoding="utf-8")
    with pytest.raises(ValueError, match=r"chain\[0\]\.settings\.strength"):
        fake.save_preset(str(path), item(strength=99.0))
    assert path.read_text(encoding="utf-8") == "old contents"
    with pytest.raises(ValueError, match=r"chain\[0\]: spark.strength: must be in"):
        fake.export_chain(str(path), [("spark", {"strength": 99.0})], name="x")
    assert path.read_text(encoding="utf-8") == "old contents"
    assert sorted(os.listdir(tmp_path)) == ["bad.json"]


def test_load_errors_start_with_the_path(tmp_path):
    missing = str(tmp_path / "missing.json")
    with pytest.raises(ValueError, match=r"missing\.json: cannot read the preset"):
        fake.load_preset(missing)
    big = tmp_path / "big.json"
    big.write_bytes(b" " * (presets.MAX_BYTES + 1))
    with pytest.raises(ValueError, match=r"big\.json: larger than 262144 bytes"):
        fake.load_preset(str(big))
    binary = tmp_path / "image.json"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(ValueError, match=r"image\.json: not UTF-8 text"):
        fake.load_preset(str(binary))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(item(count=5)), encoding="utf-8")
    with pytest.raises(ValueError, match=r"bad\.json: chain\[0\]\.settings\.count: must be one of"):
        fake.load_preset(str(bad))
    with pytest.raises(ValueError, match=r"a folder, not a preset"):
        fake.load_preset(str(tmp_path))


def test_to_chain_of_an_invalid_preset_raises():
    with pytest.raises(ValueError, match=r"chain\[0\]\.effect: unknown effect"):
        fake.to_chain(preset(chain=[{"effect": "nope"}]))


def test_library_names_are_checked():
    with pytest.raises(ValueError, match=r"unknown shipped preset '\.\./x'"):
        presets.library_path("../x")


# --- the shipped presets against the real table --------------------------------------

REAL = all(importlib.util.find_spec(f"addon.core.{m}") for m in ("dof", "glare", "filters"))


@pytest.mark.skipif(not REAL, reason="the effect modules are not all present yet")
def test_shipped_presets_validate():
    names = presets.library()
    assert {"night_rain_city", "soft_dream", "illustration"} <= set(names)
    for name in names:
        p = presets.load_library(name)
        assert p["name"] and p["description"] and p["chain"], name
        chain = presets.to_chain(p)
        assert pipeline.active(chain), f"{name}: no effect would change the image"
        text = presets.dumps(p)
        assert presets.parse(text) == p  # round-trips through text
