"""Colliders: how deep each object reaches below the water plane at every cell.

An object pushes the water by the change, between two frames, of the length of
each cell's vertical column that lies inside the object and below the plane: a
ball entering the water deepens its columns (the surface is pushed down, rings
follow), a boat moving sideways deepens the columns at its bow and frees those at
its stern (a wake), a fully submerged object sinking further changes nothing.

Transforms are taken from the objects' own keyframes (location, rotation, scale,
evaluated at any frame without changing the scene's frame), through static
parents; shapes are captured once per simulation cache (the evaluated mesh, or its
local bounding box), so every frame can be recomputed identically at any time.
Constraints, drivers and deforming animation are not followed.
"""

import numpy as np
from bpy_extras import anim_utils
from mathutils import Euler, Matrix, Quaternion, Vector
from mathutils.bvhtree import BVHTree

_CHANNELS = ("location", "rotation_euler", "rotation_quaternion", "rotation_axis_angle", "scale")


def _fcurves(obj):
    anim = obj.animation_data
    if anim is None or anim.action is None:
        return ()
    slot = getattr(anim, "action_slot", None)
    bag = anim_utils.action_get_channelbag_for_slot(anim.action, slot) if slot else None
    return bag.fcurves if bag is not None else ()


def matrix_at(obj, frame):
    """``obj``'s world matrix at scene ``frame`` from its keyframed transform
    channels (unkeyed channels keep their current values)."""
    values = {name: list(getattr(obj, name)) for name in _CHANNELS}
    for fc in _fcurves(obj):
        if fc.data_path in values and fc.array_index < len(values[fc.data_path]):
            values[fc.data_path][fc.array_index] = fc.evaluate(frame)
    mode = obj.rotation_mode
    if mode == "QUATERNION":
        rot = Quaternion(values["rotation_quaternion"]).normalized().to_matrix()
    elif mode == "AXIS_ANGLE":
        angle, *axis = values["rotation_axis_angle"]
        rot = Matrix.Rotation(angle, 3, Vector(axis)) if any(axis) else Matrix.Identity(3)
    else:
        rot = Euler(values["rotation_euler"], mode).to_matrix()
    local = Matrix.LocRotScale(Vector(values["location"]), rot, Vector(values["scale"]))
    if obj.parent is not None:
        return matrix_at(obj.parent, frame) @ obj.matrix_parent_inverse @ local
    return local


class Shape:
    """A collider's geometry in its own local space: bounds, plus a BVH tree for
    ``"MESH"`` (None when the object has no faces)."""

    def __init__(self, obj, depsgraph, kind):
        self.name = obj.name
        corners = np.array([tuple(c) for c in obj.bound_box], np.float64)
        self.lo, self.hi = corners.min(axis=0), corners.max(axis=0)
        self.tree = None
        if kind == "MESH" and depsgraph is not None:
            self.tree = _bvh(obj, depsgraph)


def _bvh(obj, depsgraph):
    evaluated = obj.evaluated_get(depsgraph)
    try:
        mesh = evaluated.to_mesh()
    except RuntimeError:
        return None
    try:
        if mesh is None or not len(mesh.polygons):
            return None
        verts = [v.co.copy() for v in mesh.vertices]
        polys = [tuple(p.vertices) for p in mesh.polygons]
        return BVHTree.FromPolygons(verts, polys)
    finally:
        evaluated.to_mesh_clear()


def shapes(collection, plane, depsgraph, kind):
    """Shapes of every object of ``collection`` (and its children) except the
    plane, sorted by name so the summation order never changes."""
    if collection is None:
        return []
    objs = sorted((o for o in collection.all_objects if o != plane), key=lambda o: o.name)
    return [Shape(o, depsgraph, kind) for o in objs if o.type != "EMPTY"]


class Grid:
    """Cell centres of the water grid in the plane's local space.

    The grid spans the plane mesh's local bounds in x and y (the same box that
    Generated texture coordinates map to [0, 1]); row index = +y, column = +x. The
    water surface is the local plane z = ``z0``, the middle of the bounds.
    """

    def __init__(self, lo, hi, rows, cols):
        self.lo, self.hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
        self.z0 = 0.5 * (self.lo[2] + self.hi[2]) if self.lo.size > 2 else 0.0
        self.rows, self.cols = rows, cols
        size = np.maximum(self.hi - self.lo, 1e-12)
        self.cell = (size[0] / cols, size[1] / rows)
        self.xs = self.lo[0] + (np.arange(cols) + 0.5) * self.cell[0]
        self.ys = self.lo[1] + (np.arange(rows) + 0.5) * self.cell[1]

    @property
    def texel(self):
        """Plane-local length of one height unit (heights are in texels)."""
        return 0.5 * (self.cell[0] + self.cell[1])


