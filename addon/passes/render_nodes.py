"""The in-process render path: the effect chain as RTFX node groups in a temporary
compositor tree, run by Blender within the render, and the composite saved with
the scene's output settings. No passes file is written or read and no numpy
chain runs; the groups match the numpy core within the tolerances their tests
state.

:func:`choose` picks the path for a job (``numpy``, ``nodes`` or ``auto``) and
says why; :func:`render_frame_nodes` renders one frame this way. Everything
changed for the render (the compositor tree the scene runs, the passes, output
and post-processing switches, the current frame's lens in the groups) is put back
afterwards, also on failure, and the file's own node groups are never rebuilt
(:func:`addon.nodes.chain_tree.own_groups`).
"""

import os
import time

from .. import compat
from ..core import pipeline
from ..util.atomic import atomic_path
from .enable import only_passes
from .render import saved_output
from .write import check_complete

PATHS = ("auto", "numpy", "nodes")
DEFAULT_PATH = "auto"
PATH_HELP = {
    "auto": "the cheaper of the two for this chain and frame size (the log says which "
            "and why)",
    "numpy": "render the needed passes into a passes file and apply the chain with the "
             "numpy core",
    "nodes": "the chain as RTFX node groups in a temporary compositor tree, run within the "
             "render (no passes file)",
}

#: What each effect costs per megapixel on each path, ``(numpy, nodes)`` in
#: seconds: the numpy chain (median of 3) and the group in Blender's CPU compositor
#: beyond a pass-through tree (interleaved rounds, as ``bench nodes`` measures),
#: each effect at its defaults at 1920x1080 on 2 cores with nothing else running
#: (bpy 5.0.1, numpy 1.26; ``bench all``); ``bench render`` prints both paths per
#: frame beside what this predicts.
COST_PER_MPX = {
    "glare": (0.022, 0.23),
    "dof": (0.045, 0.14),
    "heat_haze": (0.23, 0.11),
    "edges": (0.019, 0.080),
    "illustration": (0.021, 0.10),
    "camera": (0.020, 0.060),
    "projector": (0.009, 0.048),
}
#: The numpy path's own steps per megapixel and pass: writing the passes EXR and
#: reading it back (the node path has neither; 0.12 s for three passes at 1920x1080).
PASSES_FILE_PER_MPX = 0.02
#: The cores those figures were measured on. Blender's compositor scaled 1.8-2.1x
#: from 1 to 2 cores here and is taken to scale on with the cores (unmeasured
#: beyond 2); the numpy chain, bound by memory, gained nothing from a second
#: thread here and is taken not to.
MEASURED_CORES = 2


def render_cores(scene):
    """The cores Blender renders and composites with (the scene's fixed thread
    count, or every core)."""
    r = scene.render
    if r.threads_mode == "FIXED":
        return max(1, r.threads)
    return max(1, os.cpu_count() or 1)


def estimate(chain, size, cores):
    """``(numpy, nodes)``: the estimated seconds per frame each path adds to the
    render for ``chain`` at ``size`` (width, height) with ``cores`` (from
    :data:`COST_PER_MPX`; the result's write, about the same on both, left out: 0.29
    against 0.29 s at 1920x1080, 1.25 against 1.29 s at 3840x2160 as PNG)."""
    mpx = size[0] * size[1] / 1e6
    items = pipeline.active(chain)
    numpy_s = sum(COST_PER_MPX[name][0] for name, _ in items)
    numpy_s += PASSES_FILE_PER_MPX * len(pipeline.needed_passes(chain))
    nodes_s = sum(COST_PER_MPX[name][1] for name, _ in items) * MEASURED_CORES / max(1, cores)
    return numpy_s * mpx, nodes_s * mpx


