"""The add-on's preferences (Edit > Preferences > Add-ons > RTFX).

One setting: where effect images go when a job has no output folder of its own. Code
reads it through :func:`output_dir`, which also works when the package runs from a
checkout with the pip bpy module and the add-on is not enabled.
"""

import bpy

# The extension's module name (``bl_ext.<repository>.rtfx``) is the key Blender files
# preferences under; this module sits at the package's top, so its package is that name.
ADDON_ID = __package__


class RTFXPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    output_dir: bpy.props.StringProperty(
        name="Output Folder",
        description=(
            "Folder for effect images and reports when a job names none; "
            "blank writes next to the .blend file (or the current folder if unsaved)"
        ),
        subtype="DIR_PATH",
        default="",
    )

    def draw(self, context):
        self.layout.prop(self, "output_dir")


def output_dir(context=None):
    """The preferred output folder as an absolute path, or "" when none is set."""
    context = context or bpy.context
    addon = context.preferences.addons.get(ADDON_ID)
    if addon is None or not addon.preferences.output_dir:
        return ""
    return bpy.path.abspath(addon.preferences.output_dir)


def register():
    bpy.utils.register_class(RTFXPreferences)


def unregister():
    bpy.utils.unregister_class(RTFXPreferences)
