"""Physics properties panel of a water plane: the rows of
:data:`addon.core.water.SETTINGS` by section, then bake and export."""

import bpy

from ..core import water as core
from ..util.registration import registrar
from . import sim


class RTFX_PT_water(bpy.types.Panel):
    bl_label = "RTFX Water"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "physics"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type == "MESH"

    def draw(self, context):
        layout = self.layout
        obj = context.object
        s = obj.rtfx_water
        if not s.enabled:
            layout.operator("rtfx.water_add", icon="MOD_OCEAN")
            return
        layout.use_property_split = True
        message = sim.status(obj)
        if message:
            box = layout.box()
            box.alert = True
            for line in _wrap(message, 60):
                box.label(text=line)
        for heading, rows in core.SECTIONS:
            col = layout.column(heading=heading)
            if heading == "Colliders":  # which objects (not a row: a Blender collection)
                col.prop(s, "collider_collection")
            for p in rows:
                col.prop(s, p.name)
        layout.separator()
        col = layout.column()
        col.prop(s, "bake_directory")
        row = col.row()
        row.operator("rtfx.water_bake", icon="RENDER_ANIMATION")
        if s.baked:
            row.operator("rtfx.water_free_bake", icon="FILE_REFRESH")
        col.prop(s, "export_directory")
        col.prop(s, "export_format")
        col.operator("rtfx.water_export", icon="EXPORT")
        layout.operator("rtfx.water_remove", icon="X")


def _wrap(text, width):
    words, lines, line = text.split(), [], ""
    for word in words:
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}".strip()
    return lines + ([line] if line else [])


register, unregister = registrar((RTFX_PT_water,))
