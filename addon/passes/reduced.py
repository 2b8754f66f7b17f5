"""Render one collection's translucent objects into a small buffer and blend it
over the main render (talk: "縮小バッファによる高速化"; the blend is
:func:`addon.core.reduced.composite`).

Per frame:

1. the main render, with the collection's objects invisible to camera rays
   (``visible_camera`` off: they still cast shadows and light the scene, and the
   costly part, the camera rays marching through smoke and sorting sprites, is gone);
2. the layer render at ``scale`` of each side: film transparent, only the
   collection seen, every other object a holdout (``is_holdout``), so occluders cut
   the layer's alpha exactly where the talk's shrunk depth buffer would;
3. :func:`~addon.core.reduced.composite` grows the layer and blends it over the
   main render's image; the depth-aware upsample uses the main render's depth.

Everything changed on the scene is put back afterwards. The layer's size is rounded
to whole pixels, so its aspect ratio can differ from the frame's by less than one
small pixel; the frame maps onto the buffer edge to edge.
"""

import contextlib
import os

from ..core import reduced
from .render import render_frame


class Spec:
    """What to render small: the collection's name and the settings of
    :data:`addon.core.reduced.SETTINGS` (checked)."""

    def __init__(self, collection, settings=None):
        if not collection or not isinstance(collection, str):
            raise ValueError("reduced: name the collection of translucent objects")
        self.collection = collection
        self.settings = reduced.SETTINGS.settings(settings)

    def extra_passes(self):
        """Passes the main render needs for the blend besides the image."""
        return ("depth",) if self.settings["upsample"] == "depth" else ()


def collection_objects(scene, name):
    """The objects of the collection ``name`` that the scene renders; ValueError
    naming the problem when it is missing, not in this scene, or empty."""
    import bpy

    col = bpy.data.collections.get(name)
    if col is None:
        known = ", ".join(sorted(c.name for c in bpy.data.collections)) or "none"
        raise ValueError(f"reduced: no collection {name!r} (collections: {known})")
    if col not in scene.collection.children_recursive:
        raise ValueError(f"reduced: collection {name!r} is not in scene {scene.name!r}")
    objects = [o for o in col.all_objects if not o.hide_render]
    if not objects:
        raise ValueError(f"reduced: collection {name!r} has no renderable objects")
    return objects


@contextlib.contextmanager
def _changed(pairs):
    """Set ``(owner, attribute, value)`` for the block, then restore each."""
    kept = [(owner, attr, getattr(owner, attr)) for owner, attr, _ in pairs]
    try:
        for owner, attr, value in pairs:
            setattr(owner, attr, value)
        yield
    finally:
        for owner, attr, value in reversed(kept):
            setattr(owner, attr, value)


def layer_size(scene, scale):
    """(width, height) of the small buffer for the scene's output size."""
    r = scene.render
    width = r.resolution_x * r.resolution_percentage / 100.0
    height = r.resolution_y * r.resolution_percentage / 100.0
    return max(1, round(width * scale)), max(1, round(height * scale))


def render_layer(scene, frame, objects, scale, folder, *, view_layer=None, times=None):
    """Render only ``objects`` at ``scale`` with everything else as holdout;
    returns ``(premultiplied RGBA array, seconds)``. ``times``: as for
    :func:`addon.passes.render.render_frame`."""
    import bpy

    view_layer = view_layer or bpy.context.view_layer
    keep = {o.name for o in objects}
    others = [o for o in scene.objects if o.name not in keep and hasattr(o, "is_holdout")]
    width, height = layer_size(scene, scale)
    r = scene.render
    changes = [(r, "resolution_x", width), (r, "resolution_y", height),
               (r, "resolution_percentage", 100), (r, "film_transparent", True)]
    changes += [(o, "is_holdout", True) for o in others]
    changes += [(o, "visible_camera", True) for o in objects]
    sub = os.path.join(folder, "reduced")
    os.makedirs(sub, exist_ok=True)
    with _changed(changes):
        passes, _, seconds = render_frame(scene, frame, ["image"], sub, view_layer=view_layer,
                                          times=times)
    return passes["image"], seconds


