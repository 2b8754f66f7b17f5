"""Water settings stored on the plane object (``object.rtfx_water``).

Every setting that changes the simulated field invalidates that plane's cached
frames, so the next frame change re-simulates from the start frame.
"""

import bpy
from bpy.props import (
    BoolProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..core.water import K_LIMIT
from ..util.registration import registrar

K_DESCRIPTION = (
    "Wave speed k = (c*dt/dx)^2, in squared grid cells per frame (0.25: a ring grows by "
    "half a cell per frame). 1/2 is the stability limit of the 2-D recurrence: at 1/2 "
    "undamped waves stop losing energy and above it they grow without bound, so values "
    "over 0.5 are refused"
)


#: Folders may be given relative to the .blend ("//...").
_RELATIVE = {"PATH_SUPPORTS_BLEND_RELATIVE"}


def _invalidate(self, _context):
    from . import sim

    sim.invalidate(self.id_data)


class RTFXWaterSettings(bpy.types.PropertyGroup):
    enabled: BoolProperty(name="Enabled", default=False, update=_invalidate)
    resolution: IntProperty(
        name="Grid Resolution",
        description="Simulation cells along each side of the plane (the images are this size)",
        default=256, min=8, max=4096, soft_max=2048, update=_invalidate,
    )
    wave_speed: FloatProperty(
        name="Wave Speed k", description=K_DESCRIPTION,
        default=0.25, min=0.0, max=1.0, soft_max=K_LIMIT, precision=3, update=_invalidate,
    )
    half_life: FloatProperty(
        name="Damping Half-Life",
        description="Frames after which a wave's height has halved (larger: calmer water keeps rippling longer)",
        default=30.0, min=0.5, soft_max=1000.0, max=1.0e6, update=_invalidate,
    )
    edge: EnumProperty(
        name="Borders",
        items=[
            ("WRAP", "Wrap", "Waves leaving one side enter the opposite side: the field tiles seamlessly"),
            ("CLOSED", "Closed", "Waves reflect off the plane's borders, like the walls of a pool"),
        ],
        default="WRAP", update=_invalidate,
    )
    rain_rate: FloatProperty(
        name="Rain Rate", description="Mean number of rain drops per frame on the whole plane",
        default=0.0, min=0.0, soft_max=50.0, max=10000.0, update=_invalidate,
    )
    drop_size: FloatProperty(
        name="Drop Size", description="Radius of a rain drop as a fraction of the plane's longer side",
        default=0.01, min=0.0005, max=0.5, precision=4, subtype="FACTOR", update=_invalidate,
    )
    drop_amount: FloatProperty(
        name="Drop Strength",
        description="Depth a rain drop pushes the surface down at its centre, as a fraction of "
                    "the drop's radius (so drops look the same at any grid resolution)",
        default=0.5, min=0.0, soft_max=5.0, max=1000.0, update=_invalidate,
    )
    seed: IntProperty(name="Seed", description="Random seed of the rain", default=0, min=0, update=_invalidate)
    collider_collection: PointerProperty(
        name="Colliders", type=bpy.types.Collection,
        description="Objects in this collection push the surface as they cross the plane",
        update=_invalidate,
    )
    collider_shape: EnumProperty(
        name="Collider Shape",
        items=[
            ("MESH", "Mesh", "Use each collider's mesh (ray cast through every covered cell)"),
            ("BOUNDS", "Bounds", "Use each collider's oriented bounding box (fast)"),
        ],
        default="MESH", update=_invalidate,
    )
    collider_strength: FloatProperty(
        name="Push Strength",
        description="Height change per unit of change in the collider's depth below the plane at a cell",
        default=1.0, min=0.0, soft_max=20.0, max=1000.0, update=_invalidate,
    )
    normal_strength: FloatProperty(
        name="Normal Strength", description="Scale of the height slopes when turning heights into normals",
        default=1.0, min=0.0, soft_max=20.0, max=1000.0, update=_invalidate,
    )
    start_frame: IntProperty(
        name="Start Frame", description="Frame at which the surface is flat and the simulation starts",
        default=1, update=_invalidate,
    )
    cache_interval: IntProperty(
        name="Cache Interval",
        description="Keep the full state every this many frames; other frames are replayed from the nearest kept one",
        default=10, min=1, max=1000, update=_invalidate,
    )
    height_image: PointerProperty(name="Height Image", type=bpy.types.Image)
    normal_image: PointerProperty(name="Normal Image", type=bpy.types.Image)
    material: PointerProperty(name="Material", type=bpy.types.Material)
    baked: BoolProperty(name="Baked", description="The material reads the baked image sequences", default=False)
    bake_directory: StringProperty(
        name="Bake Directory", subtype="DIR_PATH", default="//rtfx_water/", options=_RELATIVE,
        description="Folder for the baked height and normal EXR sequences",
    )
    export_directory: StringProperty(
        name="Export Directory", subtype="DIR_PATH", default="//rtfx_water_export/", options=_RELATIVE,
        description="Folder for the exported tileable normal maps",
    )
    export_format: EnumProperty(
        name="Export Format",
        items=[
            ("PNG", "PNG 16-bit", "16-bit PNG, normals encoded as 0.5 + 0.5 n"),
            ("OPEN_EXR", "OpenEXR", "32-bit float EXR, normals encoded as 0.5 + 0.5 n"),
        ],
        default="PNG",
    )


register, unregister = registrar(
    (RTFXWaterSettings,),
    properties=lambda: {("Object", "rtfx_water"): PointerProperty(type=RTFXWaterSettings)})
