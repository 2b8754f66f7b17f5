"""Water heightfield: the two-frame wave recurrence, drops, normals and normal mips
(the talk's slides "水面の表現", "水面シミュレーション", "法線マップの生成", "ミップマップ化").

The simulation is the megademo recurrence the talk runs in a pixel shader,
``h' = (2 - 4k) h + k (h_up + h_down + h_left + h_right) - h_prev``, then damped,
with ``k = (c dt / dx)^2`` refused above its stability limit 1/2. Arrays are
``(H, W)``, row 0 at the bottom, heights in texel units; edges ``"wrap"`` (tileable)
or ``"clamp"`` (a closed basin). The stability limit, the damping and its
dispersion relation, the normals and their mip levels: ``docs/effects/water.md``.
"""

import math

import numpy as np

from .image import CEILING, area_downsample, check_image, sanitize
from .params import Effect, Param
from .threads import run_bands, scratch

EDGES = ("wrap", "clamp")

#: Largest stable k = (c dt/dx)^2 of the two-frame recurrence on a square grid (the
#: 2-D CFL limit, ``docs/effects/water.md``). The one place the limit is stated:
#: :func:`check_k` refuses k above it, and the plane's Wave Speed slider stops at it.
K_LIMIT = 0.5

#: Heights smaller than this are set to 0 every :data:`FLUSH_EVERY` steps. The tails
#: of the discrete waves ahead of each front and a long-damped field shrink towards
#: float32's subnormal range (below 1.2e-38), where arithmetic is tens of times
#: slower; flushing far above it keeps every step at full speed and changes nothing
#: visible (heights are of order 1).
FLUSH_BELOW = 1e-20
FLUSH_EVERY = 8

#: Bytes of one band of rows in a step (:meth:`Water.step`). A step costs about
#: 27 us of call overhead per band besides its memory traffic; 2 MiB bands (the
#: band of h, of the neighbour sum and of h_prev still fit the L3 cache together)
#: measured faster than L2-sized ones at 1024^2 and 2048^2.
BAND_BYTES = 2 * 1024 * 1024

#: Bytes of height per band of :func:`normals` (a band's temporaries stay in cache).
NORMAL_BAND_BYTES = 256 * 1024


