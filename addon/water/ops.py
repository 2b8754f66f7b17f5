"""Operators: add and remove water on a plane, bake, export tileable normal maps.

The file-writing work is in plain generator functions (:func:`bake_frames`,
:func:`export_frames`) that yield after each frame, so the operators can run them
modally (progress, Esc to cancel) in the UI and in one go in background mode.
"""

import os

import bpy

from ..core import water as core
from . import image, material, sim

HEIGHT_STEM = "height"
NORMAL_STEM = "normal"


def _directory(path, obj):
    return os.path.join(bpy.path.abspath(path), bpy.path.clean_name(obj.name))


def add_water(obj, scene):
    """Give ``obj`` water settings, images and the material. Returns an error
    message, or "" on success."""
    if obj is None or obj.type != "MESH":
        return "Select a mesh plane to add water to"
    s = obj.rtfx_water
    if s.enabled:
        return f"{obj.name!r} already has RTFX water"
    s.enabled = True
    if not sim.update_object(obj, scene.frame_current):
        message = sim.status(obj)
        remove_water(obj)
        return message
    material.create(obj)
    # The frame-change handler rewrites images while a render runs: Blender asks
    # handlers that change data during rendering to lock the interface.
    scene.render.use_lock_interface = True
    return ""


def _sequence_images(s):
    mat = s.material
    if mat is None or mat.node_tree is None:
        return []
    found = []
    for name in (material.IMAGE_NODE, material.HEIGHT_NODE):
        node = mat.node_tree.nodes.get(name)
        if node is not None and node.image is not None and node.image.source == "SEQUENCE":
            found.append(node.image)
    return found


def remove_water(obj):
    """Remove everything add_water and bake made on ``obj`` (files on disk stay)."""
    s = obj.rtfx_water
    baked = _sequence_images(s)
    material.remove(obj)
    for img in (s.height_image, s.normal_image, *baked):
        image.remove_image(img)
    sim.invalidate(obj)
    obj.property_unset("rtfx_water")


def bake_frames(scene, obj, directory, first, last):
    """Write ``height_####.exr`` and ``normal_####.exr`` for scene frames
    first..last into ``directory``; yields (done, total) after each frame."""
    s = obj.rtfx_water
    total = last - first + 1
    for i, frame in enumerate(range(first, last + 1)):
        w = sim.simulate(obj, frame)
        n = core.normals(w.h, strength=s.normal_strength, edge=w.edge)
        image.save_exr(image.frame_path(directory, HEIGHT_STEM, frame, "exr"), w.h)
        image.save_exr(image.frame_path(directory, NORMAL_STEM, frame, "exr"), core.encode_normals(n))
        yield i + 1, total


def use_bake(obj, directory, first, last):
    """Switch the material to the baked sequences."""
    s = obj.rtfx_water
    old = _sequence_images(s)
    normal = image.load_sequence(image.frame_path(directory, NORMAL_STEM, first, "exr"),
                                 f"{obj.name} Normal Baked")
    height = image.load_sequence(image.frame_path(directory, HEIGHT_STEM, first, "exr"),
                                 f"{obj.name} Height Baked")
    material.set_images(s.material, normal, height)
    material.use_sequence(s.material, first, last - first + 1)
    for img in old:
        image.remove_image(img)
    s.baked = True


def free_bake(obj):
    """Back to the live simulation images."""
    s = obj.rtfx_water
    old = _sequence_images(s)
    if s.material is not None:
        material.set_images(s.material, s.normal_image, s.height_image)
    for img in old:
        image.remove_image(img)
    s.baked = False


def export_frames(scene, obj, directory, first, last, fmt="PNG"):
    """Tileable normal maps with renormalised mips for frames first..last:
    ``normal_mip<L>_####.png`` (or .exr). Needs wrap borders (ValueError otherwise).
    Yields (done, total) after each frame."""
    s = obj.rtfx_water
    if s.edge != "WRAP":
        raise ValueError("Tileable export needs Borders set to Wrap (closed borders do not tile)")
    ext = "exr" if fmt == "OPEN_EXR" else "png"
    total = last - first + 1
    for i, frame in enumerate(range(first, last + 1)):
        w = sim.simulate(obj, frame)
        n = core.normals(w.h, strength=s.normal_strength, edge="wrap")
        for level, mip in enumerate(core.normal_mips(n)):
            path = image.frame_path(directory, f"{NORMAL_STEM}_mip{level}", frame, ext)
            encoded = core.encode_normals(mip)
            if ext == "png":
                image.save_png16(path, encoded)
            else:
                image.save_exr(path, encoded)
        yield i + 1, total