def _window(grid, shape, to_obj):
    """Row and column index ranges that the shape's box can cover (or None)."""
    to_plane = to_obj.inverted_safe()
    lo, hi = shape.lo, shape.hi
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    m = np.array(to_plane)
    pts = corners @ m[:3, :3].T + m[:3, 3]
    c0 = int(np.searchsorted(grid.xs, pts[:, 0].min(), "left"))
    c1 = int(np.searchsorted(grid.xs, pts[:, 0].max(), "right"))
    r0 = int(np.searchsorted(grid.ys, pts[:, 1].min(), "left"))
    r1 = int(np.searchsorted(grid.ys, pts[:, 1].max(), "right"))
    if c0 >= c1 or r0 >= r1:
        return None
    return r0, r1, c0, c1


def _box_spans(grid, shape, to_obj, window):
    """Entry and exit heights (plane-local z above the surface) of every window column through the
    shape's box (slab method, vectorised); NaN where the column misses it."""
    r0, r1, c0, c1 = window
    m = np.array(to_obj)
    a, t = m[:3, :3], m[:3, 3]
    xx, yy = np.meshgrid(grid.xs[c0:c1], grid.ys[r0:r1])
    origin = xx[..., None] * a[:, 0] + yy[..., None] * a[:, 1] + (grid.z0 * a[:, 2] + t)
    direction = a[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / direction
        t1 = (shape.lo - origin) * inv
        t2 = (shape.hi - origin) * inv
    lo_t, hi_t = np.minimum(t1, t2), np.maximum(t1, t2)
    # Axes the column runs parallel to: inside the slab for all t, or never.
    for i in range(3):
        if direction[i] == 0.0:
            inside = (origin[..., i] >= shape.lo[i]) & (origin[..., i] <= shape.hi[i])
            lo_t[..., i] = np.where(inside, -np.inf, np.inf)
            hi_t[..., i] = np.where(inside, np.inf, -np.inf)
    enter, leave = lo_t.max(axis=-1), hi_t.min(axis=-1)
    miss = enter > leave
    enter[miss] = np.nan
    leave[miss] = np.nan
    return enter, leave


def _mesh_spans(shape, to_obj, grid, window, enter, leave):
    """Refine box spans with ray casts against the mesh: lowest and highest hit
    along each column the box admits."""
    m = to_obj
    r0, _, c0, _ = window
    direction = m.to_3x3() @ Vector((0.0, 0.0, 1.0))
    scale = direction.length
    if scale == 0.0:
        return enter, leave
    unit = direction / scale
    rows, cols = np.nonzero(np.isfinite(enter))
    out_enter = np.full_like(enter, np.nan)
    out_leave = np.full_like(leave, np.nan)
    for r, c in zip(rows.tolist(), cols.tolist(), strict=True):
        low, high = enter[r, c], leave[r, c]
        pad = 1e-4 * max(high - low, 1e-6)
        base = m @ Vector((grid.xs[c0 + c], grid.ys[r0 + r], grid.z0))
        start = base + direction * (low - pad)
        length = (high - low + 2 * pad) * scale
        hit_up = shape.tree.ray_cast(start, unit, length)[0]
        if hit_up is None:
            continue
        end = base + direction * (high + pad)
        hit_down = shape.tree.ray_cast(end, -unit, length)[0]
        out_enter[r, c] = (hit_up - base).dot(unit) / scale
        out_leave[r, c] = (hit_down - base).dot(unit) / scale if hit_down else out_enter[r, c]
    return out_enter, out_leave


def submerged(grid, shapes_, plane_matrix, matrices):
    """Length (plane-local units) of each cell's column inside the colliders and
    below the plane, ``(rows, cols)`` float64, summed over colliders.

    matrices: world matrix of each shape at the frame, in the order of ``shapes_``.
    """
    depth = np.zeros((grid.rows, grid.cols), np.float64)
    for shape, world in zip(shapes_, matrices, strict=True):
        to_obj = world.inverted_safe() @ plane_matrix
        window = _window(grid, shape, to_obj)
        if window is None:
            continue
        enter, leave = _box_spans(grid, shape, to_obj, window)
        if shape.tree is not None:
            enter, leave = _mesh_spans(shape, to_obj, grid, window, enter, leave)
        below = np.clip(np.minimum(leave, 0.0) - enter, 0.0, None)
        below = np.nan_to_num(below, nan=0.0)
        r0, r1, c0, c1 = window
        depth[r0:r1, c0:c1] += below
    return depth
