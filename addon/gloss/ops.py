"""Image editor: Image > RTFX Gloss Mips. Builds the open image's gloss-filtered mip
levels (:mod:`addon.core.gloss`), writes them as EXRs into a folder, loads them and
builds the ``RTFX Gloss Environment`` shader group that samples them (optionally as
the scene's World). Errors are reported, never raised; nothing is overwritten
unless asked."""

import bpy

from ..util.registration import registrar

KINDS = [("AUTO", "Auto", "Equirectangular when twice as wide as high, flat otherwise"),
         ("ENVIRONMENT", "Environment", "Equirectangular: wrap in longitude, solid-angle weights"),
         ("FLAT", "Flat", "A flat texture with mirrored borders")]


class RTFX_OT_gloss_mips(bpy.types.Operator):
    """Write gloss-filtered mip levels of this image and build the RTFX Gloss Environment group"""

    bl_idname = "rtfx.gloss_mips"
    bl_label = "RTFX Gloss Mips"
    bl_options = {"REGISTER"}

    directory: bpy.props.StringProperty(
        name="Folder", subtype="DIR_PATH", default="//gloss_mips/",
        description="Folder for the level EXRs (// is the .blend's folder)")
    levels: bpy.props.IntProperty(
        name="Levels", default=0, min=0, max=32,
        description="Number of levels, level 0 included (0: down to 1 pixel)")
    spread: bpy.props.FloatProperty(
        name="Spread", default=1.0, min=0.0, max=4.0,
        description="Tap offset in texels of the level above (1: the talk's "
                    "up/down/left/right; 0: plain box mips)")
    kind: bpy.props.EnumProperty(name="Kind", items=KINDS, default="AUTO")
    overwrite: bpy.props.BoolProperty(
        name="Overwrite", default=False, description="Replace existing level files")
    use_as_world: bpy.props.BoolProperty(
        name="Use as World", default=False,
        description="Make the group the scene World's background")

    @classmethod
    def poll(cls, context):
        space = context.space_data
        return getattr(space, "type", "") == "IMAGE_EDITOR" and space.image is not None

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        from .files import gloss_environment

        image = context.space_data.image
        folder = self.directory
        if folder.startswith("//") and not bpy.data.filepath:
            self.report({"ERROR"}, "Save the .blend first, or choose an absolute folder")
            return {"CANCELLED"}
        environment = {"AUTO": None, "ENVIRONMENT": True, "FLAT": False}[self.kind]
        world = None
        if self.use_as_world:
            world = context.scene.world or bpy.data.worlds.new("RTFX Gloss World")
            context.scene.world = world
        try:
            group, paths = gloss_environment(
                image, bpy.path.abspath(folder), levels=self.levels or None,
                spread=self.spread, environment=environment, overwrite=self.overwrite,
                world=world)
        except (ValueError, OSError, RuntimeError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{len(paths)} levels written; {group.name} updated")
        return {"FINISHED"}


def _menu(self, context):
    self.layout.separator()
    self.layout.operator(RTFX_OT_gloss_mips.bl_idname, icon="WORLD")


register, unregister = registrar((RTFX_OT_gloss_mips,), menus={"IMAGE_MT_image": _menu})
