"""The RTFX Effects panel (Properties > Output) and its operators: add, remove and
reorder the scene's effects, switch them on and off, edit their settings, and read
or write the chain as a preset file. Thin glue over :mod:`addon.scene.chain` and
:mod:`addon.presets`; errors are reported, never raised."""

import os

import bpy
from bpy_extras.io_utils import ExportHelper, ImportHelper

from .. import presets
from ..util.registration import registrar
from . import camera, chain

# Enum item lists must outlive the callbacks that return them (Blender keeps
# pointers to their strings).
_enum_cache = {}


def _effect_items(self, context):
    _enum_cache["effects"] = [(e.name, e.label, e.doc) for e in chain.registry()]
    return _enum_cache["effects"]


def _library_items(self, context):
    items = []
    for name in presets.library():
        try:
            p = presets.load_library(name)
            items.append((name, p["name"], p["description"]))
        except ValueError as exc:
            items.append((name, name, f"cannot be read: {exc}"))
    _enum_cache["library"] = items or [("", "(none)", "No presets are shipped")]
    return _enum_cache["library"]


def _has_chain(context):
    return context.scene is not None and hasattr(context.scene, chain.CHAIN)


def _collection(context):
    return getattr(context.scene, chain.CHAIN)


class _ChainOperator:
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _has_chain(context)


class RTFX_OT_chain_add(_ChainOperator, bpy.types.Operator):
    """Add an effect at the end of the RTFX chain"""

    bl_idname = "rtfx.chain_add"
    bl_label = "Add Effect"
    bl_property = "effect"

    effect: bpy.props.EnumProperty(name="Effect", items=_effect_items)

    def execute(self, context):
        try:
            chain.add_effect(context.scene, self.effect)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return {"FINISHED"}


class RTFX_OT_chain_remove(_ChainOperator, bpy.types.Operator):
    """Remove the active effect from the RTFX chain"""

    bl_idname = "rtfx.chain_remove"
    bl_label = "Remove Effect"

    @classmethod
    def poll(cls, context):
        return _has_chain(context) and len(_collection(context)) > 0

    def execute(self, context):
        items = _collection(context)
        index = getattr(context.scene, chain.INDEX)
        if not 0 <= index < len(items):
            self.report({"ERROR"}, "No active effect to remove")
            return {"CANCELLED"}
        items.remove(index)
        setattr(context.scene, chain.INDEX, max(0, min(index, len(items) - 1)))
        return {"FINISHED"}


class RTFX_OT_chain_move(_ChainOperator, bpy.types.Operator):
    """Move the active effect earlier or later in the RTFX chain (effects run top to bottom)"""

    bl_idname = "rtfx.chain_move"
    bl_label = "Move Effect"

    direction: bpy.props.EnumProperty(
        name="Direction", items=[("UP", "Up", "Run earlier"), ("DOWN", "Down", "Run later")]
    )

    def execute(self, context):
        items = _collection(context)
        index = getattr(context.scene, chain.INDEX)
        target = index - 1 if self.direction == "UP" else index + 1
        if not (0 <= index < len(items) and 0 <= target < len(items)):
            return {"CANCELLED"}
        items.move(index, target)
        setattr(context.scene, chain.INDEX, target)
        return {"FINISHED"}


def _replace_chain(operator, context, read):
    """Run ``read()`` for a chain and put it in the scene; report problems."""
    try:
        new = read()
        chain.chain_to_scene(context.scene, new)
    except (ValueError, OSError) as exc:
        operator.report({"ERROR"}, str(exc))
        return {"CANCELLED"}
    except Exception as exc:  # an operator reports, never raises
        operator.report({"ERROR"}, f"cannot read the preset ({type(exc).__name__}: {exc})")
        return {"CANCELLED"}
    operator.report({"INFO"}, f"RTFX chain: {len(new)} effects")
    return {"FINISHED"}


class RTFX_OT_chain_import_preset(_ChainOperator, ImportHelper, bpy.types.Operator):
    """Replace the RTFX chain with the effects of a preset file (.json)"""

    bl_idname = "rtfx.chain_import_preset"
    bl_label = "Import RTFX Preset"

    filename_ext = ".json"
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        path = bpy.path.abspath(self.filepath)
        return _replace_chain(
            self, context, lambda: presets.import_chain(path, include_disabled=True,
                                                   registry=chain.registry())
        )


class RTFX_OT_chain_load_preset(_ChainOperator, bpy.types.Operator):
    """Replace the RTFX chain with one of the presets shipped with RTFX"""

    bl_idname = "rtfx.chain_load_preset"
    bl_label = "Load RTFX Preset"
    bl_property = "preset"

    preset: bpy.props.EnumProperty(name="Preset", items=_library_items)

    def execute(self, context):
        name = self.preset
        return _replace_chain(
            self,
            context,
            lambda: presets.to_chain(presets.load_library(name), include_disabled=True,
                                     registry=chain.registry()),
        )


