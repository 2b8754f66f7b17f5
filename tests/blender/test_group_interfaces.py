"""One invariant per node group of an effect: the built group's inputs are exactly
its effect's socket rows (``Effect.sockets`` for the variant built), in order, each
with the row's type, default and range (a variant may narrow a range, never widen
it). Built for the defaults and for another value of every row that chooses the
group's structure, so a socket that only some variants have is checked too."""

import math

import pytest

pytestmark = [pytest.mark.blender, pytest.mark.compat]

#: Socket type of each row kind (Param.kind, or Port.kind as it is).
SOCKET_TYPES = {"float": "VALUE", "int": "INT", "bool": "BOOLEAN", "enum": "INT"}
#: Blender stores socket values in single precision.
F32 = 1e-6


def _rows():
    from addon.core import effects

    return [e for e in (*effects.REGISTRY, *effects.TABLES) if e.group]


def _other_value(p):
    """A value of row ``p`` other than its default, or None."""
    if p.choices:
        return next((c for c in reversed(p.choices) if c != p.default), None)
    if p.kind == "bool":
        return not p.default
    if p.kind == "float":
        return p.default + (p.max - p.default) / 2 if p.max is not None else None
    return p.min if p.min != p.default else p.max


def _cases():
    for effect in _rows():
        yield effect.name, {}
        for p in effect.params:
            if p.variant and _other_value(p) is not None:
                yield effect.name, {p.name: _other_value(p)}


def _effect(name):
    return next(e for e in _rows() if e.name == name)


def _close(a, b):
    return math.isclose(float(a), float(b), rel_tol=F32, abs_tol=F32)


def _check(row, sock, narrowed):
    from addon.core.params import Param

    where = f"{row.name} ({row.label})"
    kind = SOCKET_TYPES[row.kind] if isinstance(row, Param) else row.kind
    assert sock.socket_type == {"VALUE": "NodeSocketFloat", "INT": "NodeSocketInt",
                                "BOOLEAN": "NodeSocketBool", "RGBA": "NodeSocketColor",
                                "VECTOR": "NodeSocketVector"}[kind], where
    if kind in ("RGBA", "VECTOR"):
        assert all(_close(a, b) for a, b in zip(sock.default_value, row.default, strict=True)), where
        return
    if kind == "BOOLEAN":
        assert bool(sock.default_value) == bool(row.default), where
        return
    low, high = row.min, row.max
    if isinstance(row, Param) and row.choices and row.kind == "int":
        low, high = min(row.choices), max(row.choices)
    if narrowed:  # a variant may narrow the range and clamp the default into it
        assert low is None or sock.min_value >= low - F32, where
        assert high is None or sock.max_value <= high * (1 + F32), where
        assert _close(sock.default_value, min(max(row.default, sock.min_value), sock.max_value)), where
        return
    if low is not None:
        assert _close(sock.min_value, low), where
    if high is not None:
        assert _close(sock.max_value, high), where
    if row.default is not None:
        assert _close(sock.default_value, row.default), where


@pytest.mark.parametrize("name, settings", list(_cases()),
                         ids=[f"{n}-{'-'.join(f'{k}={v}' for k, v in s.items()) or 'defaults'}"
                              for n, s in _cases()])
def test_group_inputs_are_the_effects_socket_rows(bpy, empty_scene, name, settings):
    from addon import api, compat
    from addon.core.params import Param
    from addon.nodes import builder

    effect = _effect(name)
    try:
        group = api.ensure_node_group(effect.group, **settings)
    except ValueError as exc:
        assert "not built as nodes" in str(exc)  # a quality the group does not build
        return
    variant = builder.meta(group).get("variant")
    rows = effect.sockets(variant)
    inputs = list(compat.interface_sockets(group, "INPUT"))
    assert [s.name for s in inputs] == [r.label for r in rows]
    for row, sock in zip(rows, inputs, strict=True):
        _check(row, sock, narrowed=isinstance(row, Param) and row.variant)
        if isinstance(row, Param):
            assert sock.description.startswith(row.doc.rstrip(".")), row.name


def test_every_effect_with_a_group_is_checked():
    from addon.core import effects

    names = {n for n, _ in _cases()}
    assert {e.name for e in effects.REGISTRY} <= names
    assert "water_reflection" in names


def test_add_effect_takes_rows_by_name_and_refuses_settings_not_on_the_node(bpy, empty_scene):
    from addon import api

    node = api.add_effect(empty_scene, "RTFX Glare", glow_size=0.03, glow_passes=3,
                          weight_source="aov")
    assert node.inputs["Glow Size"].default_value == pytest.approx(0.03)
    assert node.inputs["Glare Weight"].is_linked  # the pass its row feeds
    with pytest.raises(ValueError, match=r"'afterimage' is a setting of the render path"):
        api.add_effect(empty_scene, "RTFX Glare", afterimage=0.5)
    with pytest.raises(ValueError, match=r"no input 'glow_sise'"):
        api.add_effect(empty_scene, "RTFX Glare", glow_sise=0.5)
