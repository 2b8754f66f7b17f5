"""The scene's reduced-resolution translucent buffer setting and its panel (a
sub-panel of RTFX Effects): which collection to render small and the settings of
:data:`addon.core.reduced.SETTINGS`, stored as ``scene.rtfx_reduced``. The render
operator and ``render`` (when no ``--reduced`` is given) read it with
:func:`addon.passes.reduced.scene_spec`."""

import bpy

from ..core import reduced
from ..scene.rows import prop, read_group
from ..util.registration import registrar

PROP = "rtfx_reduced"

_made = {}  # the property group class made at register time


def _group_class():
    annotations = {
        "enabled": bpy.props.BoolProperty(
            name="Reduced Buffer", default=False,
            description="Render the collection's translucent objects at a fraction of the "
            "resolution and blend them over the frame (RTFX render path)"),
        "collection": bpy.props.PointerProperty(
            type=bpy.types.Collection, name="Collection",
            description="The translucent objects (smoke, fire, particle sprites) to render small"),
    }
    annotations.update({p.name: prop(p) for p in reduced.SETTINGS.params})
    return type("RTFX_PG_reduced", (bpy.types.PropertyGroup,),
                {"__annotations__": annotations, "__doc__": reduced.SETTINGS.doc})


def settings(group):
    """The checked settings dict stored in ``group``."""
    return read_group(group, reduced.SETTINGS.params)


class RTFX_PT_reduced(bpy.types.Panel):
    """Render a collection of translucent objects into a small buffer"""

    bl_label = "Reduced Translucent Buffer"
    bl_idname = "RTFX_PT_reduced"
    bl_parent_id = "RTFX_PT_chain"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "output"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return context.scene is not None and hasattr(context.scene, PROP)

    def draw_header(self, context):
        self.layout.prop(getattr(context.scene, PROP), "enabled", text="")

    def draw(self, context):
        group = getattr(context.scene, PROP)
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.active = group.enabled
        layout.prop(group, "collection")
        for p in reduced.SETTINGS.params:
            row = layout.row()
            row.prop(group, p.name)
            if p.name == "depth_tolerance":
                row.active = group.upsample == "depth"


def _classes():
    _made["group"] = _group_class()
    return (_made["group"], RTFX_PT_reduced)


def _properties():
    return {("Scene", PROP): bpy.props.PointerProperty(type=_made["group"])}


register, unregister = registrar(_classes, properties=_properties)
