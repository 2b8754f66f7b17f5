"""Building RTFX node groups: idempotent, rebuilt in place when stale, nothing left
behind on failure; the scripting API wires effects in and out of the compositor."""

import pytest

pytestmark = [pytest.mark.blender, pytest.mark.compat]


@pytest.fixture
def api(bpy, empty_scene):
    from addon import api as module

    return module


def _groups(bpy):
    return sorted(g.name for g in bpy.data.node_groups)


def test_every_group_builds(api, bpy):
    from addon import compat

    for name in api.group_names():
        group = api.ensure_node_group(name)
        assert group.name == name
        outputs = [s.name for s in compat.interface_sockets(group, "OUTPUT")]
        if name in api.group_names(compat.COMPOSITOR):
            assert group.bl_idname == "CompositorNodeTree" and "Image" in outputs
        else:
            assert group.bl_idname == "ShaderNodeTree" and outputs


def test_glare_weight_writes_the_aov(api, bpy):
    group = api.ensure_node_group("RTFX Glare Weight")
    aov = [n for n in group.nodes if n.bl_idname == "ShaderNodeOutputAOV"]
    assert [n.aov_name for n in aov] == [api.GLARE_AOV]
    assert aov[0].inputs["Value"].is_linked
    with pytest.raises(ValueError, match="shader group"):
        api.add_effect(bpy.context.scene, "RTFX Glare Weight")


def test_fresnel_mixes_specular_and_diffuse(api, bpy):
    from addon import compat

    group = api.ensure_node_group("RTFX Fresnel")
    mix = [n for n in group.nodes if n.bl_idname == "ShaderNodeMix"]
    assert len(mix) == 1 and mix[0].data_type == "RGBA"
    material = bpy.data.materials.new("probe")
    node = compat.shader_tree(material).nodes.new("ShaderNodeGroup")
    node.node_tree = group
    assert node.inputs["Strength"].default_value == pytest.approx(0.957)


def test_ensure_is_idempotent(api, bpy):
    first = api.ensure_node_group("RTFX Glare", streaks=0)
    before = _groups(bpy)
    again = api.ensure_node_group("RTFX Glare", streaks=0, strength=2.0)
    assert again == first
    assert _groups(bpy) == before


def test_a_group_built_by_another_blender_version_is_rebuilt(api, bpy):
    """A group from another version (appended from a library, or in a file saved by
    it) has that version's nodes: the hash names the version, so it is not reused."""
    from addon.nodes import builder
    from addon.nodes.specs import SPECS

    spec = SPECS["RTFX Edges"]()
    first = api.ensure_node_group("RTFX Edges")
    mine = first[builder.HASH_KEY]
    other = (4, 5) if bpy.app.version[:2] != (4, 5) else (5, 0)
    assert builder.spec_hash(spec, other) != mine == builder.spec_hash(spec)
    first[builder.HASH_KEY] = builder.spec_hash(spec, other)
    again = api.ensure_node_group("RTFX Edges")
    assert again[builder.HASH_KEY] == mine and again.name == "RTFX Edges"
    assert builder.find("RTFX Edges") == again


def test_stale_group_is_rebuilt_in_place_keeping_users(api, bpy):
    from addon import compat

    scene = bpy.context.scene
    node = api.add_effect(scene, "RTFX Glare", streaks=0, strength=0.8)
    group = node.node_tree
    small = len(group.nodes)
    rebuilt = api.ensure_node_group("RTFX Glare", streaks=2)
    assert rebuilt.name == "RTFX Glare"
    assert len(rebuilt.nodes) > small
    assert node.node_tree == rebuilt
    assert node.inputs["Strength"].default_value == pytest.approx(0.8)
    out = compat.output_socket(compat.compositor_tree(scene))
    assert out.links[0].from_node == node
    assert node.inputs["Image"].is_linked
    assert [g.name for g in bpy.data.node_groups].count("RTFX Glare") == 1


def test_failure_leaves_no_half_built_group(api, bpy):
    from addon.nodes import builder

    before = _groups(bpy)
    spec = {"name": "RTFX Broken", "kind": "compositor", "version": 1,
            "inputs": [{"name": "Image", "kind": "RGBA"}],
            "outputs": [{"name": "Image", "kind": "RGBA"}],
            "nodes": [("m", "ShaderNodeMath", {})],
            "links": [("in.Image", "m.#0"), ("m.Value", "nowhere.Image")]}
    with pytest.raises(builder.SpecError, match="nowhere"):
        builder.ensure(spec)
    assert _groups(bpy) == before


def test_failed_rebuild_keeps_the_old_group(api, bpy):
    from addon.nodes import builder

    good = builder.ensure({"name": "RTFX Probe", "version": 1,
                           "inputs": [{"name": "Image", "kind": "RGBA"}],
                           "outputs": [{"name": "Image", "kind": "RGBA"}],
                           "links": [("in.Image", "out.Image")]})
    bad = {"name": "RTFX Probe", "version": 2, "nodes": [("x", "NoSuchNode", {})]}
    with pytest.raises(builder.SpecError, match="NoSuchNode"):
        builder.ensure(bad)
    assert bpy.data.node_groups["RTFX Probe"] == good
    assert len(good.nodes) == 2