def render_frame_reduced(scene, frame, names, folder, *, spec, view_layer=None,
                         keep_compositor=False, times=None):
    """:func:`addon.passes.render.render_frame` with the collection of ``spec``
    rendered small and blended in: returns ``(passes, exr_path, seconds)`` where
    ``passes["image"]`` is the blended frame and seconds covers both renders; the
    figures put in ``times`` are the sums of both renders' too. ``keep_compositor``
    applies to the main render (the layer is the raw render of the collection)."""
    objects = collection_objects(scene, spec.collection)
    wanted = list(dict.fromkeys([*names, *spec.extra_passes()]))
    hidden = [(o, "visible_camera", False) for o in objects]
    main_times, layer_times = {}, {}
    with _changed(hidden):
        passes, exr, main_s = render_frame(scene, frame, wanted, folder, view_layer=view_layer,
                                           keep_compositor=keep_compositor, times=main_times)
    layer, layer_s = render_layer(scene, frame, objects, spec.settings["scale"], folder,
                                  view_layer=view_layer, times=layer_times)
    if times is not None:
        for key in set(main_times) | set(layer_times):
            got = [t.get(key) for t in (main_times, layer_times) if t.get(key) is not None]
            times[key] = sum(got) if got else None
    s = spec.settings
    passes = dict(passes)
    passes["image"] = reduced.composite(
        passes["image"], layer, blend=s["blend"], alpha_correction=s["alpha_correction"],
        upsample_method=s["upsample"], depth=passes.get("depth"),
        depth_tolerance=s["depth_tolerance"])
    passes = {k: v for k, v in passes.items() if k in names}
    return passes, exr, main_s + layer_s


# --------------------------------------------------------------------------- command line


def _flag(param):
    return "--reduced-" + param.name.replace("_", "-")


def add_arguments(parser):
    """``--reduced COLLECTION`` and one ``--reduced-<setting>`` per row of
    :data:`addon.core.reduced.SETTINGS` (booleans are switches)."""
    group = parser.add_argument_group("reduced-resolution translucent buffer")
    group.add_argument("--reduced", default="", metavar="COLLECTION",
                       help="render this collection's objects small and blend them in")
    for p in reduced.SETTINGS.params:
        if p.kind == "bool":
            group.add_argument(_flag(p), action="store_true", default=None, help=p.describe())
        else:
            group.add_argument(_flag(p), default=None, metavar=p.name.upper(),
                               help=p.describe() + f" (default {p.default})")


def spec_from_args(args):
    """The :class:`Spec` the command line asks for, or None; ValueError naming the
    bad option (a setting given without ``--reduced`` is one)."""
    given = {}
    for p in reduced.SETTINGS.params:
        value = getattr(args, _flag(p)[2:].replace("-", "_"), None)
        if value is None:
            continue
        try:
            given[p.name] = value if p.kind == "bool" else p.parse(value)
        except ValueError as exc:
            raise ValueError(f"--reduced-{exc}") from None
    if not args.reduced:
        if given:
            raise ValueError(f"{_flag(reduced.SETTINGS.param(next(iter(given))))}: "
                             "needs --reduced COLLECTION")
        return None
    try:
        return Spec(args.reduced, given)
    except ValueError as exc:
        raise ValueError(f"--{exc}") from None


def scene_spec(scene):
    """The :class:`Spec` stored in the scene's RTFX settings (``scene.rtfx_reduced``,
    set in the RTFX Effects panel), or None when it is off or RTFX is not registered.
    ValueError when it is on without a collection."""
    group = getattr(scene, "rtfx_reduced", None)
    if group is None or not group.enabled:
        return None
    if group.collection is None:
        raise ValueError("reduced: the scene's reduced buffer is on but names no collection")
    from .reduced_panel import settings

    return Spec(group.collection.name, settings(group))
