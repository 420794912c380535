"""Runout along a path (AvaFrame's AIMEC convention), travel angle, and a steepest-descent path.

Plain numpy on map grids: a field ``a[j, i]`` has ``j`` along y (axis 0, increasing northwards) and ``i`` along x
(axis 1); ``x`` (nx,) and ``y`` (ny,) are the cell centres in map metres, evenly spaced and increasing.

Path coordinates
----------------
A :class:`Path` is a polyline of map vertices ``P_0 .. P_{n-1}`` with the horizontal arc length
``s_k = sum_{m<k} |P_{m+1} - P_m|`` from its first vertex.  A point ``p`` is projected onto its nearest point on the
polyline: on segment ``k`` (``a = P_k``, ``b = P_{k+1}``, ``L = |b - a|``) that is ``a + t (b - a)`` with
``t = clip((p - a).(b - a) / L^2, 0, 1)``; over all segments the one at the smallest distance ``d`` wins (the
first of equals), and ``s = s_k + t L``.

*Extension* (``extend=True``, the default): a point whose nearest point is an end vertex is instead projected onto
the ray that continues the end segment, so ``s < 0`` behind the first vertex and ``s > length`` past the last, with
``d`` its perpendicular distance to that ray.  Only points that would have landed on an end vertex move, so the
ray past the end of a curved path never captures a point that is nearer the path itself.  A runout measure needs
this: without it every cell of a deposit that runs past the last vertex projects to ``s = length`` and the runout is
clipped there.  (AIMEC does not extend: its domain ends at the cross-section of the last vertex and a deposit past
it is not counted, so AvaFrame paths are drawn well past the deposit.)

AIMEC and what is different here
--------------------------------
AvaFrame's ana3AIMEC (Fischer 2013, NHESS 13, 1655) transforms a peak field into path-following ``(s, l)``
coordinates: it builds cross-sections of width ``domainWidth`` normal to the path (at each vertex along the
bisector of the adjacent segments, interpolated between vertices), samples the raster on them (nearest or
bilinear), takes the maximum of the peak field across each section, and reports the runout ``sRunout`` as the
largest ``s`` at which that cross-section maximum exceeds the threshold; ``s`` is measured from the path's top
(AvaFrame reverses a path drawn uphill; here ``s`` runs from the first vertex as given, so reverse ``xy`` of such a
path).  :func:`runout_along_path` instead projects each exceeding cell centre onto its nearest point on the path and
takes the largest ``s``.  The two agree on straight reaches; at bends the
nearest-point projection and AIMEC's interpolated cross-sections can assign a cell a different ``s`` (the more, the
further the cell lies from the path and the sharper the bend), and ``corridor`` plays the part of half the domain
width.  Both measure at sample points (here cell centres), so the runout is known to half a cell diagonal.

Travel angle
------------
``alpha = atan((z_top - z_run) / (s_run - s_top))`` (degrees): the angle of the line from the top of the release to
the runout point, horizontal distances along the path (the "Fahrböschung" of avalanche practice).

Steepest-descent path
---------------------
Depressions are first filled by priority-flood (Barnes, Lehman & Mulla 2014, Computers & Geosciences 62, 117,
"Priority-Flood+epsilon", here without its plain-queue speed-up for cells in pits): the cells on the edge of the
valid area (the grid edge included) seed a priority queue at their own elevation; popping the lowest cell ``c``,
each unvisited valid neighbour ``n`` gets ``max(z_n, nextafter(z_c, +inf))`` and is pushed. The result is the lowest
surface without pits whose every cell drains to the edge; the one-ulp epsilon gives filled flats a gradient towards
their outlet so that a walk on them does not stop. The walk then steps from the start cell to the neighbour of the 8
(D8) with the largest drop per horizontal distance (``dx``, ``dy`` or the diagonal), while that drop is positive,
and stops on reaching a cell on the edge of the grid or of the valid area (where the flow leaves the known terrain).

Known limits: a D8 path moves in multiples of 45 degrees, so on a slope facing any other direction it zig-zags (a D8
line is up to 8 % longer than the straight one, at 22.5 degrees) and it is not smoothed; the epsilon gradient on
filled flats is one ulp per cell (about 2e-13 m at 2000 m), real enough for comparisons in float64 but lost in
float32; the walk through a filled depression follows the flood order, not any physical flow; the fill runs in
Python with ``heapq``, O(N log N) with N valid cells (about 0.1 s per 10^5 cells on a 2-core x86 machine).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

# cap on (points x segments) handled at once by Path.project: bounds its temporaries to about 100 MB
_PAIRS_PER_CHUNK = 2 ** 22


@dataclass(frozen=True, eq=False)
class Path:
    """A polyline of map coordinates ``xy`` (n, 2) with ``s`` (n,), the horizontal distance of each vertex along the
    line from the first one.  Coincident consecutive vertices are allowed (they make zero-length segments that no
    point projects onto); the total length must be positive."""

    xy: np.ndarray
    s: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        xy = np.array(self.xy, dtype=float)
        if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] < 2:
            raise ValueError(f"xy must be an (n, 2) array of map coordinates with n >= 2 vertices; got shape "
                             f"{xy.shape}")
        if not np.isfinite(xy).all():
            raise ValueError("xy must be finite; it has NaN or infinite coordinates")
        seg = np.hypot(*np.diff(xy, axis=0).T)
        s = np.concatenate(([0.0], np.cumsum(seg)))
        if not s[-1] > 0.0:
            raise ValueError("xy has zero total length: all its vertices coincide")
        xy.setflags(write=False)
        s.setflags(write=False)
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "s", s)

    @property
    def length(self) -> float:
        """Total horizontal length (m)."""
        return float(self.s[-1])

    def _segments(self):
        """Start points, unit directions, lengths and start-s of the segments of positive length."""
        d = np.diff(self.xy, axis=0)
        seg = np.diff(self.s)
        keep = seg > 0.0
        return self.xy[:-1][keep], d[keep] / seg[keep, None], seg[keep], self.s[:-1][keep]

    def project(self, px, py, extend: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Along-path distance ``s`` (from the first vertex, horizontal) of the nearest point on the polyline, and
        the unsigned distance ``d`` to it, for points ``(px, py)`` (any broadcastable shapes; the results have the
        broadcast shape).  With ``extend`` a point nearest an end vertex is projected on the ray continuing the end
        segment (``s < 0`` or ``s > length``); without it ``s`` lies in ``[0, length]``."""
        px, py = np.broadcast_arrays(np.asarray(px, dtype=float), np.asarray(py, dtype=float))
        shape = px.shape
        px, py = px.ravel(), py.ravel()
        a, u, L, s0 = self._segments()
        s = np.empty(px.size)
        d = np.empty(px.size)
        step = max(1, _PAIRS_PER_CHUNK // len(L))
        for lo in range(0, px.size, step):
            sl = slice(lo, lo + step)
            s[sl], d[sl] = _project_chunk(px[sl], py[sl], a, u, L, s0, extend)
        return s.reshape(shape), d.reshape(shape)

    def point_at(self, s, extend: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Map point(s) ``(x, y)`` at along-path distance ``s``; beyond the ends along the end segments' rays with
        ``extend``, else clipped to the end vertices."""
        s = np.asarray(s, dtype=float)
        a, u, L, s0 = self._segments()
        if not extend:
            s = np.clip(s, 0.0, self.length)
        k = np.clip(np.searchsorted(s0, s, side="right") - 1, 0, len(L) - 1)
        r = s - s0[k]
        return a[k, 0] + r * u[k, 0], a[k, 1] + r * u[k, 1]


def _project_chunk(px, py, a, u, L, s0, extend):
    # (points, segments) tables; the x and y parts are kept apart to halve the temporaries
    rx = px[:, None] - a[None, :, 0]
    ry = py[:, None] - a[None, :, 1]
    along = rx * u[None, :, 0] + ry * u[None, :, 1]          # signed distance along each segment's line
    t = np.clip(along, 0.0, L[None, :])
    ex = rx - t * u[None, :, 0]
    ey = ry - t * u[None, :, 1]
    d2 = ex * ex + ey * ey
    k = np.argmin(d2, axis=1)
    rows = np.arange(px.size)
    s = s0[k] + t[rows, k]
    d = np.sqrt(d2[rows, k])
    if extend:
        alk = along[rows, k]
        cross = np.abs(rx[rows, k] * u[k, 1] - ry[rows, k] * u[k, 0])
        head = (k == 0) & (alk < 0.0)
        tail = (k == len(L) - 1) & (alk > L[-1])
        s = np.where(head | tail, s0[k] + alk, s)
        d = np.where(head | tail, cross, d)
    return s, d


# --------------------------------------------------------------------------------------------------- grids

def _axis_spacing(c, name: str) -> float:
    c = np.asarray(c, dtype=float)
    if c.ndim != 1 or c.size < 2 or not np.isfinite(c).all():
        raise ValueError(f"{name} must be a 1-D array of at least 2 finite cell-centre coordinates")
    d = np.diff(c)
    h = float(d.mean())
    if not h > 0.0 or np.abs(d - h).max() > 1e-6 * h:
        raise ValueError(f"{name} must be increasing and evenly spaced (cell centres of a regular grid)")
    return h


def _grid(shape, x, y, name: str) -> tuple[float, float]:
    dx = _axis_spacing(x, "x")
    dy = _axis_spacing(y, "y")
    if tuple(shape) != (len(y), len(x)):
        raise ValueError(f"{name} has shape {tuple(shape)}; with len(y) = {len(y)} and len(x) = {len(x)} it must "
                         f"be ({len(y)}, {len(x)}) (a[j, i], j along y)")
    return dx, dy


def _mask(valid, shape, name: str = "valid"):
    if valid is None:
        return np.ones(shape, dtype=bool)
    v = np.asarray(valid)
    if v.dtype != bool or v.shape != tuple(shape):
        raise ValueError(f"{name} must be a boolean array of shape {tuple(shape)}; got {v.dtype} {v.shape}")
    return v


def _as_path(path) -> Path:
    if not isinstance(path, Path):
        raise ValueError(f"path must be a solver.thalweg.Path; got {type(path).__name__}")
    return path


# --------------------------------------------------------------------------------------------------- runout

def runout_along_path(peak, x, y, path: Path, threshold: float, corridor: float | None = None, valid=None, *,
                      extend: bool = True) -> dict:
    """AIMEC-style runout of a peak field (thickness, velocity, pressure) along ``path``.

    The cells with ``peak > threshold`` (and ``valid``, if given; NaN never exceeds) whose centre lies within
    ``corridor`` (m, half-width; None = no limit) of the path are projected onto it (nearest point, see the module
    docstring, extended past the ends with ``extend``).  Returns

    - ``runout_s`` / ``rear_s``: the largest / smallest s of those cells (m, from the first vertex);
    - ``runout_x``, ``runout_y``: the map point on the (extended) path at ``runout_s``;
    - ``runout_cell``: ``(j, i)`` of the cell that sets the runout (None when no cell counts);
    - ``affected_cells`` and ``affected_area`` = cells x ``dx * dy`` (m^2, map area, not the sloped area);
    - ``threshold`` and ``corridor`` as given.

    NaN for the s values and the point, and zero area, when no cell counts.

    AvaFrame's ana3AIMEC takes the largest s at which the peak field, maximised across the path within its domain
    width, exceeds the threshold, on its own (s, l) resampling of the field; this nearest-point projection agrees
    with it on straight reaches and differs at bends (module docstring).
    """
    peak = np.asarray(peak, dtype=float)
    dx, dy = _grid(peak.shape, x, y, "peak")
    path = _as_path(path)
    if not np.isfinite(threshold):
        raise ValueError(f"threshold must be a finite number (m, m/s, kPa...); got {threshold!r}")
    if corridor is not None and not corridor >= 0.0:
        raise ValueError(f"corridor must be None (no limit) or a half-width >= 0 m; got {corridor!r}")
    hit = (peak > threshold) & _mask(valid, peak.shape)
    jj, ii = np.nonzero(hit)
    s, d = path.project(np.asarray(x, float)[ii], np.asarray(y, float)[jj], extend=extend)
    if corridor is not None:
        near = d <= corridor
        jj, ii, s = jj[near], ii[near], s[near]
    out = dict(threshold=float(threshold), corridor=corridor, affected_cells=int(s.size),
               affected_area=float(s.size * dx * dy))
    if s.size == 0:
        out.update(runout_s=math.nan, rear_s=math.nan, runout_x=math.nan, runout_y=math.nan, runout_cell=None)
        return out
    k = int(np.argmax(s))
    rx, ry = path.point_at(s[k], extend=extend)
    out.update(runout_s=float(s[k]), rear_s=float(s.min()), runout_x=float(rx), runout_y=float(ry),
               runout_cell=(int(jj[k]), int(ii[k])))
    return out


def travel_angle(z_top, s_top, z_run, s_run):
    """Travel angle (degrees) ``atan((z_top - z_run) / (s_run - s_top))``; NaN where ``s_run <= s_top`` or any
    input is NaN.  Broadcasts; a float for scalar inputs."""
    z_top, s_top, z_run, s_run = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (z_top, s_top, z_run,
                                                                                             s_run)))
    run = s_run - s_top
    with np.errstate(invalid="ignore"):
        ang = np.where(run > 0.0, np.degrees(np.arctan2(z_top - z_run, run)), np.nan)
    return float(ang) if ang.ndim == 0 else ang


def release_top(depth, z, x, y, path: Path, *, extend: bool = True) -> tuple[float, float, float, float]:
    """``(z_top, s_top, x_top, y_top)`` of the highest released cell (``depth > 0`` and finite ``z``): its
    elevation, the along-path distance of its projection on ``path``, and its centre's map coordinates.  The
    first in row-major order wins a tie; all NaN when nothing is released."""
    depth = np.asarray(depth, dtype=float)
    z = np.asarray(z, dtype=float)
    _grid(depth.shape, x, y, "depth")
    if z.shape != depth.shape:
        raise ValueError(f"z must have the shape of depth {depth.shape}; got {z.shape}")
    path = _as_path(path)
    rel = (depth > 0.0) & np.isfinite(z)
    if not rel.any():
        return (math.nan,) * 4
    j, i = np.unravel_index(np.argmax(np.where(rel, z, -np.inf)), z.shape)
    xt, yt = float(np.asarray(x, float)[i]), float(np.asarray(y, float)[j])
    s, _ = path.project(xt, yt, extend=extend)
    return float(z[j, i]), float(s), xt, yt


# --------------------------------------------------------------------------------------------------- descent

def _padded(z, valid):
    """Flat padded copies: a ring of invalid cells around the grid makes the grid edge one more edge of the valid
    area, so neither the fill nor the walk needs bounds checks."""
    z = np.asarray(z, dtype=float)
    if z.ndim != 2:
        raise ValueError(f"z must be a 2-D array z[j, i]; got {z.ndim} dimensions")
    ok = _mask(valid, z.shape) & np.isfinite(z)
    ny, nx = z.shape
    okp = np.zeros((ny + 2, nx + 2), dtype=bool)
    okp[1:-1, 1:-1] = ok
    zp = np.full(okp.shape, np.nan)
    zp[1:-1, 1:-1] = np.where(ok, z, np.nan)
    inner = np.ones_like(ok)
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            inner &= okp[1 + dj:ny + 1 + dj, 1 + di:nx + 1 + di]
    edge = np.zeros_like(okp)
    edge[1:-1, 1:-1] = ok & ~inner
    return zp, okp, edge


def _offsets(width: int):
    return (-width - 1, -width, -width + 1, -1, 1, width - 1, width, width + 1)


def _flood(zp, okp, edge):
    """Priority-Flood+epsilon on the flat padded arrays; returns the filled values as a list."""
    width = okp.shape[1]
    offs = _offsets(width)
    filled = zp.ravel().tolist()
    done = (~okp).ravel().tolist()
    heap = [(filled[c], c) for c in np.flatnonzero(edge).tolist()]
    for _, c in heap:
        done[c] = True
    heapq.heapify(heap)
    inf = math.inf
    while heap:
        zc, c = heapq.heappop(heap)
        floor = math.nextafter(zc, inf)
        for o in offs:
            n = c + o
            if done[n]:
                continue
            done[n] = True
            zn = filled[n]
            if zn < floor:
                zn = floor
                filled[n] = zn
            heapq.heappush(heap, (zn, n))
    return filled


def fill_depressions(z, valid=None) -> np.ndarray:
    """The depression-filled copy of ``z`` (Priority-Flood+epsilon, module docstring) on the valid area
    (``valid`` and finite ``z``); NaN outside it.  Every valid cell off the edge of the valid area has a strictly
    lower neighbour in the result."""
    zp, okp, edge = _padded(z, valid)
    filled = np.asarray(_flood(zp, okp, edge)).reshape(okp.shape)[1:-1, 1:-1]
    return np.where(okp[1:-1, 1:-1], filled, np.nan)


def steepest_descent_path(z, x, y, start_xy, valid=None, max_steps: int | None = None) -> Path:
    """D8 steepest-descent path on the depression-filled ``z`` from the cell nearest ``start_xy``, to the edge of
    the grid or of the valid area (``valid`` and finite ``z``), as the polyline of the visited cell centres.

    At most ``max_steps`` steps (None: no limit beyond the number of cells, which a strictly descending walk cannot
    exceed).  Raises ValueError when ``start_xy`` is more than half a cell off the grid, on an invalid cell, or on a
    cell that is already on the edge (the walk would have no second vertex).  D8 paths zig-zag in multiples of 45
    degrees and are not smoothed (module docstring)."""
    z = np.asarray(z, dtype=float)
    dx, dy = _grid(z.shape, x, y, "z")
    x, y = np.asarray(x, float), np.asarray(y, float)
    sx, sy = (float(v) for v in np.asarray(start_xy, dtype=float).reshape(2))
    if not (x[0] - dx / 2 <= sx <= x[-1] + dx / 2 and y[0] - dy / 2 <= sy <= y[-1] + dy / 2):
        raise ValueError(f"start_xy {(sx, sy)} is off the grid (x {x[0] - dx / 2}..{x[-1] + dx / 2}, "
                         f"y {y[0] - dy / 2}..{y[-1] + dy / 2})")
    if max_steps is not None and max_steps < 1:
        raise ValueError(f"max_steps must be None or a positive number of steps; got {max_steps!r}")
    zp, okp, edge = _padded(z, valid)
    width = okp.shape[1]
    i0 = int(np.clip(np.rint((sx - x[0]) / dx), 0, len(x) - 1))
    j0 = int(np.clip(np.rint((sy - y[0]) / dy), 0, len(y) - 1))
    c = (j0 + 1) * width + (i0 + 1)
    okf, edgef = okp.ravel(), edge.ravel()
    if not okf[c]:
        raise ValueError(f"start_xy {(sx, sy)} falls on cell (j={j0}, i={i0}), which is not valid (NaN z or "
                         f"valid=False)")
    filled = _flood(zp, okp, edge)
    diag = math.hypot(dx, dy)
    steps = list(zip(_offsets(width), (diag, dy, diag, dx, dx, diag, dy, diag)))
    cells = [c]
    limit = max_steps if max_steps is not None else okp.size
    while len(cells) <= limit and not edgef[c]:
        best, best_slope = -1, 0.0
        for o, dist in steps:
            slope = (filled[c] - filled[c + o]) / dist
            if slope > best_slope:
                best, best_slope = c + o, slope
        if best < 0:                          # a pit; the fill leaves none off the edge, kept as a guard
            break
        c = best
        cells.append(c)
    if len(cells) < 2:
        raise ValueError(f"start_xy {(sx, sy)} falls on cell (j={j0}, i={i0}), on the edge of the grid or of the "
                         f"valid area: the walk ends where it starts")
    jj, ii = np.divmod(np.asarray(cells), width)
    return Path(np.column_stack((x[ii - 1], y[jj - 1])))


def descent_path(z, x, y, start_xy, valid=None, tail: float | None = None) -> Path:
    """A thalweg for runout where none is drawn: :func:`steepest_descent_path` from ``start_xy``, cut where it
    stops descending the DEM itself (on a run-out flat or a pit floor the filled surface's one-ulp gradient only
    leads to the nearest outlet, which may lie sideways), its last reach straightened over ``tail`` m (default 10
    cells), so that extended past its end (``extend=True``) it points the way the flow was going.

    Limits: a deposit that turns on the flat, or runs up a counter-slope, is measured along that straight line."""
    z = np.asarray(z, dtype=float)
    dx, dy = _grid(z.shape, x, y, "z")
    p = steepest_descent_path(z, x, y, start_xy, valid)
    x, y = np.asarray(x, float), np.asarray(y, float)
    ii = np.rint((p.xy[:, 0] - x[0]) / dx).astype(int)
    jj = np.rint((p.xy[:, 1] - y[0]) / dy).astype(int)
    zv = z[jj, ii]
    drops = np.diff(zv) < 0.0
    k = len(zv) - 1 if drops.all() else int(np.argmin(drops))       # last vertex reached by a real descent
    k = max(k, 1)
    tail = 10.0 * dx if tail is None else float(tail)
    s = p.s
    m = int(np.searchsorted(s, s[k] - tail, side="left"))
    m = min(m, k - 1)
    xy = np.vstack([p.xy[:m + 1], p.xy[k:k + 1]])
    return Path(xy)
