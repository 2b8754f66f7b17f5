"""Water settings stored on the plane object (``object.rtfx_water``).

The simulation settings are generated from the rows of
:data:`addon.core.water.SETTINGS`, as the effect chain's are from the effects'
rows (same property names, so files saved before keep their values). Every
setting that changes the simulated field invalidates that plane's cached frames,
so the next frame change re-simulates from the start frame.
"""

import bpy
from bpy.props import (
    BoolProperty,
    EnumProperty,
    PointerProperty,
    StringProperty,
)

from ..core import water as core
from ..scene.rows import prop
from ..util.registration import registrar

#: Folders may be given relative to the .blend ("//...").
_RELATIVE = {"PATH_SUPPORTS_BLEND_RELATIVE"}


def _invalidate(self, _context):
    from . import sim

    sim.invalidate(self.id_data)


def _settings_class():
    """The property group: one property per row of :data:`core.SETTINGS` (names,
    labels, tooltips and ranges from the rows, every one dropping the plane's cached
    frames when changed), then the plane's links to Blender data and its bake and
    export options."""
    annotations = {
        "enabled": BoolProperty(name="Enabled", default=False, update=_invalidate),
        **{p.name: prop(p, update=_invalidate) for p in core.SETTINGS.params},
        "collider_collection": PointerProperty(
            name="Colliders", type=bpy.types.Collection,
            description="Objects in this collection push the surface as they cross the plane",
            update=_invalidate,
        ),
        "height_image": PointerProperty(name="Height Image", type=bpy.types.Image),
        "normal_image": PointerProperty(name="Normal Image", type=bpy.types.Image),
        "material": PointerProperty(name="Material", type=bpy.types.Material),
        "baked": BoolProperty(name="Baked", default=False,
                              description="The material reads the baked image sequences"),
        "bake_directory": StringProperty(
            name="Bake Directory", subtype="DIR_PATH", default="//rtfx_water/", options=_RELATIVE,
            description="Folder for the baked height and normal EXR sequences",
        ),
        "export_directory": StringProperty(
            name="Export Directory", subtype="DIR_PATH", default="//rtfx_water_export/",
            options=_RELATIVE,
            description="Folder for the exported tileable normal maps",
        ),
        "export_format": EnumProperty(
            name="Export Format",
            items=[
                ("PNG", "PNG 16-bit", "16-bit PNG, normals encoded as 0.5 + 0.5 n"),
                ("OPEN_EXR", "OpenEXR", "32-bit float EXR, normals encoded as 0.5 + 0.5 n"),
            ],
            default="PNG",
        ),
    }
    return type("RTFXWaterSettings", (bpy.types.PropertyGroup,),
                {"__annotations__": annotations, "__doc__": core.SETTINGS.doc})


RTFXWaterSettings = _settings_class()


register, unregister = registrar(
    (RTFXWaterSettings,),
    properties=lambda: {("Object", "rtfx_water"): PointerProperty(type=RTFXWaterSettings)})
