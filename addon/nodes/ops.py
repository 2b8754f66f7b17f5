"""Operators for the RTFX node groups: add an effect to the scene's compositor, add
a group node in the editor, fill (and optionally drive) the Z Defocus camera inputs
from the scene camera. Thin: the work is :mod:`addon.api`; errors are reported."""

import bpy

from .. import api, compat
from ..core import dof as dof_core
from ..core import glare
from ..scene import camera
from ..util.registration import registrar
from .specs import dof as dof_spec

EFFECT_ITEMS = [(name, name, f"Add {name}") for name in api.group_names(compat.COMPOSITOR)]
#: Z Defocus qualities, from the parameter table.
QUALITY_ITEMS = [(q.upper(), q.title(), f"RTFX Z Defocus built with the {q} quality")
                 for q in dof_core.EFFECT.param("quality").choices]
GROUP_ITEMS = [(name, name, f"Add {name}") for name in api.group_names()]

#: Editor tree type -> the kind of RTFX groups it takes.
TREE_KINDS = {tree_type: kind for kind, tree_type in compat.TREE_TYPES.items()}


def editor_kind(context):
    """``"compositor"`` or ``"shader"`` for a node editor showing such a tree, else None."""
    return TREE_KINDS.get(getattr(context.space_data, "tree_type", ""))

#: The Z Defocus inputs the scene camera fills: its rows with a camera field.
CAMERA_ROWS = tuple(r for r in dof_core.EFFECT.sockets() if r.camera)

#: Z Defocus input -> the lens setting that fills it.
CAMERA_INPUTS = {r.label: r.name for r in CAMERA_ROWS}

#: Z Defocus input -> (driver expression, {variable: camera data path}): the row's
#: camera field as it is, except where the value is not one field. Simple
#: expressions, which Blender evaluates without running Python. The sensor along
#: the fitted axis is the sensor height when the fit is Vertical (enum value 2).
CAMERA_DRIVERS = {r.label: ("v", {"v": r.camera}) for r in CAMERA_ROWS}
CAMERA_DRIVERS.update({
    dof_core.EFFECT.param("sensor_width").label: (
        "h if fit == 2 else w", {"w": "sensor_width", "h": "sensor_height", "fit": "sensor_fit"}),
    dof_core.EFFECT.socket("ortho").label: ("v == 1", {"v": "type"}),  # PERSP 0, ORTHO 1, PANO 2
})

#: With a focus object: its depth along the camera's view axis (-Z of the camera's
#: world rotation, XYZ Euler a, b, c), as :func:`addon.scene.camera.focus_distance`
#: measures it, from world-space transform channels.
FOCUS_OBJECT_DEPTH = (
    "-((tx - cx) * (cos(c) * sin(b) * cos(a) + sin(c) * sin(a))"
    " + (ty - cy) * (sin(c) * sin(b) * cos(a) - cos(c) * sin(a))"
    " + (tz - cz) * cos(b) * cos(a))"
)
FOCUS_OBJECT_CHANNELS = {"tx": ("target", "LOC_X"), "ty": ("target", "LOC_Y"),
                         "tz": ("target", "LOC_Z"), "cx": ("camera", "LOC_X"),
                         "cy": ("camera", "LOC_Y"), "cz": ("camera", "LOC_Z"),
                         "a": ("camera", "ROT_X"), "b": ("camera", "ROT_Y"),
                         "c": ("camera", "ROT_Z")}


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
    quality: bpy.props.EnumProperty(name="Quality", items=QUALITY_ITEMS,
                                    description="Z Defocus: the blur's quality")

    def execute(self, context):
        settings = {}
        if self.effect == glare.EFFECT.group and self.use_glare_weight:
            settings["weight_source"] = "aov"
        if self.effect == dof_core.EFFECT.group:
            settings.update(defocus_structure(context.scene, self.quality))
        try:
            node = api.add_effect(context.scene, self.effect, **settings)
        except (ValueError, RuntimeError, KeyError) as exc:
            self.report({"ERROR"}, f"Could not add {self.effect}: {exc}")
            return {"CANCELLED"}
        if self.effect == dof_core.EFFECT.group:
            fill_camera(context.scene, node)
        self.report({"INFO"}, f"Added {self.effect}")
        return {"FINISHED"}