class RTFX_OT_chain_export_preset(_ChainOperator, ExportHelper, bpy.types.Operator):
    """Write the RTFX chain to a preset file (.json) with every setting in full"""

    bl_idname = "rtfx.chain_export_preset"
    bl_label = "Export RTFX Preset"
    bl_options = {"REGISTER"}

    filename_ext = ".json"
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})
    preset_name: bpy.props.StringProperty(
        name="Name", description="Name of the look (blank: the file name)", default=""
    )
    description: bpy.props.StringProperty(
        name="Description", description="One line about the look", default=""
    )

    def execute(self, context):
        path = bpy.path.abspath(self.filepath)
        name = self.preset_name.strip() or os.path.splitext(os.path.basename(path))[0]
        try:
            current = chain.chain_from_scene(context.scene, include_disabled=True)
            presets.export_chain(path, current, name=name, description=self.description,
                                 registry=chain.registry())
        except (ValueError, OSError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Wrote {path}")
        return {"FINISHED"}


class RTFX_UL_chain(bpy.types.UIList):
    """The chain: one row per effect, in the order they run."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index=0):
        row = layout.row(align=True)
        row.prop(item, "enabled", text="")
        label = chain.registry().get(item.effect)
        row.label(text=label.label if label else item.effect)


class RTFX_PT_chain(bpy.types.Panel):
    """Effects the RTFX render-pass operator and node groups apply, top to bottom"""

    bl_label = "RTFX Effects"
    bl_idname = "RTFX_PT_chain"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "output"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return _has_chain(context)

    def draw(self, context):
        layout = self.layout
        scene = context.scene
        row = layout.row()
        row.template_list("RTFX_UL_chain", "", scene, chain.CHAIN, scene, chain.INDEX, rows=4)
        side = row.column(align=True)
        side.operator_menu_enum("rtfx.chain_add", "effect", text="", icon="ADD")
        side.operator("rtfx.chain_remove", text="", icon="REMOVE")
        side.separator()
        side.operator("rtfx.chain_move", text="", icon="TRIA_UP").direction = "UP"
        side.operator("rtfx.chain_move", text="", icon="TRIA_DOWN").direction = "DOWN"

        row = layout.row(align=True)
        row.operator_menu_enum("rtfx.chain_load_preset", "preset", text="Presets", icon="PRESET")
        row.operator("rtfx.chain_import_preset", text="Import", icon="IMPORT")
        row.operator("rtfx.chain_export_preset", text="Export", icon="EXPORT")

        items = getattr(scene, chain.CHAIN)
        index = getattr(scene, chain.INDEX)
        if not 0 <= index < len(items):
            return
        item = items[index]
        effect = chain.registry().get(item.effect)
        if effect is None:
            return
        box = layout.box()
        box.use_property_split = True
        box.use_property_decorate = False
        box.active = item.enabled
        box.label(text=effect.label, icon="SHADERFX")
        group = chain.settings_group(item)
        from_camera = item.effect == "dof" and group.use_camera
        for p in effect.params:
            row = box.row()
            # Use Scene Camera replaces these: shown inactive, the camera's in a label.
            row.active = not (from_camera and p.name in camera.LENS_KEYS)
            row.prop(group, p.name)
        if from_camera:
            lens = camera.lens_settings(scene)
            text = (f"From the camera: {lens['focal_length']:g} mm, f/{lens['f_stop']:g}, "
                    f"focus {lens['focus_distance']:.3g} m" if lens else
                    "The scene has no camera: the values above are used")
            box.label(text=text, icon="CAMERA_DATA")
        for line in _notes(item, scene):
            box.label(text=line, icon="INFO")


def _notes(item, scene):
    """What the effect's core module says about these settings at the scene's render
    size (``notes(settings, width=, height=)``, e.g. the depth-to-blur table's error);
    a problem with the settings is shown instead."""
    effect = chain.registry().get(item.effect)
    notes = effect.notes if effect is not None else None
    if notes is None:
        return []
    render = scene.render
    scale = render.resolution_percentage / 100.0
    width = max(1, round(render.resolution_x * scale))
    height = max(1, round(render.resolution_y * scale))
    from .camera import chain_with_camera, lens_extra

    try:
        # With Use Scene Camera the render takes the lens from the camera: so do these.
        (_, settings, _), = chain_with_camera([(item.effect, chain.item_settings(item))],
                                              scene)
        fit = lens_extra(scene).get("sensor_fit", "AUTO")
        return notes(settings, width=width, height=height, sensor_fit=fit)
    except ValueError as exc:
        return [str(exc)]


_CLASSES = (
    RTFX_OT_chain_add,
    RTFX_OT_chain_remove,
    RTFX_OT_chain_move,
    RTFX_OT_chain_import_preset,
    RTFX_OT_chain_load_preset,
    RTFX_OT_chain_export_preset,
    RTFX_UL_chain,
    RTFX_PT_chain,
)


register, _unregister = registrar(_CLASSES)


def unregister():
    _unregister()
    _enum_cache.clear()
