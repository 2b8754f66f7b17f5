"""Per-frame water simulation driven by the frame-change handler.

Each water plane has a cache: the full simulation state kept every
``cache_interval`` frames plus the state of the last frame shown. The field at a
frame is always the result of stepping from the flat start frame, through the
same sequence of rain draws and collider pushes, so it does not depend on how the
frame was reached: playing, jumping ahead (the missing frames are simulated) or
scrubbing back (replayed from the nearest kept state) give the bitwise same
heights. Any setting change drops the cache.

Memory stays flat whatever the frame: besides the flat start, at most
:func:`keyframe_limit` states are kept (:data:`KEYFRAMES`, fewer for large grids so
that they fit in :data:`KEYFRAME_BYTES`); storing one more drops the one stored
longest ago. Reaching frame F therefore costs F - start steps from a fresh start
(a render of frame 20000 in a new process simulates all 20000 frames; bake the
water for farm renders of late frames), and going back to a frame older than
every kept state replays from the flat start.
"""

import bpy
import numpy as np
from bpy.app.handlers import persistent

from ..core import water as core
from ..scene.rows import read_group
from . import colliders, image

#: object name -> _Cache
_CACHES = {}
#: object name -> last error message (shown in the panel, empty when fine)
_STATUS = {}

#: Most kept states per plane (besides the flat start).
KEYFRAMES = 32
#: Most bytes of kept states per plane; large grids keep fewer (at least 2).
KEYFRAME_BYTES = 256 << 20