def test_add_and_remove_restore_the_tree(api, bpy):
    from addon import compat

    scene = bpy.context.scene
    view_layer = scene.view_layers[0]
    tree = compat.compositor_tree(scene)
    rl = tree.nodes.new("CompositorNodeRLayers")
    tree.links.new(rl.outputs["Image"], compat.output_socket(tree))

    def state():
        return (sorted(n.name for n in tree.nodes),
                sorted((lk.from_node.name, lk.from_socket.name, lk.to_node.name)
                       for lk in tree.links),
                view_layer.use_pass_z, [a.name for a in view_layer.aovs])

    before = state()
    assert not view_layer.use_pass_z
    dof = api.add_effect(scene, "RTFX Z Defocus", f_stop=2.0)
    assert view_layer.use_pass_z
    assert dof.inputs["Depth"].is_linked
    glare = api.add_effect(scene, "RTFX Glare", weight_source="aov", streaks=0)
    assert [a.name for a in view_layer.aovs] == [api.GLARE_AOV]
    assert glare.inputs["Image"].links[0].from_node == dof
    passes = {row[0] for row in api.effect_passes(scene)}
    assert {"Depth", api.GLARE_AOV} <= passes
    api.remove_effect(scene, glare)
    api.remove_effect(scene, dof)
    assert state() == before


def test_add_effect_without_weight_enables_no_aov(api, bpy):
    scene = bpy.context.scene
    api.add_effect(scene, "RTFX Glare", streaks=0)
    assert len(scene.view_layers[0].aovs) == 0
    assert not scene.view_layers[0].use_pass_z


def test_unknown_names_are_clear_errors(api, bpy):
    with pytest.raises(ValueError, match="unknown RTFX node group"):
        api.ensure_node_group("RTFX Nothing")
    with pytest.raises(ValueError, match="no input 'bogus'"):
        api.add_effect(bpy.context.scene, "RTFX Glare", streaks=0, bogus=1.0)
    with pytest.raises(ValueError, match="sensor_fit: must be one of AUTO"):
        api.add_effect(bpy.context.scene, "RTFX Z Defocus", sensor_fit="SIDEWAYS")


def test_add_effect_takes_a_sensor_fit_name(api, bpy):
    node = api.add_effect(bpy.context.scene, "RTFX Z Defocus", sensor_fit="vertical")
    assert node.inputs["Sensor Fit"].default_value == 2


def test_example_scene_passes_and_restore(bpy):
    import os

    from addon import api, compat

    path = os.path.join(os.path.dirname(__file__), "..", "..", "example_blends",
                        "night_street.blend")
    if not os.path.exists(path):
        pytest.skip("example_blends/night_street.blend has not been generated")
    bpy.ops.wm.open_mainfile(filepath=path)
    scene = bpy.context.scene
    view_layer = scene.view_layers[0]

    def state():
        tree = compat.compositor_tree(scene, create=False)
        nodes = sorted(n.name for n in tree.nodes) if tree is not None else None
        return nodes, view_layer.use_pass_z, sorted(a.name for a in view_layer.aovs)

    before = state()
    dof = api.add_effect(scene, "RTFX Z Defocus")
    glare = api.add_effect(scene, "RTFX Glare", weight_source="aov", streaks=4)
    z_needed = not before[1]
    assert view_layer.use_pass_z
    assert sorted(a.name for a in view_layer.aovs) == sorted({*before[2], api.GLARE_AOV})
    enabled = [kind for kind, _ in __import__("json").loads(dof["rtfx_effect"])["passes"]]
    enabled += [kind for kind, _ in __import__("json").loads(glare["rtfx_effect"])["passes"]]
    assert sorted(enabled) == sorted((["depth"] if z_needed else []) +
                                     ([] if api.GLARE_AOV in before[2] else ["aov"]))
    api.remove_effect(scene, glare)
    api.remove_effect(scene, dof)
    assert state() == before


def test_defocus_max_blur_socket_covers_what_is_built(api, bpy):
    from addon import compat
    from addon.core import dof
    from addon.nodes.specs import dof as spec

    def socket(group):
        return next(s for s in compat.interface_sockets(group, "INPUT") if s.name == "Max Blur")

    group = api.ensure_node_group("RTFX Z Defocus", width=1920, max_blur=0.01)
    levels = dof.levels_needed(0.01 * 1920)
    limit = spec.max_blur_built(levels, 1920)
    assert 0.01 <= limit < dof.EFFECT.param("max_blur").max
    assert socket(group).max_value == pytest.approx(limit, rel=1e-6)
    assert f"{limit:g}" in socket(group).description and "1920 px" in socket(group).description
    # A larger Max Blur rebuilds it with the levels that value needs.
    group = api.ensure_node_group("RTFX Z Defocus", width=1920, max_blur=0.2)
    assert 0.2 <= socket(group).max_value <= dof.EFFECT.param("max_blur").max
    # Add Effect builds for the scene's own width.
    bpy.context.scene.render.resolution_x, bpy.context.scene.render.resolution_percentage = 640, 50
    node = api.add_effect(bpy.context.scene, "RTFX Z Defocus", max_blur=0.05)
    assert f"{spec.max_blur_built(dof.levels_needed(0.05 * 320), 320):g}" in \
        socket(node.node_tree).description


def test_defocus_group_refuses_a_quality_it_does_not_build(api):
    with pytest.raises(ValueError, match="quality"):
        api.ensure_node_group("RTFX Z Defocus", quality="best")