class _Modal:
    """Runs a frame generator: all at once in background, otherwise one frame per
    timer tick with a progress bar; Esc cancels (files already written stay whole)."""

    _job = None
    _timer = None

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and obj.type == "MESH" and obj.rtfx_water.enabled

    def start(self, context, job):
        self._job = job
        if bpy.app.background:
            try:
                for _ in job:
                    pass
            except (ValueError, OSError, RuntimeError) as exc:
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
            return self.finish(context)
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.001, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _stop(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()

    def modal(self, context, event):
        if event.type == "ESC":
            self._stop(context)
            self.report({"WARNING"}, "Cancelled; the frames written so far are complete")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            done, total = next(self._job)
        except StopIteration:
            self._stop(context)
            return self.finish(context)
        except (ValueError, OSError, RuntimeError) as exc:
            self._stop(context)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        context.window_manager.progress_update(int(100 * done / total))
        context.workspace.status_text_set(f"RTFX Water: frame {done}/{total} (Esc to cancel)")
        if done == total:
            context.workspace.status_text_set(None)
        return {"RUNNING_MODAL"}


class RTFX_OT_water_add(bpy.types.Operator):
    bl_idname = "rtfx.water_add"
    bl_label = "Add RTFX Water"
    bl_description = "Turn the active plane into a rippling water surface"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        message = add_water(context.object, context.scene)
        if message:
            self.report({"ERROR"}, message)
            return {"CANCELLED"}
        return {"FINISHED"}


class RTFX_OT_water_remove(bpy.types.Operator):
    bl_idname = "rtfx.water_remove"
    bl_label = "Remove RTFX Water"
    bl_description = "Remove the water settings, images and material from the active plane"
    bl_options = {"REGISTER", "UNDO"}

    poll = classmethod(_Modal.poll.__func__)

    def execute(self, context):
        remove_water(context.object)
        return {"FINISHED"}


class RTFX_OT_water_bake(_Modal, bpy.types.Operator):
    bl_idname = "rtfx.water_bake"
    bl_label = "Bake RTFX Water"
    bl_description = ("Write height and normal EXR sequences for the scene's frame range and "
                      "make the material read them (render farms need no simulation)")

    def execute(self, context):
        obj, scene = context.object, context.scene
        self._args = (obj, _directory(obj.rtfx_water.bake_directory, obj),
                      scene.frame_start, scene.frame_end)
        return self.start(context, bake_frames(scene, *self._args))

    def finish(self, context):
        use_bake(*self._args)
        self.report({"INFO"}, f"Baked frames {self._args[2]}-{self._args[3]} to {self._args[1]}")
        return {"FINISHED"}


class RTFX_OT_water_free_bake(bpy.types.Operator):
    bl_idname = "rtfx.water_free_bake"
    bl_label = "Use Live Simulation"
    bl_description = "Make the material read the live simulation again (baked files stay on disk)"
    bl_options = {"REGISTER", "UNDO"}

    poll = classmethod(_Modal.poll.__func__)

    def execute(self, context):
        free_bake(context.object)
        sim.update_object(context.object, context.scene.frame_current)
        return {"FINISHED"}


class RTFX_OT_water_export(_Modal, bpy.types.Operator):
    bl_idname = "rtfx.water_export"
    bl_label = "Export Tileable Normal Map"
    bl_description = ("Write a seamless normal map sequence with renormalised mip levels "
                      "for the scene's frame range (needs wrap borders)")

    def execute(self, context):
        obj, scene = context.object, context.scene
        s = obj.rtfx_water
        if s.edge != "WRAP":
            self.report({"ERROR"}, "Tileable export needs Borders set to Wrap (closed borders do not tile)")
            return {"CANCELLED"}
        self._dir = _directory(s.export_directory, obj)
        return self.start(context, export_frames(scene, obj, self._dir, scene.frame_start,
                                                 scene.frame_end, s.export_format))

    def finish(self, context):
        self.report({"INFO"}, f"Exported normal maps to {self._dir}")
        return {"FINISHED"}


CLASSES = (RTFX_OT_water_add, RTFX_OT_water_remove, RTFX_OT_water_bake,
           RTFX_OT_water_free_bake, RTFX_OT_water_export)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
