"""The ``rtfx.water_reflection`` operator: add ``RTFX Water Reflection`` to the
scene's compositor for one water object, with the frame itself as the reflection
flipped at the camera's horizon row (one render: the fast preview path for
Workbench and EEVEE), the Normal pass, the object's cryptomatte matte as the water mask and
the camera inputs filled from the scene camera. For an exact planar reflection,
render the mirror camera (:func:`addon.core.reflection.mirror_camera`, the water
hidden) into the Reflection input and set Horizon to 0.5. Thin: errors reported."""

import bpy

from .. import api, compat
from ..core import reflection
from ..scene import camera
from ..util.registration import registrar
from .specs import water_reflection as spec

NAME = spec.NAME


def fill_camera(scene, node, *, horizon=True):
    """Copy the scene camera's view into the group's camera inputs (and its horizon
    row into Horizon); returns the settings, or {} without a perspective camera."""
    view = camera.view_settings(scene)
    if not view:
        return {}
    for port in reflection.SETTINGS.ports:
        if port.camera:
            node.inputs[port.label].default_value = view[port.camera]
    if horizon:
        node.inputs["Horizon"].default_value = reflection.horizon_row(
            up=view["up"], back=view["back"], tan_y=view["tan_y"])
    return view


def water_mask(scene, tree, node, water):
    """Feed the group's Mask from a Cryptomatte matte of ``water`` (every render
    engine writes the object cryptomatte; object index passes are Cycles only).
    Returns the Cryptomatte node."""
    link = node.inputs["Image"].links[0] if node.inputs["Image"].is_linked else None
    if link is None or link.from_node.bl_idname != "CompositorNodeRLayers":
        raise ValueError("the water reflection's Image does not come from a Render Layers node")
    rl = link.from_node
    view_layer = scene.view_layers[rl.layer] if rl.layer else scene.view_layers[0]
    view_layer.use_pass_cryptomatte_object = True
    matte = tree.nodes.new("CompositorNodeCryptomatteV2")
    matte.location = (node.location.x - 200, node.location.y - 250)
    matte.source = "RENDER"
    matte.scene = scene
    layer = f"{view_layer.name}.CryptoObject"
    if layer in {i.identifier for i in matte.bl_rna.properties["layer_name"].enum_items_static}:
        matte.layer_name = layer
    matte.matte_id = water.name
    tree.links.new(link.from_socket, matte.inputs["Image"])
    tree.links.new(matte.outputs["Matte"], node.inputs["Mask"])
    return matte


class RTFX_OT_water_reflection(bpy.types.Operator):
    """Add an offset water reflection for the active object: the frame flipped at the horizon, moved by the Normal pass, mixed by Fresnel"""

    bl_idname = "rtfx.water_reflection"
    bl_label = "Add RTFX Water Reflection"
    bl_options = {"REGISTER", "UNDO"}

    water: bpy.props.StringProperty(name="Water", description="The water object (default: the active object)")

    def execute(self, context):
        scene = context.scene
        name = self.water or (context.active_object.name if context.active_object else "")
        water = scene.objects.get(name)
        if water is None or water.type != "MESH":
            self.report({"ERROR"}, f"RTFX: no water mesh {name!r} in the scene; select the water")
            return {"CANCELLED"}
        if not camera.view_settings(scene):
            self.report({"ERROR"}, "RTFX: the water reflection needs a perspective scene camera")
            return {"CANCELLED"}
        try:
            node = api.add_effect(scene, NAME)
            tree = compat.compositor_tree(scene)
            frame = node.inputs["Image"].links[0].from_socket
            tree.links.new(frame, node.inputs["Reflection"])
            fill_camera(scene, node)
            water_mask(scene, tree, node, water)
        except (ValueError, RuntimeError, KeyError) as exc:
            self.report({"ERROR"}, f"RTFX: could not add the water reflection: {exc}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Added {NAME} for {water.name}")
        return {"FINISHED"}


register, unregister = registrar((RTFX_OT_water_reflection,))
