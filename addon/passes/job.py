"""A render job: frames rendered with only the needed passes, the effect chain
applied with the numpy core in frame order (afterimages carry across frames), and
each result written atomically. Shared by the ``rtfx.render_passes`` operator and
the ``render`` subcommand.

:func:`frames` is a generator yielding one :class:`FrameResult` per frame, so a
modal operator can run one frame per event and stop between frames. A frame that
fails is reported in its result (``error``) and the job goes on with the next.
"""

import functools
import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass

from ..core import pipeline, threads
from ..core.chain import Chain
from ..scene.camera import chain_with_camera, own_dof_off, stamped_camera
from ..util.atomic import TMP_PREFIX, atomic_path, owned_prefix, remove_stale, temp_folder
from .render import render_frame
from .write import write_frame

FRAME_PREFIX = "rtfx-frame-"
#: Folders of OpenEXR files decoded through Blender (see :mod:`.exr_blender`).
EXR_PREFIX = "rtfx-exr-"


#: Going to a frame is shown in the frame line from this many seconds on (frame
#: handlers such as the water simulation can take minutes for a late frame).
FRAME_CHANGE_SHOWN = 0.05


@dataclass
class FrameResult:
    frame: int
    path: str
    render_seconds: float = 0.0
    passes_seconds: float | None = 0.0  # writing the passes EXR (None: within the render)
    read_seconds: float = 0.0  # reading it back
    frame_change_seconds: float = 0.0  # going to the frame (handlers: the water simulation)
    post_seconds: float = 0.0
    write_seconds: float = 0.0
    error: str = ""
    render_path: str = "numpy"  # "nodes": the chain ran as node groups within the render
    skipped: bool = False
    history: bool = False  # rendered only to feed the afterimage, not written

    def line(self):
        """One line for logs: frame, and the seconds of every step (the render, writing
        the passes EXR, reading it back, the effects, writing the result)."""
        if self.skipped:
            return f"frame {self.frame}: skipped, {self.path} exists"
        if self.error:
            return f"frame {self.frame}: FAILED: {self.error}"
        if self.render_path == "nodes":
            steps = f"render {self.render_seconds:.2f} s (effects as nodes within it)"
            if self.frame_change_seconds >= FRAME_CHANGE_SHOWN:
                steps += f", frame change {self.frame_change_seconds:.2f} s"
            return f"frame {self.frame}: {steps}, write {self.write_seconds:.3f} s -> {self.path}"
        passes = ("passes file in the render" if self.passes_seconds is None
                  else f"passes file {self.passes_seconds:.3f} s")
        steps = (f"render {self.render_seconds:.2f} s, {passes}, "
                 f"read {self.read_seconds:.3f} s, post {self.post_seconds:.3f} s")
        if self.frame_change_seconds >= FRAME_CHANGE_SHOWN:
            steps += f", frame change {self.frame_change_seconds:.2f} s"
        if self.history:
            return f"frame {self.frame}: afterimage history only (not written), {steps}"
        return f"frame {self.frame}: {steps}, write {self.write_seconds:.3f} s -> {self.path}"


def new_afterimage(chain):
    """Afterimage state for ``chain`` (a :class:`~addon.core.chain.Chain`, or plain
    items, checked first); None when no active effect that keeps state across frames
    keeps any (glare with an afterimage)."""
    if not any(s.effect.stateful and s.settings.get("afterimage", 0) > 0
               for s in Chain.of(chain).active()):
        return None
    from ..core.glare import Afterimage

    return Afterimage()


def camera_extra(scene, chain):
    """Scene data the effects take besides their settings: for DOF, the scene
    camera's sensor fit and whether it is orthographic (no depth blur)."""
    from ..scene.camera import lens_extra

    given = lens_extra(scene)
    if not given or not Chain.of(chain).uses("dof"):
        return None
    return {"dof": given}


#: The Flamenco add-on submits a copy of the file, ``NAME.flamenco.blend``.
FARM_COPY_SUFFIX = ".flamenco"


def blend_stem(path):
    """The name frames are called after: the .blend's file name without extension,
    and without the suffix of the copy Flamenco submits (``shot010.flamenco.blend``
    names frames ``shot010_####``)."""
    stem = os.path.splitext(os.path.basename(path))[0]
    if stem.endswith(FARM_COPY_SUFFIX) and len(stem) > len(FARM_COPY_SUFFIX):
        stem = stem[: -len(FARM_COPY_SUFFIX)]
    return stem