class RTFX_OT_add_group_node(bpy.types.Operator):
    """Add an RTFX node group to the compositor or shader tree being edited"""

    bl_idname = "rtfx.add_group_node"
    bl_label = "Add RTFX Group"
    bl_options = {"REGISTER", "UNDO"}

    effect: bpy.props.EnumProperty(name="Group", items=GROUP_ITEMS)
    quality: bpy.props.EnumProperty(name="Quality", items=QUALITY_ITEMS,
                                    description="Z Defocus: the blur's quality")

    @classmethod
    def poll(cls, context):
        return getattr(context.space_data, "edit_tree", None) is not None and \
            editor_kind(context) is not None

    def execute(self, context):
        tree = context.space_data.edit_tree
        kind = editor_kind(context)
        if self.effect not in api.group_names(kind):
            self.report({"ERROR"}, f"{self.effect} is not a {kind} node group")
            return {"CANCELLED"}
        settings = {}
        if self.effect == dof_core.EFFECT.group:
            settings = defocus_structure(context.scene, self.quality)
        try:
            group = api.ensure_node_group(self.effect, **settings)
        except (ValueError, RuntimeError) as exc:
            self.report({"ERROR"}, f"Could not build {self.effect}: {exc}")
            return {"CANCELLED"}
        for node in tree.nodes:
            node.select = False
        node = tree.nodes.new(compat.group_node_type(kind))
        node.node_tree = group
        node.location = context.space_data.cursor_location
        node.select = True
        tree.nodes.active = node
        return {"FINISHED"}


def defocus_structure(scene, quality):
    """Z Defocus structural settings for ``scene``: its render width and, for the
    bokeh quality, the scene camera's aperture shape (the group draws it, or refuses
    a shape it cannot draw)."""
    r = scene.render
    settings = {"width": max(1, r.resolution_x * r.resolution_percentage // 100),
                "quality": quality.lower()}
    if settings["quality"] == "bokeh":
        lens = camera.lens_settings(scene)
        settings.update({k: lens[k] for k in ("aperture_blades", "aperture_rotation", "aperture_ratio")
                         if k in lens})
    return settings


def defocus_nodes(tree):
    return [n for n in tree.nodes if getattr(n, "node_tree", None) is not None
            and n.node_tree.name == dof_core.EFFECT.group]


def fill_camera(scene, node):
    """Copy the scene camera's lens into a Z Defocus node; False without a camera."""
    lens = camera.lens_settings(scene)
    if not lens:
        return False
    extra = camera.lens_extra(scene)
    lens["sensor_fit"] = dof_spec.sensor_fit_code(extra["sensor_fit"])
    lens["ortho"] = extra["ortho"]
    for socket, key in CAMERA_INPUTS.items():
        if socket in node.inputs:
            node.inputs[socket].default_value = lens[key]
    return True


def drive_camera(scene, node):
    """Drivers that keep a Z Defocus node's camera inputs equal to the scene camera
    (the focus object's distance when one is set)."""
    cam = scene.camera
    target = cam.data.dof.focus_object
    for socket, (expression, paths) in CAMERA_DRIVERS.items():
        if socket not in node.inputs:
            continue
        sock = node.inputs[socket]
        sock.driver_remove("default_value")
        drv = sock.driver_add("default_value").driver
        drv.type = "SCRIPTED"
        if socket == dof_core.EFFECT.param("focus_distance").label and target is not None:
            expression = FOCUS_OBJECT_DEPTH
            for name, (which, channel) in FOCUS_OBJECT_CHANNELS.items():
                var = drv.variables.new()
                var.name, var.type = name, "TRANSFORMS"
                t = var.targets[0]
                t.id = target if which == "target" else cam
                t.transform_type, t.transform_space = channel, "WORLD_SPACE"
                t.rotation_mode = "XYZ"
        else:
            for name, path in paths.items():
                var = drv.variables.new()
                var.name, var.type = name, "SINGLE_PROP"
                var.targets[0].id_type = "CAMERA"
                var.targets[0].id = cam.data
                var.targets[0].data_path = path
        drv.expression = expression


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


register, unregister = registrar(CLASSES)