def frame_size(scene):
    """The rendered frame's ``(width, height)`` in pixels."""
    r = scene.render
    pct = r.resolution_percentage
    return max(1, r.resolution_x * pct // 100), max(1, r.resolution_y * pct // 100)


def _cannot(chain, scene, *, keep_compositor, reduced, keep_passes):
    """Why the node path cannot render this job ("" when it can)."""
    from ..nodes.chain_tree import not_as_nodes

    if pipeline.is_identity(chain):
        return "the chain changes nothing (no active effect)"
    reason = not_as_nodes(chain, frame_size(scene))
    if reason:
        return reason
    if keep_compositor:
        return "the scene's own compositor tree runs first (keep compositor)"
    if reduced is not None:
        return "a reduced-resolution buffer is blended into the render before the chain"
    if keep_passes:
        return "the passes are kept, and only the numpy path writes a passes file"
    if compat.is_multilayer(scene.render.image_settings):
        return ("the output is a multilayer EXR, which holds the chain's passes beside the "
                "frame as the numpy path writes them")
    return ""


def choose(requested, chain, scene, *, keep_compositor=False, reduced=None, keep_passes=False):
    """``(path, reason)``: the path a job takes, ``"numpy"`` or ``"nodes"``, and one
    line saying why. ``requested``: one of :data:`PATHS`. A job the node path cannot
    render takes the numpy path whatever was requested, and the reason says what
    stands in the way. Under ``auto`` the node path is taken where its groups equal
    the numpy core within their tolerance (5.x: 4.5's Translate cannot extend the
    border texel, which darkens the glare and blur near the frame's border) and
    where :func:`estimate` puts it below the numpy path for this chain, frame size
    and core count. On the 2 cores the figures were measured on, that is never but
    for heat haze alone: the numpy core is 2-10x cheaper per effect than the groups
    in Blender's CPU compositor, more than the passes file it needs costs."""
    if requested not in PATHS:
        raise ValueError(f"path: must be one of {', '.join(PATHS)}, got {requested!r}")
    if requested == "numpy":
        return "numpy", "asked for"
    cannot = _cannot(chain, scene, keep_compositor=keep_compositor, reduced=reduced,
                     keep_passes=keep_passes)
    if cannot:
        return "numpy", (f"the node path cannot: {cannot}" if requested == "nodes" else cannot)
    if requested == "nodes":
        if not compat.has_extend():
            return "nodes", ("asked for; on this Blender the groups read zero outside the "
                             "frame where the numpy core repeats the border")
        return "nodes", "asked for"
    if not compat.has_extend():
        return "numpy", ("this Blender's Translate cannot extend the border texel: the node "
                         "groups would darken the frame's border against the numpy core")
    size, cores = frame_size(scene), render_cores(scene)
    numpy_s, nodes_s = estimate(chain, size, cores)
    path = "nodes" if nodes_s < numpy_s else "numpy"
    return path, (f"the cheaper at {size[0]}x{size[1]} on {cores} cores: estimated "
                  f"{numpy_s:.2f} s per frame after the render for numpy (passes file, "
                  f"read, chain), {nodes_s:.2f} s for the nodes in the compositor")


def render_frame_nodes(scene, frame, chain, path, *, view_layer, extra_of=None, times=None):
    """Render ``frame`` of ``scene`` with ``chain`` as node groups in a temporary
    compositor tree and save the composite to ``path`` (atomically: a temporary
    name in the same folder, checked whole, then renamed). The chain's lenses are
    read from the scene camera at the frame (they animate). ``extra_of(scene, chain)``: the DOF's camera extras (see
    :func:`addon.passes.job.camera_extra`). ``times`` (a dict), when given, receives
    ``render`` (the render, compositor included), ``frame_change`` and ``write``
    in seconds. Returns the render seconds."""
    import bpy

    from ..nodes.chain_tree import build, render_layer_sources
    from ..scene.camera import chain_with_camera

    names = list(pipeline.needed_passes(chain))
    with saved_output(scene), only_passes(scene, view_layer, names), \
            compat.temporary_compositor(scene) as (tree, outputs):
        render = scene.render
        render.use_compositing = True
        render.use_sequencer = False
        started = time.perf_counter()
        scene.frame_set(frame)  # frame handlers (the water) and the animated lens
        frame_change = time.perf_counter() - started
        lens_chain = chain_with_camera(chain, scene)
        extra = extra_of(scene, chain) if extra_of is not None else None
        layers = tree.nodes.new("CompositorNodeRLayers")
        layers.scene = scene
        layers.layer = view_layer.name
        layers.location = (-300, 0)
        nodes = build(tree, lens_chain, render_layer_sources(layers, names), outputs[0],
                      width=frame_size(scene)[0], extra=extra)
        for out in outputs[1:]:
            tree.links.new(nodes[-1].outputs["Image"], out)
        started = time.perf_counter()
        bpy.ops.render.render(write_still=False, scene=scene.name, layer=view_layer.name)
        seconds = time.perf_counter() - started
        result = bpy.data.images.get("Render Result")
        if result is None:
            raise RuntimeError("the render left no Render Result")
        started = time.perf_counter()
        with atomic_path(path) as tmp:
            result.save_render(tmp, scene=scene)
            check_complete(tmp, render.image_settings.file_format, name=path)
        written = time.perf_counter() - started
    if times is not None:
        times.update(render=seconds, frame_change=frame_change, write=written)
    return seconds