def output_path(scene, frame, folder="", *, subfolder=""):
    """Where ``frame`` goes: the scene's output path with ``#`` expanded and the
    format's extension, or ``folder/<file name>_####.<ext>`` when ``folder`` is given
    (the file name as :func:`blend_stem` gives it); inside ``subfolder`` of that
    path's folder when given (one per view layer)."""
    import bpy

    if not folder:
        path = scene.render.frame_path(frame=frame)
    else:
        stem = blend_stem(bpy.data.filepath) or scene.name
        keep = scene.render.filepath
        try:
            scene.render.filepath = os.path.join(os.path.abspath(folder), f"{stem}_####")
            path = scene.render.frame_path(frame=frame)
        finally:
            scene.render.filepath = keep
    if subfolder:
        head, name = os.path.split(path)
        path = os.path.join(head, subfolder, name)
    return path


def layer_folder(name):
    """A folder name for the view layer ``name``: path separators and characters
    file systems refuse become ``_``."""
    safe = re.sub(r'[\\/:*?"<>|\x00-\x1f]', "_", name).strip(" .")
    return safe or "_"


def compositor_note(scene, keep, option="--keep-compositor"):
    """What happens to the scene's own compositor tree, for the log ("" if nothing);
    ``option`` names the switch that keeps it."""
    from .. import compat

    tree = compat.scene_compositor(scene)
    if tree is None:
        return f"rtfx: {option}: the scene has no compositor tree to run" if keep else ""
    if keep:
        return (f"rtfx: the scene's compositor tree {tree.name!r} runs first; the effects work "
                "on its result")
    return (f"rtfx: the scene's compositor tree {tree.name!r} is not run (the effects work on "
            f"the raw render passes); {option} runs it first")


def sequencer_note(scene):
    """A line saying the scene's sequencer strips are not run ("" when it has none
    or does not use them): the render path writes the rendered frame."""
    editor = scene.sequence_editor
    count = len(editor.strips_all) if editor is not None else 0
    if not count or not scene.render.use_sequencer:
        return ""
    strips = "1 sequencer strip is" if count == 1 else f"{count} sequencer strips are"
    return f"rtfx: the scene's {strips} not run (the frames are the rendered scene with the effects)"


def format_note(scene):
    """What the output format changes, for the log ("" if nothing): a multilayer
    output's codec that RTFX writes as another."""
    from .. import compat
    from .multilayer import codec_for

    settings = scene.render.image_settings
    if not compat.is_multilayer(settings):
        return ""
    note = codec_for(settings.exr_codec)[1]
    return f"rtfx: {note}" if note else ""


def passes_path(path):
    """Where the passes of the frame written to ``path`` are kept, when asked."""
    folder, name = os.path.split(path)
    return os.path.join(folder, "passes", os.path.splitext(name)[0] + ".exr")


def frames(scene, chain, frame_list, path_of, *, view_layer=None, keep_passes=False,
           skip_existing=False, preroll=(), reduced=None, keep_compositor=False,
           render_path="numpy"):
    """Render, post-process and write each frame of ``frame_list`` in order.

    path_of(frame) -> output path. With ``skip_existing`` a frame whose output
    exists is not written again (outputs are only ever renamed into place
    complete). Afterimages need every earlier frame, so when the chain keeps one,
    the frames of ``preroll`` (rendered before the list: a farm chunk's lead-in)
    and existing frames that precede a missing one are rendered for the afterimage
    only, never written. ``reduced`` (a :class:`addon.passes.reduced.Spec`) renders
    its collection into a small buffer blended over each frame before the chain.
    ``keep_compositor``: the scene's compositor tree runs before the chain (not
    with ``reduced``). ``render_path``: ``"numpy"``, or ``"nodes"`` for the chain as
    node groups within the render (a job :func:`addon.passes.render_nodes.choose`
    allows it for). Restores the scene's current frame at the end."""
    import bpy

    chain = Chain.of(chain)  # checked once; every frame takes it as it is
    view_layer = view_layer or bpy.context.view_layer
    names = list(chain.needed_passes())
    afterimage = new_afterimage(chain)
    extra = camera_extra(scene, chain)
    start_frame = scene.frame_current
    paths = [path_of(f) for f in frame_list]
    exists = [skip_existing and os.path.isfile(p) for p in paths]
    last_missing = max((i for i, e in enumerate(exists) if not e), default=-1)
    jobs = [(f, "", False) for f in (preroll if afterimage is not None else ())]
    for i, (frame, path) in enumerate(zip(frame_list, paths, strict=True)):
        if not exists[i]:
            jobs.append((frame, path, True))
        elif afterimage is not None and i < last_missing:
            jobs.append((frame, path, False))
        else:
            jobs.append((frame, path, None))
    if render_path == "nodes":
        yield from _nodes_frames(scene, chain, jobs, view_layer, start_frame)
        return
    try:
        for frame, path, write in jobs:
            if write is None:
                yield FrameResult(frame, path, skipped=True)
                continue
            yield _one(scene, chain, frame, path, names, view_layer, afterimage, extra,
                       keep_passes and write, write, reduced, keep_compositor)
    finally:
        scene.frame_set(start_frame)
        threads.release()


