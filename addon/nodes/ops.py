"""Operators for the RTFX node groups: add an effect to the scene's compositor, add
a group node in the editor, fill (and optionally drive) the Z Defocus camera inputs
from the scene camera. Thin: the work is :mod:`addon.api`; errors are reported."""

import bpy

from .. import api, camera, compat

EFFECT_ITEMS = [(name, name, f"Add {name}") for name in api.group_names(compat.COMPOSITOR)]

#: Z Defocus input -> (lens setting, camera data path for a driver).
CAMERA_INPUTS = {
    "Focal Length": ("focal_length", "lens"),
    "Sensor Width": ("sensor_width", "sensor_width"),
    "F-Stop": ("f_stop", "dof.aperture_fstop"),
    "Focus Distance": ("focus_distance", "dof.focus_distance"),
}


class RTFX_OT_add_effect(bpy.types.Operator):
    """Add an RTFX effect after the Render Layers node, enabling only the passes it needs"""

    bl_idname = "rtfx.add_effect"
    bl_label = "Add RTFX Effect"
    bl_options = {"REGISTER", "UNDO"}

    effect: bpy.props.EnumProperty(name="Effect", items=EFFECT_ITEMS)
    use_glare_weight: bpy.props.BoolProperty(
        name="Use Glare Weight AOV",
        description="Feed the rtfx_luminance AOV into the glare weight (enables the AOV)",
    )

    def execute(self, context):
        settings = {}
        if self.effect == "RTFX Glare" and self.use_glare_weight:
            settings["weight_source"] = "aov"
        if self.effect == "RTFX Z Defocus":
            settings["width"] = context.scene.render.resolution_x
        try:
            node = api.add_effect(context.scene, self.effect, **settings)
        except (ValueError, RuntimeError, KeyError) as exc:
            self.report({"ERROR"}, f"Could not add {self.effect}: {exc}")
            return {"CANCELLED"}
        if self.effect == "RTFX Z Defocus":
            fill_camera(context.scene, node)
        self.report({"INFO"}, f"Added {self.effect}")
        return {"FINISHED"}


class RTFX_OT_add_group_node(bpy.types.Operator):
    """Add an RTFX node group to the tree being edited"""

    bl_idname = "rtfx.add_group_node"
    bl_label = "Add RTFX Group"
    bl_options = {"REGISTER", "UNDO"}

    effect: bpy.props.EnumProperty(name="Group", items=EFFECT_ITEMS)

    @classmethod
    def poll(cls, context):
        space = context.space_data
        return getattr(space, "edit_tree", None) is not None and \
            space.tree_type == "CompositorNodeTree"

    def execute(self, context):
        tree = context.space_data.edit_tree
        try:
            group = api.ensure_node_group(self.effect)
        except (ValueError, RuntimeError) as exc:
            self.report({"ERROR"}, f"Could not build {self.effect}: {exc}")
            return {"CANCELLED"}
        for node in tree.nodes:
            node.select = False
        node = tree.nodes.new(compat.group_node_type(compat.COMPOSITOR))
        node.node_tree = group
        node.location = context.space_data.cursor_location
        node.select = True
        tree.nodes.active = node
        return {"FINISHED"}


def defocus_nodes(tree):
    return [n for n in tree.nodes if getattr(n, "node_tree", None) is not None
            and n.node_tree.name == "RTFX Z Defocus"]


def fill_camera(scene, node):
    """Copy the scene camera's lens into a Z Defocus node; False without a camera."""
    lens = camera.lens_settings(scene)
    if not lens:
        return False
    for socket, (key, _) in CAMERA_INPUTS.items():
        if socket in node.inputs:
            node.inputs[socket].default_value = lens[key]
    return True


def drive_camera(scene, node):
    """Drivers that keep a Z Defocus node's camera inputs equal to the scene camera
    (the focus object's distance when one is set)."""
    cam = scene.camera
    for socket, (_, path) in CAMERA_INPUTS.items():
        sock = node.inputs[socket]
        sock.driver_remove("default_value")
        fcurve = sock.driver_add("default_value")
        drv = fcurve.driver
        drv.type = "SCRIPTED"
        var = drv.variables.new()
        var.name = "v"
        if socket == "Focus Distance" and cam.data.dof.focus_object is not None:
            var.type = "LOC_DIFF"
            var.targets[0].id = cam
            var.targets[1].id = cam.data.dof.focus_object
        else:
            var.type = "SINGLE_PROP"
            var.targets[0].id_type = "CAMERA"
            var.targets[0].id = cam.data
            var.targets[0].data_path = path
        drv.expression = "v"


class RTFX_OT_sync_camera(bpy.types.Operator):
    """Fill the RTFX Z Defocus camera inputs from the scene camera (focus object included)"""

    bl_idname = "rtfx.sync_camera"
    bl_label = "Sync Camera to Z Defocus"
    bl_options = {"REGISTER", "UNDO"}

    use_drivers: bpy.props.BoolProperty(
        name="Keep in Sync", description="Add drivers that follow the camera from now on")

    def execute(self, context):
        scene = context.scene
        if scene.camera is None or scene.camera.type != "CAMERA":
            self.report({"ERROR"}, "The scene has no camera")
            return {"CANCELLED"}
        tree = compat.compositor_tree(scene, create=False)
        nodes = defocus_nodes(tree) if tree is not None else []
        if not nodes:
            self.report({"ERROR"}, "No RTFX Z Defocus node in the scene's compositor")
            return {"CANCELLED"}
        for node in nodes:
            fill_camera(scene, node)
            if self.use_drivers:
                drive_camera(scene, node)
        self.report({"INFO"}, f"Camera synced to {len(nodes)} Z Defocus node(s)")
        return {"FINISHED"}


CLASSES = (RTFX_OT_add_effect, RTFX_OT_add_group_node, RTFX_OT_sync_camera)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
