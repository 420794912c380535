"""Scene: terrain, released mass, walls and boundary conditions."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .terrain import Terrain

EDGES = ("x_lo", "x_hi", "y_lo", "y_hi")
EDGE_KINDS = ("wall", "open")
OUTSIDE_KINDS = ("outflow", "wall")
# the range of a physical release: nothing on Earth flows 10 km deep or faster than 1 km/s, and a release thinner
# than a nanometre is below what the dry threshold (1e-6 of the deepest release) can resolve in double precision
MAX_DEPTH = 1e4         # m
MIN_RELEASE = 1e-9      # m
MAX_SPEED = 1e3         # m/s


@dataclass(frozen=True, eq=False)
class Scene:
    """What is released where.

    Parameters
    ----------
    terrain : :class:`~solver.terrain.Terrain`
    depth : (ny, nx) initial bed-normal depth h0 (m), finite and >= 0, at most 1e4 m; the deepest point at least
        1e-9 m unless nothing is released.
    walls : optional (ny, nx) bool mask of reflective wall cells (flume walls, gates, barriers, a slot).
    boundary : ``"wall"`` or ``"open"`` for every domain edge, or a dict with keys ``x_lo, x_hi, y_lo, y_hi``.
        An open edge lets mass leave (it is counted in ``mass_outflow``) and never lets any in.
    velocity : optional initial bed-parallel velocity ``(u, v)`` (m/s), scalars or (ny, nx) arrays, at most 1e3 m/s.
    outside : what the terrain's NODATA cells (``terrain.valid`` False) are: ``"outflow"`` (default, as in
        AvaFrame: mass that enters one leaves the domain and is counted in ``mass_outflow``) or ``"wall"``.
        ``sinks`` is the resulting mask of outflow cells.
    """

    terrain: Terrain
    depth: np.ndarray
    walls: np.ndarray | None = None
    boundary: str | dict = "wall"
    velocity: tuple | None = None
    outside: str = "outflow"
    edges: dict = field(init=False, repr=False)
    sinks: np.ndarray | None = field(init=False, repr=False, default=None)

    def __post_init__(self):
        shape = self.terrain.shape
        depth = np.asarray(self.depth, dtype=float)
        if depth.ndim == 1 and shape[0] == 1:
            depth = depth[None, :]
        if depth.shape != shape:
            raise ValueError(f"depth must have the terrain's shape (ny, nx) = {shape}, got {depth.shape}")
        if not np.all(np.isfinite(depth)):
            raise ValueError("depth must be finite everywhere (found NaN or infinity)")
        if np.any(depth < 0.0):
            raise ValueError(f"depth must be >= 0 m everywhere, got a minimum of {depth.min():g} m")
        deepest = float(depth.max()) if depth.size else 0.0
        if deepest > MAX_DEPTH:
            raise ValueError(f"depth must be at most {MAX_DEPTH:g} m, got {deepest:g} m")
        if 0.0 < deepest < MIN_RELEASE:
            raise ValueError(f"depth: the deepest release must be at least {MIN_RELEASE:g} m (or everything 0), got "
                             f"{deepest:g} m; thinner films have no velocity in the solver and their squares "
                             f"underflow")
        object.__setattr__(self, "depth", depth)

        if self.walls is None:
            walls = np.zeros(shape, dtype=bool)
        else:
            walls = np.asarray(self.walls)
            if walls.shape != shape:
                raise ValueError(f"walls must have the terrain's shape (ny, nx) = {shape}, got {walls.shape}")
            walls = walls.astype(bool)
        if self.outside not in OUTSIDE_KINDS:
            raise ValueError(f"outside must be one of {OUTSIDE_KINDS}, got {self.outside!r}")
        sinks = None
        if self.terrain.valid is not None:
            nodata = ~self.terrain.valid
            if np.any(depth[nodata] > 0.0):
                raise ValueError(f"depth must be 0 on the DEM's NODATA cells; the release puts material on "
                                 f"{int(np.count_nonzero(depth[nodata] > 0.0))} of them")
            if self.outside == "wall":
                walls = walls | nodata
            elif np.any(nodata & ~walls):
                sinks = nodata & ~walls
        if np.any(depth[walls] > 0.0):
            raise ValueError("depth must be 0 inside wall cells; the release overlaps the walls mask")
        object.__setattr__(self, "walls", walls)
        object.__setattr__(self, "sinks", sinks)

        if isinstance(self.boundary, str):
            edges = {e: self.boundary for e in EDGES}
        elif isinstance(self.boundary, dict):
            unknown = set(self.boundary) - set(EDGES)
            if unknown:
                raise ValueError(f"boundary keys must be among {EDGES}, got {sorted(unknown)}")
            edges = {e: self.boundary.get(e, "wall") for e in EDGES}
        else:
            raise ValueError(f"boundary must be 'wall', 'open' or a dict of edges, got {self.boundary!r}")
        for e, kind in edges.items():
            if kind not in EDGE_KINDS:
                raise ValueError(f"boundary[{e!r}] must be one of {EDGE_KINDS}, got {kind!r}")
        object.__setattr__(self, "edges", edges)

        if self.velocity is not None:
            if len(self.velocity) != 2:
                raise ValueError("velocity must be a pair (u, v) of scalars or (ny, nx) arrays")
            uv = []
            for name, comp in zip(("velocity[0]", "velocity[1]"), self.velocity):
                a = np.broadcast_to(np.asarray(comp, dtype=float), shape) if np.ndim(comp) == 0 \
                    else np.asarray(comp, dtype=float)
                if a.shape != shape:
                    raise ValueError(f"{name} must be a scalar or have shape {shape}, got {a.shape}")
                if not np.all(np.isfinite(a)) or np.any(np.abs(a) > MAX_SPEED):
                    raise ValueError(f"{name} must be finite and at most {MAX_SPEED:g} m/s in magnitude, got up "
                                     f"to {float(np.max(np.abs(a))):g}")
                uv.append(np.array(a))
            object.__setattr__(self, "velocity", tuple(uv))

    @property
    def volume(self) -> float:
        """Released volume (m^3): depth times true bed area."""
        return float(np.sum(self.depth * self.terrain.cell_area))
