"""The talk's depth-to-blur table as a depth-of-field option in Blender: a menu in the
chain's settings, stored with the scene, and its error stated in the chain panel."""

import pytest

pytestmark = [pytest.mark.blender, pytest.mark.compat]


@pytest.fixture
def registered(bpy, empty_scene):
    from addon.util.session import registered as session

    with session():
        yield empty_scene


def test_the_chain_offers_the_table_and_states_its_error(bpy, registered):
    from addon.scene import chain
    from addon.scene import panel as chain_ui

    scene = registered
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    scene.render.resolution_percentage = 50
    item = chain.add_effect(scene, "dof", {"blur_lookup": "table_w", "use_camera": False})
    group = chain.settings_group(item)
    assert group.blur_lookup == "table_w"
    keys = [e.identifier for e in group.bl_rna.properties["blur_lookup"].enum_items]
    assert keys == ["exact", "table_z", "table_w"]
    lines = chain_ui._notes(item, scene)
    assert len(lines) == 2 and "at 960x540" in lines[0] and "mistake" in lines[1]
    group.blur_lookup = "exact"
    assert chain_ui._notes(item, scene) == []
    group.blur_lookup = "table_z"
    group.table_near, group.table_far = 50.0, 10.0
    assert "must be greater" in chain_ui._notes(item, scene)[0]
    assert chain.chain_from_scene(scene)[0][1]["blur_lookup"] == "table_z"