def keyframe_limit(rows, cols):
    """How many states a ``rows`` x ``cols`` simulation keeps (two float32 grids each)."""
    return max(2, min(KEYFRAMES, KEYFRAME_BYTES // (rows * cols * 8)))


def grid_shape(obj, resolution):
    """(rows, cols) of the grid on ``obj``: ``resolution`` cells along the plane's
    longer side, cells square in the world (the object's scale included), so that
    waves run at the same speed in every direction."""
    lo, hi = plane_bounds(obj)
    scale = obj.matrix_world.to_scale()
    sx = max((hi[0] - lo[0]) * abs(scale[0]), 1e-12)
    sy = max((hi[1] - lo[1]) * abs(scale[1]), 1e-12)
    if sx >= sy:
        return max(1, round(resolution * sy / sx)), resolution
    return resolution, max(1, round(resolution * sx / sy))


def plane_bounds(obj):
    corners = np.array([tuple(c) for c in obj.bound_box], np.float64)
    return corners.min(axis=0), corners.max(axis=0)


def settings(obj):
    """The plane's water settings, the rows of :data:`core.SETTINGS`, as checked
    plain values."""
    return read_group(obj.rtfx_water, core.SETTINGS.params)


def _signature(obj, s):
    """Everything the simulated frames depend on: the settings rows (all but those
    only the images read, as stored), the colliders and the plane's extent."""
    members = ()
    if s.collider_collection is not None:
        members = tuple(sorted(o.name for o in s.collider_collection.all_objects))
    lo, hi = plane_bounds(obj)
    return (
        tuple(getattr(s, p.name) for p in core.SETTINGS.params
              if p.name not in core.IMAGE_SETTINGS),
        s.collider_collection.name if s.collider_collection else "", members,
        tuple(lo[:2]), tuple(hi[:2]),
    )


class _Cache:
    def __init__(self, obj, values, signature, depsgraph):
        s = obj.rtfx_water
        rows, cols = grid_shape(obj, values["resolution"])
        self.signature = signature
        radius = values["drop_size"] * max(rows, cols)  # texels
        self.settings = dict(
            rain_rate=values["rain_rate"], drop_radius=radius,
            drop_amount=-values["drop_amount"] * radius, strength=values["collider_strength"],
            start=values["start_frame"], interval=values["cache_interval"],
        )
        self.water = core.Water(rows, cols, k=values["wave_speed"], half_life=values["half_life"],
                                edge=core.BORDERS[values["edge"]], seed=values["seed"])
        lo, hi = plane_bounds(obj)
        self.grid = colliders.Grid(lo, hi, rows, cols)
        self.shapes = colliders.shapes(s.collider_collection, obj, depsgraph,
                                       values["collider_shape"])
        self.plane_name = obj.name
        #: objects whose edits (transform, geometry) change this simulation
        self.watched = {obj.name, *(sh.name for sh in self.shapes)}
        self.depth = self._depth(values["start_frame"])
        # Kept states only: the collider depths are recomputed from the keyframes
        # on replay (the same computation, so the same numbers). In the order they
        # were stored, so that the first non-start one is the one to drop.
        self.keyframes = {0: self.water.state()}
        self.limit = keyframe_limit(rows, cols)

    def _depth(self, frame):
        if not self.shapes:
            return None
        objs = bpy.data.objects
        plane_m = colliders.matrix_at(objs[self.plane_name], frame)
        mats = [colliders.matrix_at(objs[sh.name], frame) for sh in self.shapes if sh.name in objs]
        live = [sh for sh in self.shapes if sh.name in objs]
        return colliders.submerged(self.grid, live, plane_m, mats)

    def _advance(self):
        """One frame: step the waves, then this frame's rain and collider pushes."""
        w, st = self.water, self.settings
        w.step(1)
        if st["rain_rate"] > 0:
            w.rain(st["rain_rate"], size=st["drop_radius"], amount=st["drop_amount"])
        if self.depth is not None:
            depth = self._depth(st["start"] + w.frame)
            push = (self.depth - depth) * (st["strength"] / self.grid.texel)
            w.add_height(push.astype(np.float32))
            self.depth = depth
        if w.frame % st["interval"] == 0:
            self.keyframes.pop(w.frame, None)  # stored again: now the newest
            self.keyframes[w.frame] = w.state()
            while len(self.keyframes) > self.limit + 1:
                del self.keyframes[next(f for f in self.keyframes if f)]

    def field(self, frame, *, cancel=None):
        """The Water at scene ``frame`` (frames before the start are flat)."""
        target = max(0, int(frame) - self.settings["start"])
        if target != self.water.frame:
            base = max(f for f in self.keyframes if f <= target)
            if not base <= self.water.frame <= target:
                # Behind us, or a kept state is closer: replay from the kept state.
                self.water = core.Water.from_state(self.keyframes[base])
                self.depth = self._depth(self.settings["start"] + base)
            while self.water.frame < target:
                if cancel is not None and cancel():
                    return None
                self._advance()
        return self.water


def invalidate(obj):
    _CACHES.pop(obj.name, None)
    _STATUS.pop(obj.name, None)


def clear():
    _CACHES.clear()
    _STATUS.clear()


def status(obj):
    return _STATUS.get(obj.name, "")


def cache(obj, depsgraph=None):
    """The object's simulation cache, rebuilt when its settings changed.
    Raises ValueError with a readable message for settings the core refuses."""
    signature = _signature(obj, obj.rtfx_water)
    current = _CACHES.get(obj.name)
    if current is not None and current.signature == signature:
        return current  # built with these settings, so they passed the checks below
    values = settings(obj)
    core.check_k(values["wave_speed"], name=core.SETTINGS.param("wave_speed").label)
    if depsgraph is None:
        depsgraph = bpy.context.evaluated_depsgraph_get()
    current = _Cache(obj, values, signature, depsgraph)
    _CACHES[obj.name] = current
    return current


def simulate(obj, frame, depsgraph=None):
    """The water field of ``obj`` at ``frame`` (a core Water; do not modify it)."""
    return cache(obj, depsgraph).field(frame)


def update_object(obj, frame, depsgraph=None):
    """Simulate ``obj`` to ``frame`` and write its height and normal images.
    Returns True on success; on refused settings records the message and
    leaves the images as they were."""
    s = obj.rtfx_water
    try:
        w = simulate(obj, frame, depsgraph)
    except ValueError as exc:
        _STATUS[obj.name] = str(exc)
        _CACHES.pop(obj.name, None)
        return False
    _STATUS.pop(obj.name, None)
    image.write_field(s, w.h, core.normals(w.h, strength=s.normal_strength, edge=w.edge))
    return True


def water_objects(scene):
    return [o for o in scene.objects if o.type == "MESH" and o.rtfx_water.enabled]


def update_scene(scene, depsgraph=None):
    for obj in water_objects(scene):
        if not obj.rtfx_water.baked:
            update_object(obj, scene.frame_current, depsgraph)


@persistent
def _on_frame_change(scene, depsgraph=None):
    update_scene(scene, depsgraph)


def edited(depsgraph):
    """Drop the caches that an edit in ``depsgraph`` makes stale: a moved or
    reshaped plane or collider, or changed keyframes while colliders exist.
    Frame changes do not come through here, so playback keeps the caches."""
    if not _CACHES:
        return
    objects, keys = set(), False
    for update in depsgraph.updates:
        block = getattr(update.id, "original", update.id)
        if isinstance(block, bpy.types.Action):
            keys = True
        elif isinstance(block, bpy.types.Object) and (
            update.is_updated_transform or update.is_updated_geometry
        ):
            objects.add(block.name)
    for name, entry in list(_CACHES.items()):
        if entry.watched & objects or (keys and entry.shapes):
            del _CACHES[name]


@persistent
def _on_depsgraph_update(_scene, depsgraph):
    edited(depsgraph)


@persistent
def _on_load(_filepath=None, *_args):
    clear()
    for scene in bpy.data.scenes:
        update_scene(scene)


_HANDLERS = (
    (bpy.app.handlers.frame_change_pre, _on_frame_change),
    (bpy.app.handlers.load_post, _on_load),
    (bpy.app.handlers.depsgraph_update_post, _on_depsgraph_update),
)


def register():
    for handlers, fn in _HANDLERS:
        if fn not in handlers:
            handlers.append(fn)


def unregister():
    for handlers, fn in _HANDLERS:
        while fn in handlers:
            handlers.remove(fn)
    clear()
