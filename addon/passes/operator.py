"""The ``rtfx.render_passes`` operator: render the current frame or the scene's
frame range with only the passes the scene's effect chain needs, apply the chain
with the numpy core (afterimages carry across frames in order) and write each
result to the scene's output path, in the scene's output format (a multilayer EXR
gets the finished frame as the view layer's Combined pass). Only the active view
layer is rendered; the scene's own compositor tree is not run unless Keep
Compositor is on (a report says so). Path: the chain by the numpy core on a passes
file, or as node groups within the render; Auto takes the cheaper (a report says
which and why, see :mod:`addon.passes.render_nodes`).

In the UI it runs modally, one frame per timer event, with a progress bar; Esc
cancels between frames. In the background (``blender -b``) it runs to the end
and prints one line per frame (frame, render time, post time). Errors are
reported, never raised: a bad chain cancels before anything renders; a failed
frame leaves no file (results are renamed into place whole) and the others go on.
"""

import os

import bpy

from .. import compat
from ..util.registration import registrar
from . import job, reduced, render_nodes
from .scene_file import missing_files


def _plan(scene, animation, keep_passes=False):
    """``(chain, frames, reduced spec or None)`` for ``scene``, or a ValueError saying
    what is wrong (also an output folder that cannot be written); removes what
    killed runs left."""
    chain = job.scene_chain(scene)  # checked: a bad chain cancels before anything renders
    if scene.camera is None:
        raise ValueError(f"scene {scene.name!r} has no camera")
    if scene.render.is_movie_format:
        raise ValueError("the output is a movie; choose an image format to render RTFX frames")
    if animation:
        frames = list(range(scene.frame_start, scene.frame_end + 1, scene.frame_step))
    else:
        frames = [scene.frame_current]
    blend = os.path.realpath(bpy.data.filepath) if bpy.data.filepath else ""
    paths = [scene.render.frame_path(frame=frame) for frame in frames]
    for path in paths:
        if blend and os.path.realpath(path) == blend:
            raise ValueError(f"output {path!r} would overwrite the .blend; change the output path")
    small = reduced.scene_spec(scene)
    if small is not None:
        reduced.collection_objects(scene, small.collection)
    folders = job.output_folders(paths, keep_passes=keep_passes)
    job.check_writable(folders)
    job.remove_leftovers(folders)
    return chain, frames, small


class RTFX_OT_render_passes(bpy.types.Operator):
    """Render with only the passes the RTFX effect chain needs and apply the chain"""

    bl_idname = "rtfx.render_passes"
    bl_label = "Render RTFX Passes"
    bl_options = {"REGISTER"}

    animation: bpy.props.BoolProperty(
        name="Animation", description="Render the scene's frame range instead of the current frame",
        default=False,
    )
    keep_passes: bpy.props.BoolProperty(
        name="Keep Passes", description="Also keep each frame's passes as passes/NAME.exr",
        default=False,
    )
    keep_compositor: bpy.props.BoolProperty(
        name="Keep Compositor",
        description="Run the scene's own compositor tree first and the effects on its result "
        "(otherwise the effects work on the raw render)",
        default=False,
    )
    render_path: bpy.props.EnumProperty(
        name="Path", description="How the effect chain runs",
        items=[(k, k.title(), v) for k, v in render_nodes.PATH_HELP.items()],
        default=render_nodes.DEFAULT_PATH,
    )

    def _start(self, context):
        try:
            chain, frames, small = _plan(context.scene, self.animation, self.keep_passes)
        except (ValueError, AttributeError, KeyError) as exc:
            self.report({"ERROR"}, f"RTFX: {exc}")
            return False
        scene = context.scene
        keep = self.keep_compositor and compat.scene_compositor(scene) is not None
        if keep and small is not None:
            self.report({"ERROR"}, "RTFX: Keep Compositor does not go with a reduced-resolution "
                        "buffer (it is blended into the raw render)")
            return False
        for note in (job.compositor_note(scene, self.keep_compositor, "Keep Compositor"),
                     job.sequencer_note(scene), job.format_note(scene)):
            if note:
                self.report({"INFO"}, note.replace("rtfx: ", "RTFX: ", 1))
        for line in missing_files():
            self.report({"WARNING"}, f"RTFX: {line}")
        path, why = render_nodes.choose(self.render_path, chain, scene, keep_compositor=keep,
                                        reduced=small, keep_passes=self.keep_passes)
        self.report({"INFO"}, f"RTFX: render path {path}: {why}")
        self._frames = frames
        self._failed = []
        self._done = 0
        self._steps = job.frames(
            scene, chain, frames, lambda f: scene.render.frame_path(frame=f),
            view_layer=context.view_layer, keep_passes=self.keep_passes, reduced=small,
            keep_compositor=keep, render_path=path,
        )
        return True

    def _step(self):
        """Run one frame; False when there are no more."""
        try:
            result = next(self._steps)
        except StopIteration:
            return False
        except Exception as exc:  # the job itself failed (not a single frame)
            self._failed.append((None, f"{type(exc).__name__}: {exc}"))
            return False
        self._done += 1
        print(f"RTFX {result.line()}", flush=True)
        if result.error:
            self._failed.append((result.frame, result.error))
            self.report({"WARNING"}, f"RTFX frame {result.frame} failed: {result.error}")
        return True

    def _finish(self):
        self._steps.close()  # restores the current frame
        if self._failed:
            which = ", ".join(str(f) for f, _ in self._failed if f is not None) or "job"
            self.report({"ERROR"}, f"RTFX: failed ({which}): {self._failed[0][1]}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"RTFX: wrote {self._done} frame(s)")
        return {"FINISHED"}

    def execute(self, context):
        if not self._start(context):
            return {"CANCELLED"}
        while self._step():
            pass
        return self._finish()

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        if not self._start(context):
            return {"CANCELLED"}
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.05, window=context.window)
        wm.progress_begin(0, len(self._frames))
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self.report({"WARNING"}, f"RTFX: cancelled after {self._done} frame(s)")
            self._stop(context)
            self._steps.close()
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        more = self._step()
        context.window_manager.progress_update(self._done)
        if more and self._done < len(self._frames):
            return {"RUNNING_MODAL"}
        self._stop(context)
        return self._finish()

    def _stop(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()


def _menu(self, context):
    self.layout.separator()
    self.layout.operator(RTFX_OT_render_passes.bl_idname, text="Render RTFX Image")
    op = self.layout.operator(RTFX_OT_render_passes.bl_idname, text="Render RTFX Animation")
    op.animation = True


register, unregister = registrar((RTFX_OT_render_passes,), menus={"TOPBAR_MT_render": _menu})
