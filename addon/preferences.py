"""The add-on's entry in Edit > Preferences > Add-ons: its version and where its panels are.

RTFX keeps every setting in the scene (the effect chain, water settings) so that a
.blend renders the same on any machine; the preferences hold no setting of their own.
The panel list is read from the registered panel classes, so it cannot go stale.
"""

import bpy

from .util.registration import registrar
from .version import VERSION

# The extension's module name (``bl_ext.<repository>.rtfx``) is the key Blender files
# preferences under; this module sits at the package's top, so its package is that name.
ADDON_ID = __package__


def _space_name(space_type):
    items = bpy.types.Space.bl_rna.properties["type"].enum_items
    return items[space_type].name if space_type in items else space_type.title()


def panel_locations():
    """``(label, where)`` for each top-level panel this package has registered."""
    found = []
    for cls in bpy.types.Panel.__subclasses__():
        if not (cls.__module__ == ADDON_ID or cls.__module__.startswith(ADDON_ID + ".")):
            continue
        if not cls.is_registered or getattr(cls, "bl_parent_id", ""):
            continue
        where = _space_name(cls.bl_space_type)
        context = getattr(cls, "bl_context", "")
        if context:
            where += f" > {context.replace('_', ' ').title()}"
        found.append((cls.bl_label, where))
    return sorted(found)


class RTFXPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    def draw(self, context):
        col = self.layout.column()
        col.label(text=f"RTFX {VERSION}: settings live in each scene, not here.")
        for label, where in panel_locations():
            col.label(text=f"{label}: {where}")


register, unregister = registrar((RTFXPreferences,))
