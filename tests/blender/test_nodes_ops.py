"""Operators of the RTFX node groups: add effects, sync and drive the camera."""

import pytest

pytestmark = [pytest.mark.blender, pytest.mark.compat]


@pytest.fixture
def registered(bpy, empty_scene):
    from addon.nodes import ops, panel

    ops.register()
    panel.register()
    yield ops
    panel.unregister()
    ops.unregister()


def _camera(bpy, scene):
    data = bpy.data.cameras.new("cam")
    obj = bpy.data.objects.new("cam", data)
    scene.collection.objects.link(obj)
    scene.camera = obj
    data.lens, data.dof.aperture_fstop, data.dof.focus_distance = 85.0, 1.8, 3.0
    return obj


def test_sync_camera_fills_and_drives_inputs(bpy, registered):
    from addon import compat

    scene = bpy.context.scene
    cam = _camera(bpy, scene)
    assert bpy.ops.rtfx.add_effect(effect="RTFX Z Defocus") == {"FINISHED"}
    node = registered.defocus_nodes(compat.compositor_tree(scene))[0]
    assert node.inputs["Focal Length"].default_value == pytest.approx(85.0)
    assert node.inputs["F-Stop"].default_value == pytest.approx(1.8)
    assert scene.view_layers[0].use_pass_z
    assert bpy.ops.rtfx.sync_camera(use_drivers=True) == {"FINISHED"}
    cam.data.lens = 35.0
    scene.frame_set(1)
    assert node.inputs["Focal Length"].default_value == pytest.approx(35.0)


def test_sync_camera_follows_sensor_fit_and_off_axis_focus_object(bpy, registered):
    from addon import compat
    from addon.scene import camera

    scene = bpy.context.scene
    cam = _camera(bpy, scene)
    cam.data.sensor_width, cam.data.sensor_height = 36.0, 20.0
    cam.location, cam.rotation_euler = (1.0, -2.0, 0.5), (1.2, 0.1, 0.4)
    target = bpy.data.objects.new("focus", None)
    scene.collection.objects.link(target)
    target.location = (3.0, 4.0, 1.0)
    cam.data.dof.focus_object = target
    assert bpy.ops.rtfx.add_effect(effect="RTFX Z Defocus") == {"FINISHED"}
    node = registered.defocus_nodes(compat.compositor_tree(scene))[0]
    assert bpy.ops.rtfx.sync_camera(use_drivers=True) == {"FINISHED"}
    drivers = {fc.data_path: fc.driver for fc in node.id_data.animation_data.drivers}
    for socket in registered.CAMERA_DRIVERS:
        driver = drivers[node.inputs[socket].path_from_id("default_value")]
        # Simple expressions: evaluated without running Python scripts.
        assert driver.is_valid and driver.is_simple_expression
    for fit, code, sensor in (("VERTICAL", 2, 20.0), ("HORIZONTAL", 1, 36.0), ("AUTO", 0, 36.0)):
        cam.data.sensor_fit = fit
        target.location.x += 0.5
        scene.frame_set(1)
        assert node.inputs["Sensor Fit"].default_value == code
        assert node.inputs["Sensor Width"].default_value == pytest.approx(sensor)
        depth = camera.focus_distance(cam)
        assert depth < (target.location - cam.location).length - 0.1  # off the view axis
        assert node.inputs["Focus Distance"].default_value == pytest.approx(depth, rel=1e-5)
    assert not node.inputs["Orthographic"].default_value
    cam.data.type = "ORTHO"
    scene.frame_set(1)
    assert node.inputs["Orthographic"].default_value


def test_sync_camera_without_camera_cancels(bpy, registered):
    with pytest.raises(RuntimeError, match="no camera"):
        bpy.ops.rtfx.sync_camera()


def test_add_glare_with_weight_enables_only_the_aov(bpy, registered):
    scene = bpy.context.scene
    assert bpy.ops.rtfx.add_effect(effect="RTFX Glare", use_glare_weight=True) == {"FINISHED"}
    assert [a.name for a in scene.view_layers[0].aovs] == ["rtfx_luminance"]
    assert not scene.view_layers[0].use_pass_z


class _Layout:
    """Records what a menu draws."""

    def __init__(self):
        self.calls = []

    def separator(self):
        self.calls.append(("separator",))

    def menu(self, idname):
        self.calls.append(("menu", idname))

    def operator(self, idname, text=""):
        entry = type("Props", (), {})()
        self.calls.append(("operator", idname, text, entry))
        return entry


def _editor(bpy, tree_type, tree):
    space = type("Space", (), {"tree_type": tree_type, "edit_tree": tree,
                               "cursor_location": (10.0, 20.0)})()
    return type("Context", (), {"space_data": space})()


