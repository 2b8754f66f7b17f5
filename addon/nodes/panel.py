"""Compositor sidebar panel (category RTFX) and the RTFX submenu of the Add menu
(compositor and shader editors, each with its own groups): add effects, sync the
camera, and see which passes are enabled and why."""

import bpy

from .. import api, compat
from ..util.registration import registrar
from . import ops


def _is_compositor(context):
    space = context.space_data
    return getattr(space, "tree_type", "") == "CompositorNodeTree"


class RTFX_PT_nodes(bpy.types.Panel):
    bl_idname = "RTFX_PT_nodes"
    bl_label = "RTFX Effects"
    bl_space_type = "NODE_EDITOR"
    bl_region_type = "UI"
    bl_category = "RTFX"

    @classmethod
    def poll(cls, context):
        return _is_compositor(context)

    def draw(self, context):
        layout = self.layout
        col = layout.column(align=True)
        for name in api.group_names(compat.COMPOSITOR):
            col.operator(ops.RTFX_OT_add_effect.bl_idname, text=name).effect = name
        row = layout.row(align=True)
        row.operator(ops.RTFX_OT_sync_camera.bl_idname, text="Sync Camera")
        row.operator(ops.RTFX_OT_sync_camera.bl_idname, text="Keep in Sync").use_drivers = True
        layout.operator("rtfx.water_reflection", icon="MOD_OCEAN")
        box = layout.box()
        box.label(text="Passes used by RTFX nodes")
        rows = api.effect_passes(context.scene)
        if not rows:
            box.label(text="Only the image", icon="INFO")
        for pass_name, node, socket in rows:
            box.label(text=f"{pass_name}: {node} > {socket}", icon="RENDERLAYERS")
        view_layer = context.view_layer
        box.label(text=f"Z pass: {'on' if compat.depth_enabled(view_layer) else 'off'}")
        aov = compat.find_aov(view_layer, api.GLARE_AOV)
        box.label(text=f"{api.GLARE_AOV} AOV: {'on' if aov else 'off'}")


class NODE_MT_rtfx_add(bpy.types.Menu):
    """Add > RTFX: the RTFX groups for the tree being edited"""

    bl_idname = "NODE_MT_rtfx_add"
    bl_label = "RTFX"

    @classmethod
    def poll(cls, context):
        return ops.editor_kind(context) is not None

    def draw(self, context):
        for name in api.group_names(ops.editor_kind(context)):
            self.layout.operator(ops.RTFX_OT_add_group_node.bl_idname, text=name).effect = name


def draw_add_menu(self, context):
    if ops.editor_kind(context) is None:
        return
    self.layout.separator()
    self.layout.menu(NODE_MT_rtfx_add.bl_idname)


CLASSES = (RTFX_PT_nodes, NODE_MT_rtfx_add)


register, unregister = registrar(CLASSES, menus={"NODE_MT_add": draw_add_menu})
