"""What a study will cost, estimated before anything runs or is written: cells, time steps, memory and store size.

A member's grid is known before it is built: a DEM's shape, or a built-in scene's shape at its own cell size
scaled by ``(dx0 / dx)^2``.  Its time steps are bounded with the fastest speed the scene allows, free fall down
its whole drop plus the gravity-wave speed of its deepest release, ``s = sqrt(2 g dz) + sqrt(g h_max)``, and the
time step ``cfl dx / s``: ``steps <= t_end s / (cfl dx)``.  Memory is about 450 bytes a cell for the first-order
solver (measured with tracemalloc at 128^2 and 256^2: 435 and 313), twice that allowed for second order, plus the
gauge records.  These are estimates for refusing the absurd (a cell of 1e-9 m, a Courant number of 1e-6), not
predictions of run time: :func:`check` refuses a study whose largest member exceeds a limit, with the estimate and
the limit, unless told to go on.
"""

from __future__ import annotations

import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from solver.terrain import G

from .study import Study

BYTES_PER_CELL = {1: 450, 2: 900}
MAX_CELLS = 50_000_000          # cells in one member's grid
MAX_MEMBERS = 1_000_000         # members in one design
MAX_CELL_UPDATES = 2e12         # about a day for one member at 2e7 cell updates per second
MEMORY_SHARE = 0.5              # of this machine's memory, for one member


@dataclass(frozen=True)
class Cost:
    """The estimate for the most expensive member of a study."""

    members: int
    cells: int
    steps: float
    member_bytes: float
    store_bytes: float

    @property
    def cell_updates(self) -> float:
        return self.cells * self.steps


def physical_memory() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def _grid(study: Study, dx: float | None):
    """(cells, cell size, drop of the bed, deepest release) of a member's grid at ``dx``, without building it
    at that size."""
    src = study.scene_source()
    if src is not None:
        sc = src.scene(None)                      # the scene at its own cell size
        t = sc.terrain
        scale = 1.0 if dx is None else (t.dx / dx) ** 2
        cells = t.shape[0] * t.shape[1] * scale
        return cells, (t.dx if dx is None else dx), float(np.ptp(t.z)), float(sc.depth.max())
    from .inputs import member_scene
    sc = member_scene(study, study.nominal_values())
    t = sc.terrain
    return t.shape[0] * t.shape[1], t.dx, float(np.ptp(t.z)), float(sc.depth.max())


def estimate(study: Study, n_members: int, rows: list[dict]) -> Cost:
    """The cost of the study's most expensive member (smallest cell, smallest Courant number, largest volume
    scale, longest run) and of its whole store."""
    nums = [study.member_numerics(r) for r in rows] or [study.member_numerics(study.nominal_values())]
    dxs = [n["dx"] for n in nums]
    dx = None if all(d is None for d in dxs) else min(d for d in dxs if d is not None)
    cells, dx_used, drop, h_max = _grid(study, dx)
    scale = max((r.get("volume_scale", 1.0) for r in rows), default=1.0)
    speed = math.sqrt(2.0 * G * max(drop, 0.0)) + math.sqrt(G * h_max * scale)
    steps = max(n["t_end"] / (n["cfl"] * dx_used) * speed for n in nums)
    order = max(n["order"] for n in nums)
    gauges = len(study.outputs.gauges)
    samples = gauges * max(n["t_end"] for n in nums) / study.outputs.gauge_dt if gauges else 0.0
    member_bytes = cells * BYTES_PER_CELL[order] + 16.0 * min(samples, steps * gauges)
    store_bytes = n_members * (4.0 * cells * len(study.outputs.maps) + 4.0 * samples + 200.0)
    return Cost(n_members, int(cells), steps, member_bytes, store_bytes)


def _size(b: float) -> str:
    for unit, f in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if b >= f:
            return f"{b / f:.3g} {unit}"
    return f"{b:.0f} B"


def check(cost: Cost, out: Path) -> list[str]:
    """What in ``cost`` exceeds a limit, one line each (empty: nothing does)."""
    over = []
    if cost.members > MAX_MEMBERS:
        over.append(f"the design has {cost.members:,} members; the limit is {MAX_MEMBERS:,}")
    if cost.cells > MAX_CELLS:
        over.append(f"a member's grid has about {cost.cells:.3g} cells; the limit is {MAX_CELLS:.3g} (a larger "
                    f"numerics.dx, or a coarser DEM)")
    mem = MEMORY_SHARE * physical_memory()
    if cost.member_bytes > mem:
        over.append(f"a member needs about {_size(cost.member_bytes)} of memory; the limit is "
                    f"{_size(mem)} ({MEMORY_SHARE:.0%} of this machine's)")
    if cost.cell_updates > MAX_CELL_UPDATES:
        over.append(f"a member may take up to {cost.steps:.3g} time steps of {cost.cells:.3g} cells "
                    f"({cost.cell_updates:.3g} cell updates, about {cost.cell_updates / 2e7 / 3600:.3g} h at "
                    f"2e7 a second); the limit is {MAX_CELL_UPDATES:.3g} (a larger numerics.dx or cfl, or a "
                    f"shorter t_end)")
    parent = Path(out).resolve().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    try:
        free = shutil.disk_usage(parent).free
    except OSError:
        free = math.inf
    if cost.store_bytes > free:
        over.append(f"the store will need about {_size(cost.store_bytes)}; {parent} has {_size(free)} free")
    return over