def _draw(menu_draw, context):
    layout = _Layout()
    menu_draw(type("Menu", (), {"layout": layout})(), context)
    return layout.calls


@pytest.mark.parametrize("tree_type, groups", [
    ("CompositorNodeTree", {"RTFX Glare", "RTFX Z Defocus", "RTFX Edges", "RTFX Illustration",
                            "RTFX Camera", "RTFX Projector", "RTFX HDR Alpha Encode",
                            "RTFX HDR Alpha Decode"}),
    ("ShaderNodeTree", {"RTFX Glare Weight", "RTFX Fresnel", "RTFX Water"}),
])
def test_add_menu_has_an_rtfx_submenu_with_the_editors_groups(bpy, registered, tree_type,
                                                              groups):
    from addon.nodes import panel

    context = _editor(bpy, tree_type, None)
    assert _draw(panel.draw_add_menu, context) == [("separator",), ("menu", "NODE_MT_rtfx_add")]
    assert panel.NODE_MT_rtfx_add.poll(context)
    from addon import api

    kind = {"CompositorNodeTree": "compositor", "ShaderNodeTree": "shader"}[tree_type]
    items = _draw(panel.NODE_MT_rtfx_add.draw, context)
    assert [(c[1], c[2], c[3].effect) for c in items] == [
        ("rtfx.add_group_node", name, name) for name in api.group_names(kind)]
    assert groups <= {c[2] for c in items}
    # The menu is in NODE_MT_add itself, which every node editor draws.
    assert panel.draw_add_menu in bpy.types.NODE_MT_add._dyn_ui_initialize()


def test_add_menu_draws_nothing_in_other_editors(bpy, registered):
    from addon.nodes import panel

    context = _editor(bpy, "GeometryNodeTree", None)
    assert _draw(panel.draw_add_menu, context) == []
    assert not panel.NODE_MT_rtfx_add.poll(context)


@pytest.mark.parametrize("name, kind", [("RTFX Water", "shader"), ("RTFX Fresnel", "shader"),
                                        ("RTFX Edges", "compositor")])
def test_add_group_node_adds_the_group_in_its_editor(bpy, registered, name, kind):
    from addon import compat

    tree = bpy.data.node_groups.new("edited", compat.TREE_TYPES[kind])
    context = _editor(bpy, tree.bl_idname, tree)
    reports = []
    op = type("Op", (), {"effect": name, "report": lambda self, *a: reports.append(a)})()
    assert registered.RTFX_OT_add_group_node.poll(context)
    assert registered.RTFX_OT_add_group_node.execute(op, context) == {"FINISHED"}
    node = tree.nodes.active
    assert node.bl_idname == compat.group_node_type(kind)
    assert node.node_tree.name == name and tuple(node.location) == (10.0, 20.0)
    assert not reports


def test_add_group_node_refuses_a_group_of_the_other_kind(bpy, registered):
    tree = bpy.data.node_groups.new("edited", "CompositorNodeTree")
    context = _editor(bpy, tree.bl_idname, tree)
    reports = []
    op = type("Op", (), {"effect": "RTFX Water", "report": lambda self, *a: reports.append(a)})()
    assert registered.RTFX_OT_add_group_node.execute(op, context) == {"CANCELLED"}
    assert reports == [({"ERROR"}, "RTFX Water is not a compositor node group")]
    assert len(tree.nodes) == 0


def test_add_effect_builds_the_bokeh_quality_with_the_cameras_aperture(bpy, registered):
    from addon import compat
    from addon.nodes import builder

    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_percentage = 320, 50
    cam = _camera(bpy, scene)
    cam.data.dof.aperture_ratio = 1.5
    assert bpy.ops.rtfx.add_effect(effect="RTFX Z Defocus", quality="BOKEH") == {"FINISHED"}
    node = registered.defocus_nodes(compat.compositor_tree(scene))[0]
    variant = builder.meta(node.node_tree)["variant"]
    assert (variant["quality"], variant["width"], variant["ratio"]) == ("bokeh", 160, 1.5)
    assert node.inputs["F-Stop"].default_value == pytest.approx(1.8)
    # A polygon aperture is refused by name (the group draws circles and ellipses).
    cam.data.dof.aperture_blades = 6
    with pytest.raises(RuntimeError, match="aperture_blades=6"):  # the operator's error report
        bpy.ops.rtfx.add_effect(effect="RTFX Z Defocus", quality="BOKEH")
    assert len(registered.defocus_nodes(compat.compositor_tree(scene))) == 1
    assert builder.meta(node.node_tree)["variant"] == variant
