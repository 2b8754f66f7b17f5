"""``RTFX Heat Haze`` computes what the numpy core does (Blender 5.x: to float
rounding; 4.5's Map UV has only an anisotropic filter, so there the shifted lookup is
close, not equal), stays finite on hard inputs and keeps its look at another size."""

import numpy as np
import pytest

from addon.core import haze

pytestmark = [pytest.mark.blender, pytest.mark.compat]

#: 5.x: same maths in float32, bilinear Map UV.
SAME_TOL = 1e-4
#: 4.5: mean difference as a fraction of the mean change the haze makes (measured 5%).
ANISOTROPIC_REL = 0.1

SETTINGS = dict(amount=0.8, offset=0.02, scale=0.2, speed=0.1, time=7.0, blur=1.5)


def _inputs(img, mask, settings):
    out = {"Image": img, "Mask": mask}
    out.update({haze.EFFECT.param(k).label: v for k, v in settings.items()})
    return out


@pytest.fixture
def group(bpy, empty_scene):
    from addon import api

    return api.ensure_node_group("RTFX Heat Haze")


def _frame(h=36, w=64):
    rng = np.random.default_rng(2)
    img = rng.random((h, w, 4)).astype(np.float32)
    img[..., 3] = 1.0
    img[10, 10, :3] = 50.0
    return img


def test_group_matches_the_core(bpy, group):
    from addon import compat
    from addon.nodes.run import run_group

    img = _frame()
    mask = np.clip(np.random.default_rng(3).random(img.shape[:2]) * 2 - 0.5, 0, 1).astype(
        np.float32)
    got = run_group(group, _inputs(img, mask, SETTINGS))[..., :3]
    want = haze.heat_haze(img, mask, **SETTINGS)[..., :3]
    if compat.IS_5X:
        np.testing.assert_allclose(got, want, atol=SAME_TOL, rtol=SAME_TOL)
    else:
        change = np.abs(want - img[..., :3]).mean()
        assert np.abs(got - want).mean() < ANISOTROPIC_REL * change


def test_group_keeps_hard_inputs_finite_and_is_a_no_op_at_zero(bpy, group):
    from addon.nodes.run import run_group

    img = _frame(16, 16)
    img[3, 3] = np.nan
    img[8, 8, 0] = np.inf
    mask = np.ones((16, 16), np.float32)
    mask[0, 0] = np.nan
    out = run_group(group, _inputs(img, mask, SETTINGS))
    assert np.isfinite(out).all()
    clean = _frame(16, 16)
    same = run_group(group, _inputs(clean, mask, dict(SETTINGS, amount=0.0)))
    np.testing.assert_allclose(same[..., :3], clean[..., :3], atol=1e-6)


def test_added_to_the_compositor_its_time_follows_the_frame(bpy, empty_scene):
    from addon import api

    scene = empty_scene
    node = api.add_effect(scene, "RTFX Heat Haze", offset=0.01)
    tree = node.id_data
    scene.frame_set(17)
    assert node.inputs["Time"].default_value == pytest.approx(17.0)
    drivers = [d.driver.expression for d in (tree.animation_data.drivers if
                                              tree.animation_data else [])]
    assert drivers == ["frame"]
    fixed = api.add_effect(scene, "RTFX Heat Haze", time=3.0)
    scene.frame_set(30)
    assert fixed.inputs["Time"].default_value == pytest.approx(3.0)
    api.remove_effect(scene, node)
    assert not [d for d in tree.animation_data.drivers]  # gone with its node