def _nodes_frames(scene, chain, jobs, view_layer, start_frame):
    from ..nodes.chain_tree import own_groups
    from .render_nodes import render_frame_nodes

    try:
        with own_groups():  # the groups are built once for the job, removed after it
            for frame, path, write in jobs:
                if write is None:
                    yield FrameResult(frame, path, skipped=True)
                    continue
                result = FrameResult(frame, path, render_path="nodes")
                times = {}
                try:
                    with own_dof_off(scene, chain):
                        render_frame_nodes(scene, frame, chain, path, view_layer=view_layer,
                                           extra_of=camera_extra, times=times)
                    result.render_seconds, result.write_seconds = times["render"], times["write"]
                    result.frame_change_seconds = times["frame_change"]
                except Exception as exc:  # one failed frame must not stop the others
                    result.error = f"{type(exc).__name__}: {exc}"
                yield result
    finally:
        scene.frame_set(start_frame)


def _one(scene, chain, frame, path, names, view_layer, afterimage, extra, keep_passes,
         write=True, reduced=None, keep_compositor=False):
    result = FrameResult(frame, path, history=not write)
    try:
        with temp_folder(FRAME_PREFIX) as folder:
            if reduced is None:
                render = functools.partial(render_frame, keep_compositor=keep_compositor)
            else:
                from .reduced import render_frame_reduced

                render = functools.partial(render_frame_reduced, spec=reduced,
                                           keep_compositor=keep_compositor)
            # RTFX blurs the pinhole frame: the camera's own depth of field off; the
            # kept passes carry the camera in their header for a later apply.
            times = {}
            with own_dof_off(scene, chain), stamped_camera(scene):
                passes, exr, result.render_seconds = render(
                    scene, frame, names, folder, view_layer=view_layer, times=times
                )
            result.passes_seconds, result.read_seconds = times["passes_file"], times["read"]
            result.frame_change_seconds = times.get("frame_change", 0.0)
            started = time.perf_counter()
            lens_chain = chain_with_camera(chain, scene)  # at this frame: lenses animate
            image = pipeline.run(lens_chain, passes, afterimage=afterimage, extra=extra)
            result.post_seconds = time.perf_counter() - started
            if not write:
                return result
            started = time.perf_counter()
            write_frame(image, path, scene, layer=view_layer.name, passes=passes)
            if keep_passes:
                with atomic_path(passes_path(path)) as tmp:
                    shutil.copyfile(exr, tmp)
            result.write_seconds = time.perf_counter() - started
    except Exception as exc:  # one failed frame must not stop the others
        result.error = f"{type(exc).__name__}: {exc}"
    return result


def output_folders(paths, *, keep_passes=False):
    """The folders the outputs ``paths`` (and their kept passes) go to, in order."""
    folders = {}
    for path in paths:
        folders[os.path.dirname(os.path.abspath(path))] = None
        if keep_passes:
            folders[os.path.dirname(passes_path(os.path.abspath(path)))] = None
    return list(folders)


def check_writable(folders):
    """Raise ValueError naming the first of ``folders`` that cannot be created or
    written (a file in the way, a read-only folder or disk), before any frame is
    rendered. A folder that is missing is created, as writing the frame would."""
    for folder in folders:
        try:
            os.makedirs(folder, exist_ok=True)
        except (FileExistsError, NotADirectoryError):
            raise ValueError(f"output folder {folder!r}: a file is in the way") from None
        except OSError as exc:
            raise ValueError(f"output folder {folder!r}: cannot be created ({exc.strerror})") from None
        try:
            fd, probe = tempfile.mkstemp(dir=folder, prefix=owned_prefix(TMP_PREFIX))
            os.close(fd)
            os.remove(probe)
        except OSError as exc:
            raise ValueError(f"output folder {folder!r}: cannot be written ({exc.strerror})") from None


def remove_leftovers(folders):
    """Remove what killed runs left: temporary outputs in ``folders`` and frame
    folders in the temporary directory, each only when its run has ended
    (:func:`addon.util.atomic.is_stale`). Returns the paths removed."""
    removed = []
    for folder in folders:
        removed += remove_stale(folder, TMP_PREFIX)
    for kind in (FRAME_PREFIX, EXR_PREFIX):
        removed += remove_stale(tempfile.gettempdir(), kind)
    return removed


def scene_chain(scene):
    """The effect chain stored in ``scene``, checked (a :class:`~addon.core.chain.Chain`;
    empty when the scene has none or the chain module is not part of this build, or
    RTFX is not registered)."""
    try:
        from ..scene.chain import CHAIN, chain_from_scene
    except ImportError:
        return Chain()
    if not hasattr(scene, CHAIN):  # the add-on is not registered in this Blender
        return Chain()
    return Chain.of(chain_from_scene(scene) or [])