def _number(name, value, *, lo=None, hi=None, lo_open=False, allow_inf=False):
    """Validate a scalar option; return it as float."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    value = float(value)
    if math.isnan(value) or (math.isinf(value) and not allow_inf):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    low_bad = lo is not None and (value <= lo if lo_open else value < lo)
    if low_bad or (hi is not None and value > hi):
        left = "(" if lo_open else "["
        raise ValueError(f"{name}: must be in {left}{lo}, {hi}], got {value!r}")
    return value


def check_k(k, *, name="k"):
    """``k`` as a float when the recurrence is stable with it, ``0 < k <= K_LIMIT``;
    otherwise a ValueError naming ``name`` (the core's ``k``, the artist's Wave
    Speed k) and, above the limit, why."""
    k = _number(name, k)
    if k > K_LIMIT:
        raise ValueError(
            f"{name}: must be in (0, {K_LIMIT}], got {k!r}. k = (c dt/dx)^2 and the 2-D wave "
            "recurrence is stable only for k <= 1/2 (the CFL limit): above 1/2 it is "
            "unstable, its highest mode, the checkerboard, growing without bound; lower "
            "the wave speed or the time step"
        )
    if k <= 0:
        raise ValueError(f"{name}: must be in (0, {K_LIMIT}], got {k!r}")
    return k


def _check_edge(edge):
    if edge not in EDGES:
        raise ValueError(f"edge: must be one of {EDGES}, got {edge!r}")
    return edge


# -- settings of a water plane ---------------------------------------------------------

#: The plane's Borders choices and the core edge each one simulates.
BORDERS = {"WRAP": "wrap", "CLOSED": "clamp"}
#: Blender's frame range (MINAFRAME to MAXAFRAME), the range of a start frame.
FRAMES = (-1048574, 1048574)

_WAVES = (
    Param("resolution", "int", 256, 8, 4096, "cells", label="Grid Resolution", soft_max=2048,
          doc="Simulation cells along the plane's longer side (the images are this size)"),
    # Up to 1 can be typed, so that a k above the limit is refused with the reason
    # (check_k) rather than clamped without a word.
    Param("wave_speed", "float", 0.25, 0.0, 1.0, "squared grid cells per frame",
          label="Wave Speed k", soft_max=K_LIMIT,
          doc="Wave speed k = (c*dt/dx)^2 (0.25: a ring grows by half a cell per frame); "
              "the recurrence is stable only for k <= 1/2, so values over 0.5 are refused"),
    Param("half_life", "float", 30.0, 0.5, 1.0e6, "frames", label="Damping Half-Life",
          soft_max=1000.0,
          doc="Frames after which a wave's height has halved (larger: calmer water keeps "
              "rippling longer)"),
    Param("edge", "enum", "WRAP", choices=tuple(BORDERS), label="Borders",
          doc="Wrap: waves leaving one side enter the opposite side, so the field tiles "
              "seamlessly; Closed: waves reflect off the borders, like the walls of a pool"),
    Param("start_frame", "int", 1, *FRAMES,
          doc="Frame at which the surface is flat and the simulation starts"),
)
_RAIN = (
    Param("rain_rate", "float", 0.0, 0.0, 1.0e4, "drops per frame", soft_max=50.0,
          doc="Mean number of rain drops per frame on the whole plane"),
    Param("drop_size", "float", 0.01, 0.0005, 0.5, "fraction of the plane's longer side",
          doc="Radius of a rain drop"),
    Param("drop_amount", "float", 0.5, 0.0, 1000.0, "fraction of the drop's radius",
          label="Drop Strength", soft_max=5.0,
          doc="Depth a rain drop pushes the surface down at its centre (relative to its "
              "radius, so drops look the same at any grid resolution)"),
    Param("seed", "int", 0, 0, 2**31 - 1, doc="Random seed of the rain"),
)
_COLLIDERS = (
    Param("collider_shape", "enum", "MESH", choices=("MESH", "BOUNDS"),
          doc="Mesh: each collider's mesh, ray cast through every covered cell; Bounds: "
              "its oriented bounding box (fast)"),
    Param("collider_strength", "float", 1.0, 0.0, 1000.0, label="Push Strength",
          soft_max=20.0,
          doc="Height change per unit of change in the collider's depth below the plane "
              "at a cell"),
)
_OUTPUT = (
    Param("normal_strength", "float", 1.0, 0.0, 1000.0, soft_max=20.0,
          doc="Scale of the height slopes when turning heights into normals"),
    Param("cache_interval", "int", 10, 1, 1000, "frames",
          doc="Keep the full state every this many frames; other frames are replayed "
              "from the nearest kept one"),
)

#: A water plane's settings (stored on the object as ``rtfx_water``, in this order).
SETTINGS = Effect(
    name="water",
    label="Water",
    doc="Water heightfield on a plane: waves, rain and colliders, written as height "
        "and normal images",
    params=_WAVES + _RAIN + _COLLIDERS + _OUTPUT,
)
#: The rows in the groups the water panel shows them in (heading, rows).
SECTIONS = (("", _WAVES), ("Rain", _RAIN), ("Colliders", _COLLIDERS), ("", _OUTPUT))
#: Settings read when the field becomes images, not by the simulation: changing
#: them keeps the simulated frames.
IMAGE_SETTINGS = ("normal_strength",)


def damping_factor(half_life):
    """The factor d applied to the new height each step for an amplitude half-life
    of ``half_life`` steps: ``4 ** (-1 / half_life)`` (1 for ``math.inf``)."""
    half_life = _number("half_life", half_life, lo=0.0, lo_open=True, allow_inf=True)
    return 1.0 if math.isinf(half_life) else 0.25 ** (1.0 / half_life)


def dispersion(k, half_life, kx, ky):
    """Analytic dispersion relation of the damped discrete scheme.

    k: (0, 0.5]. half_life: steps, > 0 or ``math.inf``. kx, ky: wave numbers in
    radians per texel (scalars or broadcastable arrays; a mode ``cos(kx x + ky y)``).
    Returns ``(omega, decay)`` as float64 arrays: the angular frequency in radians
    per step in [0, pi], and the amplitude factor per step (``sqrt(d)``, i.e.
    ``0.5 ** (1 / half_life)``, for every mode; 1 without damping).

    Derivation: the mode's amplitude obeys ``z^2 - d a z + d = 0`` with
    ``a = 2 - k (4 sin^2(kx/2) + 4 sin^2(ky/2))``; omega is the argument of the root
    and decay its modulus (the larger one when the roots are real).
    """
    k = check_k(k)
    d = damping_factor(half_life)
    kx = np.asarray(kx, dtype=np.float64)
    ky = np.asarray(ky, dtype=np.float64)
    if not (np.all(np.isfinite(kx)) and np.all(np.isfinite(ky))):
        raise ValueError("kx, ky: wave numbers must be finite")
    a = 2.0 - k * (4.0 * np.sin(kx / 2) ** 2 + 4.0 * np.sin(ky / 2) ** 2)
    disc = (d * a) ** 2 - 4.0 * d
    root = (d * a + np.sqrt(disc.astype(np.complex128))) / 2.0
    other = (d * a - np.sqrt(disc.astype(np.complex128))) / 2.0
    big = np.where(np.abs(root) >= np.abs(other), root, other)
    return np.abs(np.angle(big)), np.abs(big)


def _neighbour_sum_reference(h, edge, scale):
    """``scale*h + left + right + up + down`` with np.roll / edge repeats, summed in
    the same order as the fast path (so the two agree bit for bit)."""
    if edge == "wrap":
        left, right = np.roll(h, 1, axis=1), np.roll(h, -1, axis=1)
        up, down = np.roll(h, 1, axis=0), np.roll(h, -1, axis=0)
    else:
        p = np.pad(h, 1, mode="edge")
        left, right = p[1:-1, :-2], p[1:-1, 2:]
        up, down = p[:-2, 1:-1], p[2:, 1:-1]
    return (((h * scale + left) + right) + up) + down


def _flush(arr, t, keep):
    """Set heights smaller than :data:`FLUSH_BELOW` in magnitude to 0, in place (``t``
    and ``keep``: float32 and bool temporaries of ``arr``'s shape)."""
    np.abs(arr, out=t)
    np.greater_equal(t, np.float32(FLUSH_BELOW), out=keep)
    np.multiply(arr, keep, out=arr)


class Water:
    """A damped 2-D wave heightfield (the scheme: ``docs/effects/water.md``).

    height, width: grid size in texels, whole numbers >= 1.
    k: ``(c dt/dx)^2`` in (0, 0.5]; above 0.5 the scheme is unstable (ValueError).
    half_life: steps for a wave's amplitude to halve, > 0, or ``math.inf`` for none.
    edge: ``"wrap"`` (tileable) or ``"clamp"`` (closed basin).
    seed: seed of :attr:`rng`, the generator :meth:`rain` draws from.

    Attributes: ``h`` and ``h_prev`` (current and previous heights, ``(H, W)``
    float32), ``frame`` (steps taken), ``rng`` (``np.random.Generator``). ``h`` and
    ``h_prev`` are the simulation's own buffers, which trade places every step
    (no copying): edit them in place or assign to them (which copies in), and
    copy them to keep a frame.
    """

    def __init__(self, height, width, *, k=0.25, half_life=30.0, edge="wrap", seed=0):
        for label, value in (("height", height), ("width", width)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{label}: must be a whole number >= 1, got {value!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed: must be a whole number >= 0, got {seed!r}")
        self.k = check_k(k)
        self.half_life = _number("half_life", half_life, lo=0.0, lo_open=True, allow_inf=True)
        self.edge = _check_edge(edge)
        self.seed = int(seed)
        self.damping = damping_factor(self.half_life)
        shape = (int(height), int(width))
        self._h = np.zeros(shape, np.float32)
        self._p = np.zeros(shape, np.float32)
        self._t = np.empty(shape, np.float32)
        self._keep = np.empty(shape, np.bool_)
        self.frame = 0
        self.rng = np.random.default_rng(self.seed)

    @property
    def shape(self):
        return self._h.shape

    @property
    def h(self):
        return self._h

    @h.setter
    def h(self, value):
        self._h[...] = self._field("h", value)

    @property
    def h_prev(self):
        return self._p

    @h_prev.setter
    def h_prev(self, value):
        self._p[...] = self._field("h_prev", value)

    def _field(self, name, value):
        arr = check_image(value, name, allow_2d=True)
        if arr.shape != self.shape:
            raise ValueError(f"{name}: expected shape {self.shape}, got {arr.shape}")
        return sanitize(arr)

    # -- simulation ---------------------------------------------------------------

    def step(self, n=1):
        """Advance ``n`` steps (whole number >= 0). In place; returns self."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"n: must be a whole number >= 0, got {n!r}")
        height, width = self.shape
        fast = height >= 3 and width >= 3
        for _ in range(int(n)):
            flush = (self.frame + 1) % FLUSH_EVERY == 0
            if fast:
                self._step_banded(flush)
            else:
                self._t[...] = _neighbour_sum_reference(self._h, self.edge, self._scale())
                self._finish()
                if flush:
                    _flush(self._h, self._t, self._keep)
                    _flush(self._p, self._t, self._keep)
        return self

    def _scale(self):
        return np.float32((2.0 - 4.0 * self.k) / self.k)

    def _step_banded(self, flush=False):
        # One step in bands of rows small enough to stay in the CPU cache: the grid
        # no longer fits there from about 512x512 on, and a step streams h and h_prev
        # through memory once instead of once per operation. Per band,
        # t = (c/k) h + left + right + up + down on flat contiguous views (the fast
        # numpy loops), the edge columns (which the flat shifts get wrong) recomputed
        # with the same summation order, then h' = d (k t - h_prev) over h_prev. The
        # result is bit-identical to the reference, and a wrapped field is exactly
        # translation invariant. With ``flush`` (every FLUSH_EVERY steps) each band
        # flushes its new heights and the rows of the old ones that no other band
        # reads; the two rows at each band's ends are flushed once every band is done.
        # Bands write only their own rows and read only h: they run on the thread pool,
        # each thread with its own temporaries, and give the same result for any count.
        h2, p2 = self._h, self._p
        height, width = h2.shape
        scale = self._scale()
        wrap = self.edge == "wrap"
        d = self.damping
        dk, d32 = np.float32(d * self.k), np.float32(d)
        rows = max(1, BAND_BYTES // (4 * width))

        def work(r0):
            r1 = min(height, r0 + rows)
            n = r1 - r0
            hb, tb = h2[r0:r1], scratch("water sum", (n, width))
            h, t = hb.reshape(-1), tb.reshape(-1)
            np.multiply(h, scale, out=t)
            np.add(t[1:-1], h[:-2], out=t[1:-1])
            np.add(t[1:-1], h[2:], out=t[1:-1])
            left_of_first = hb[:, -1] if wrap else hb[:, 0]
            right_of_last = hb[:, 0] if wrap else hb[:, -1]
            tb[:, 0] = (hb[:, 0] * scale + left_of_first) + hb[:, 1]
            tb[:, -1] = (hb[:, -1] * scale + hb[:, -2]) + right_of_last
            first, last = r0 == 0, r1 == height
            np.add(tb[first:], h2[r0 - 1 + first : r1 - 1], out=tb[first:])
            if first:
                tb[0] += h2[-1] if wrap else h2[0]
            np.add(tb[: n - last], h2[r0 + 1 : r1 + 1 - last], out=tb[: n - last])
            if last:
                tb[-1] += h2[0] if wrap else h2[-1]
            pb = p2[r0:r1]
            np.multiply(tb, dk, out=tb)
            if d != 1.0:
                np.multiply(pb, d32, out=pb)
            np.subtract(tb, pb, out=pb)
            if flush:
                keep = scratch("water keep", (n, width), np.bool_)
                _flush(pb, tb, keep)
                _flush(hb[1:-1], tb[1:-1], keep[1:-1])

        starts = range(0, height, rows)
        run_bands(work, starts)
        if flush:
            ends = sorted({r for r0 in starts for r in (r0, min(height, r0 + rows) - 1)})
            edge_rows = h2[ends]
            _flush(edge_rows, self._t[: len(ends)], self._keep[: len(ends)])
            h2[ends] = edge_rows
        self._h, self._p = self._p, self._h
        self.frame += 1

    def _finish(self):
        # h' = d (k t - h_prev), written over h_prev's buffer, then the buffers swap.
        d = self.damping
        t, p = self._t.reshape(-1), self._p.reshape(-1)
        np.multiply(t, np.float32(d * self.k), out=t)
        if d != 1.0:
            np.multiply(p, np.float32(d), out=p)
        np.subtract(t, p, out=p)
        self._h, self._p = self._p, self._h
        self.frame += 1

    def energy(self):
        """The scheme's discrete energy (float, computed in float64).

        ``E = |h|^2 + d |h_prev|^2 - 2 d <h, h_prev> + d k sum_edges (h_i - h_j)(p_i - p_j)``
        over neighbour pairs (i, j) of the grid (wrapping pairs included for
        ``"wrap"``), p = h_prev. Without damping (d = 1) it is the conserved energy of
        the leapfrog scheme, kinetic ``|h - h_prev|^2`` plus potential
        ``k <A h, h_prev>`` (A = minus the discrete Laplacian). With damping it is the
        quadratic form that one step multiplies by exactly d: it never grows
        between disturbances. Positive definite for k < 1/2 (semi-definite at
        k = 1/2 without damping, where the checkerboard mode has zero energy).
        """
        h = self._h.astype(np.float64)
        p = self._p.astype(np.float64)
        d = self.damping
        pairs = np.vdot(h[1:] - h[:-1], p[1:] - p[:-1])
        pairs += np.vdot(h[:, 1:] - h[:, :-1], p[:, 1:] - p[:, :-1])
        if self.edge == "wrap":  # the pairs across the seams
            pairs += np.vdot(h[0] - h[-1], p[0] - p[-1])
            pairs += np.vdot(h[:, 0] - h[:, -1], p[:, 0] - p[:, -1])
        cross = np.vdot(h, p)
        return float(np.vdot(h, h) + d * np.vdot(p, p) - 2 * d * cross + d * self.k * pairs)

    # -- disturbances ---------------------------------------------------------------

    def add_drop(self, y, x, *, radius, amount):
        """Add a smooth raised-cosine bump ``amount * (1 + cos(pi r / radius)) / 2``
        for ``r < radius`` centred at texel position (y, x) (row, column; texel
        centres at whole numbers; the bump wraps around the edges for ``"wrap"``).

        radius: texels, (0, 65504]. amount: height units, |amount| <= 65504.
        Adding to ``h`` only gives the water an initial velocity (an impulse).
        """
        y = _number("y", y)
        x = _number("x", x)
        radius = _number("radius", radius, lo=0.0, lo_open=True, hi=CEILING)
        amount = _number("amount", amount, lo=-CEILING, hi=CEILING)
        rows, dy = self._axis_offsets(y, radius, 0)
        cols, dx = self._axis_offsets(x, radius, 1)
        if rows.size == 0 or cols.size == 0:
            return self
        r = np.sqrt(dy[:, None] ** 2 + dx[None, :] ** 2)
        bump = np.where(r < radius, 0.5 + 0.5 * np.cos(np.pi * np.minimum(r / radius, 1.0)), 0.0)
        self._h[np.ix_(rows, cols)] += (amount * bump).astype(np.float32)
        return self

    def _axis_offsets(self, centre, radius, axis):
        """Texel indices within ``radius`` of ``centre`` on one axis and their signed
        distances (nearest periodic image for ``"wrap"``)."""
        n = self.shape[axis]
        idx = np.arange(n)
        dist = idx - centre
        if self.edge == "wrap":
            dist = (dist + n / 2.0) % n - n / 2.0
        keep = np.abs(dist) < radius
        return idx[keep], dist[keep]

    def rain(self, rate, *, size, amount):
        """Add one step's worth of rain: a Poisson number of drops (mean ``rate``,
        [0, 1e4]) at uniform random positions, each :meth:`add_drop` with
        ``radius=size`` (texels) and ``amount``. Deterministic for a given seed and
        call sequence (draws from :attr:`rng`)."""
        rate = _number("rate", rate, lo=0.0, hi=1e4)
        size = _number("size", size, lo=0.0, lo_open=True, hi=CEILING)
        amount = _number("amount", amount, lo=-CEILING, hi=CEILING)
        count = int(self.rng.poisson(rate))
        if count:
            ys = self.rng.uniform(0, self.shape[0], count)
            xs = self.rng.uniform(0, self.shape[1], count)
            for y, x in zip(ys, xs, strict=True):
                self.add_drop(y, x, radius=size, amount=amount)
        return self

    def add_height(self, delta):
        """Add an ``(H, W)`` array to ``h`` (an object's footprint pushing the
        water; NaN becomes 0, +-Inf and huge values are clamped to +-65504)."""
        self._h += self._field("delta", delta)
        return self

    # -- state --------------------------------------------------------------------

    def copy(self):
        """An independent copy (same heights, frame and random state)."""
        return Water.from_state(self.state())

    def state(self):
        """Everything needed to resume: arrays are copies, ``rng`` is the bit
        generator's state dict."""
        return {
            "h": self._h.copy(),
            "h_prev": self._p.copy(),
            "frame": self.frame,
            "k": self.k,
            "half_life": self.half_life,
            "edge": self.edge,
            "seed": self.seed,
            "rng": self.rng.bit_generator.state,
        }

    @classmethod
    def from_state(cls, state):
        """Rebuild a :class:`Water` from :meth:`state` (validated; scalars may also
        be 0-d arrays, as an ``.npz`` file gives them back)."""
        try:
            state = {
                key: value.item() if isinstance(value, np.ndarray) and value.ndim == 0 else value
                for key, value in state.items()
            }
            h = np.asarray(state["h"])
            water = cls(
                *h.shape,
                k=state["k"],
                half_life=state["half_life"],
                edge=state["edge"],
                seed=int(state["seed"]),
            )
            water.h = h
            water.h_prev = state["h_prev"]
            frame = state["frame"]
            water.rng.bit_generator.state = state["rng"]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"state: not a Water state ({exc})") from None
        if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)) or frame < 0:
            raise ValueError(f"state: frame must be a whole number >= 0, got {frame!r}")
        water.frame = int(frame)
        return water


