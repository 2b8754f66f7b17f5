"""The checked chain value: made once where a chain enters, frozen, taken as it is by
the pipeline (nothing checked again per frame), changed only by making a new one."""

import numpy as np
import pytest

from addon.core import effects, pipeline
from addon.core.chain import Chain
from addon.core.params import Effect, Param


def _add(image, passes, *, amount, **_):
    return image + np.float32(amount)


ADD = Effect("add", "Add", (Param("amount", "float", 0.5, -1.0, 1.0),
                            Param("lens", "float", 50.0, 1.0, 100.0)),
             strength="amount", entry=_add)
DEPTH = Effect("depthy", "Depthy", (Param("amount", "float", 1.0, 0.0, 2.0),),
               passes=("depth",), strength="amount", entry=_add)
REG = effects.Registry((ADD, DEPTH))


@pytest.fixture
def counted(monkeypatch):
    """How often each effect's settings were checked."""
    calls = []
    original = Effect.settings

    def settings(self, given=None):
        calls.append(self.name)
        return original(self, given)

    monkeypatch.setattr(Effect, "settings", settings)
    return calls


def test_of_checks_every_item_once_and_freezes_it(counted):
    chain = Chain.of([("add", {"amount": 0.25}), ("depthy", {}, False)], registry=REG)
    assert counted == ["add", "depthy"]
    assert [s.name for s in chain.steps] == ["add", "depthy"]
    assert dict(chain.steps[0].settings) == {"amount": 0.25, "lens": 50.0}
    with pytest.raises(TypeError):
        chain.steps[0].settings["amount"] = 1.0  # read-only
    assert Chain.of(chain) is chain  # already checked: as it is
    assert list(chain) == [("add", {"amount": 0.25, "lens": 50.0}, True),
                           ("depthy", {"amount": 1.0}, False)]


def test_errors_name_the_item_even_when_it_is_off():
    with pytest.raises(ValueError, match=r"chain\[1\]: depthy.amount: must be in \[0.0, 2.0\]"):
        Chain.of([("add", {}), ("depthy", {"amount": 3.0}, False)], registry=REG)
    with pytest.raises(ValueError, match=r"chain\[0\]: unknown effect 'glare' \(known: add"):
        Chain.of([("glare", {})], registry=REG)
    with pytest.raises(ValueError, match=r"chain\[0\] \(add\): settings must be a dict"):
        Chain.of([("add", [1])], registry=REG)


def test_active_steps_and_passes():
    chain = Chain.of([("add", {"amount": 0.0}), ("depthy", {}), ("add", {}, False)],
                     registry=REG)
    assert [s.name for s in chain.active()] == ["depthy"]
    assert chain.uses("depthy") and not chain.uses("add")
    assert list(chain.needed_passes()) == ["image", "depth"]
    assert pipeline.needed_passes(chain) == chain.needed_passes()


def test_run_checks_a_chain_nothing_more(counted):
    passes = {"image": np.zeros((2, 3, 3), np.float32), "depth": np.ones((2, 3), np.float32)}
    items = [("add", {"amount": 0.25}), ("depthy", {"amount": 0.5})]
    chain = Chain.of(items, registry=REG)
    counted.clear()
    out = pipeline.run(chain, passes, registry=REG)
    assert counted == []  # not once per frame, not once per step
    np.testing.assert_allclose(out, 0.75)
    # Plain items are checked once each on the way in, as before.
    np.testing.assert_array_equal(pipeline.run(items, passes, registry=REG), out)
    assert counted == ["add", "depthy"]


def test_updated_checks_only_the_steps_it_changes(counted):
    chain = Chain.of([("add", {}), ("depthy", {})], registry=REG)
    counted.clear()
    lens = chain.updated(lambda name, s: {**s, "lens": 85.0} if name == "add" else s)
    assert counted == ["add"]
    assert lens.steps[0].settings["lens"] == 85.0 and lens.steps[1] is chain.steps[1]
    assert chain.steps[0].settings["lens"] == 50.0  # the old chain is as it was
    with pytest.raises(ValueError, match=r"add.lens: must be in \[1.0, 100.0\]"):
        chain.updated(lambda name, s: {**s, "lens": 500.0})


def test_the_real_chain_from_a_preset():
    from addon import presets

    chain = Chain.of(presets.to_chain(presets.load_library("night_rain_city")))
    assert chain.steps and all(s.effect is effects.REGISTRY.effect(s.name) for s in chain.steps)