# -- normal maps ----------------------------------------------------------------------


def _central(h, axis, edge):
    """``h[i+1] - h[i-1]`` along ``axis`` of a 2-D array (wrapped or edge-repeated),
    by slicing in place (no transposed views: they would walk memory by columns)."""
    n = h.shape[axis]

    def part(index):
        return (slice(None), index) if axis == 1 else (index, slice(None))

    out = np.empty(h.shape, np.float32)
    if n < 3:
        i = np.arange(n)
        hi = (i + 1) % n if edge == "wrap" else np.minimum(i + 1, n - 1)
        lo = (i - 1) % n if edge == "wrap" else np.maximum(i - 1, 0)
        out[...] = np.take(h, hi, axis=axis) - np.take(h, lo, axis=axis)
        return out
    np.subtract(h[part(slice(2, None))], h[part(slice(None, -2))], out=out[part(slice(1, -1))])
    wrap = edge == "wrap"
    np.subtract(h[part(1)], h[part(-1 if wrap else 0)], out=out[part(0)])
    np.subtract(h[part(0 if wrap else -1)], h[part(-2)], out=out[part(-1)])
    return out


def normals(h, *, strength=1.0, edge="wrap"):
    """Unit normals ``(H, W, 3)`` float32 of heightfield ``h`` ``(H, W)``.

    Central differences (talk: heights of the up/down/left/right neighbours):
    ``n = normalise(-strength dh/dx, -strength dh/dy, 1)`` with
    ``dh/dx = (h[y, x+1] - h[y, x-1]) / 2`` (texel units, +y = row index). It is a
    tangent-space (OpenGL-style, +y up) normal map for Blender's Normal Map node.

    strength: slope multiplier, [0, 1e6]. edge: ``"wrap"`` or ``"clamp"`` (one-sided
    neighbours at the border repeat the edge texel). NaN heights count as 0.
    """
    strength = _number("strength", strength, lo=0.0, hi=1e6)
    edge = _check_edge(edge)
    arr = np.asarray(h)
    if arr.ndim != 2:
        raise ValueError(f"h: expected a heightfield of shape (H, W), got {arr.shape}")
    arr = check_image(arr, "h", allow_2d=True)
    out = np.empty(arr.shape + (3,), np.float32)
    if arr.size == 0:
        return out
    if not (arr.min() >= -CEILING and arr.max() <= CEILING):  # NaN fails both
        arr = sanitize(arr)
    half = np.float32(-0.5 * strength)
    height = arr.shape[0]
    # Band by band of rows, so that the band's temporaries stay in cache: the
    # vertical differences read the rows either side of it (wrapped or repeated).
    rows = max(1, NORMAL_BAND_BYTES // (4 * arr.shape[1]))

    def work(r0):
        r1 = min(height, r0 + rows)
        gx = _central(arr[r0:r1], 1, edge)
        gx *= half
        if r0 >= 1 and r1 < height:  # inner band: its neighbour rows are plain slices
            gy = np.subtract(arr[r0 + 1:r1 + 1], arr[r0 - 1:r1 - 1])
        else:
            i = np.arange(r0, r1)
            hi = (i + 1) % height if edge == "wrap" else np.minimum(i + 1, height - 1)
            lo = (i - 1) % height if edge == "wrap" else np.maximum(i - 1, 0)
            gy = np.take(arr, hi, axis=0)
            gy -= np.take(arr, lo, axis=0)
        gy *= half
        inv = gx * gx
        inv += gy * gy
        inv += np.float32(1.0)
        np.sqrt(inv, out=inv)
        np.divide(np.float32(1.0), inv, out=inv)
        band = out[r0:r1]
        np.multiply(gx, inv, out=band[..., 0])
        np.multiply(gy, inv, out=band[..., 1])
        band[..., 2] = inv

    run_bands(work, range(0, height, rows))
    return out


def _normalise(n):
    """Unit vectors along ``n`` ``(..., 3)``; (0, 0, 1) where ``n`` is (nearly) zero."""
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    length2 = x * x
    length2 += y * y
    length2 += z * z
    flat = length2 <= np.float32(1e-24)
    length2[flat] = 1.0
    np.sqrt(length2, out=length2)
    out = n / length2[..., None]
    out[flat] = (0.0, 0.0, 1.0)
    return out.astype(np.float32, copy=False)


def normal_mips(normals):
    """The mip chain of a normal map: a list of ``(h_i, w_i, 3)`` float32 arrays,
    level 0 the input (renormalised), each next level the exact area average of
    the one before at half size (``max(1, n // 2)`` per axis, odd sizes averaged
    exactly) and then renormalised to unit length, down to 1x1.

    The talk: a box-filtered normal map is no longer unit length (the average of
    tilted normals is shorter), so every level must be renormalised. A level whose
    normals cancel out exactly becomes (0, 0, 1).
    """
    arr = check_image(normals, "normals", channels=(3,))
    if arr.size == 0:
        return [arr.copy()]
    level = _normalise(sanitize(arr, ceiling=1e6))
    levels = [level]
    while level.shape[0] > 1 or level.shape[1] > 1:
        h, w = max(1, level.shape[0] // 2), max(1, level.shape[1] // 2)
        level = _normalise(area_downsample(level, h, w))
        levels.append(level)
    return levels


def encode_normals(n):
    """Unit normals ``(H, W, 3)`` to normal-map colours in [0, 1]: ``n * 0.5 + 0.5``
    (clipped; NaN becomes 0.5, a zero component). Store them as non-colour data."""
    arr = sanitize(check_image(n, "n", channels=(3,)), ceiling=1.0)
    return (arr * np.float32(0.5) + np.float32(0.5)).astype(np.float32)
