"""The one non-jitted boundary: turn a typed Scene and Material into plain arrays, scalars and switches.

Nothing here is numerical; it decides *what* the kernels compute for this scene (P4/P6 of the architecture):
curvature only on curved terrain, transverse shear and a y sweep only when the grid has more than one row,
λ transport only when pore pressure evolves, viscous resistance only when the fluid has a viscosity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .material import Material
from .row_sweep import NSTAT_ROW, n_strips, pack_static
from .scene import Scene
from .state import HU, HV, H, NFLUX, NPRIM, NSTATE
from .sweep import MODE_ACTIVE, MODE_ISOTROPIC, MODE_PASSIVE, MODE_SWITCHING, ST_IHI, ST_ILO

_MODES = {"switching": MODE_SWITCHING, "active": MODE_ACTIVE, "passive": MODE_PASSIVE,
          "isotropic": MODE_ISOTROPIC}


@dataclass
class Plan:
    """Arrays and switches for one run; built by :func:`make_plan`."""

    q: np.ndarray
    qn: np.ndarray
    qs: np.ndarray
    lam: np.ndarray
    kap: np.ndarray
    vel: np.ndarray
    P: np.ndarray
    kg: np.ndarray
    F: np.ndarray
    G: np.ndarray
    held_x: np.ndarray
    held_y: np.ndarray
    rowmax_x: np.ndarray
    rowmax_y: np.ndarray
    stats: np.ndarray
    aux: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    wall: np.ndarray
    open_x: tuple[bool, bool]
    open_y: tuple[bool, bool]
    k_act: float
    k_pass: float
    mode: int
    tanphi: float
    sin_phi_int: float
    visc: float
    h_dry: float
    h_tol: float
    do_y: bool
    curvature: bool
    transverse: bool
    tracer: bool
    margin: int
    k_strain: float = 0.0
    dt_prev: float = 0.0
    # first order only: the row sweep's packed static fields, per-strip statistics and y-face rates, and the k it
    # writes when k relaxes with strain
    S: np.ndarray | None = None
    stats_t: np.ndarray | None = None
    rate_y_t: np.ndarray | None = None
    kap_next: np.ndarray | None = None


def make_plan(scene: Scene, material: Material, order: int, h_dry: float | None) -> Plan:
    t = scene.terrain
    ny, nx = t.shape
    h0 = scene.depth
    hmax = float(h0.max()) if h0.size else 0.0
    if h_dry is None:
        h_dry = 1e-6 * hmax
    elif not (math.isfinite(h_dry) and h_dry >= 0.0):
        raise ValueError(f"h_dry must be a finite depth >= 0 m, got {h_dry!r}")
    q = np.zeros((NSTATE, ny, nx))
    q[H] = h0
    if scene.velocity is not None:
        wet = h0 > h_dry
        q[HU] = np.where(wet, h0 * scene.velocity[0], 0.0)
        q[HV] = np.where(wet, h0 * scene.velocity[1], 0.0)
    lam = np.full((ny, nx), material.lambda0)
    q[3] = lam * h0
    k_act, k_pass = material.k_act_pass
    e = scene.edges
    return Plan(
        q=q, qn=q.copy(), qs=q.copy(), lam=lam, kap=np.ones((ny, nx)), vel=np.zeros((2, ny, nx)), P=np.zeros((ny, NPRIM, nx)), kg=np.zeros((ny, nx)),
        F=np.zeros((ny, NFLUX, nx + 1)), G=np.zeros((ny + 1, NFLUX, nx)),
        held_x=np.zeros((ny, nx + 1), np.uint8), held_y=np.zeros((ny + 1, nx), np.uint8),
        rowmax_x=np.zeros(ny), rowmax_y=np.zeros(ny + 1), stats=np.zeros((ny, NSTAT_ROW)),
        aux=t.aux, fx=t.fx, fy=t.fy, wall=scene.walls.astype(np.uint8),
        open_x=(e["x_lo"] == "open", e["x_hi"] == "open"), open_y=(e["y_lo"] == "open", e["y_hi"] == "open"),
        k_act=k_act, k_pass=k_pass, mode=_MODES[material.earth_pressure],
        tanphi=math.tan(math.radians(material.phi_bed)), sin_phi_int=math.sin(math.radians(material.phi_int)),
        visc=material.viscous_coefficient, h_dry=float(h_dry), h_tol=1e-12 * max(hmax, 1e-300),
        do_y=ny > 1, curvature=t.curved, transverse=ny > 1, tracer=False,
        margin=2 + (order == 2), k_strain=material.k_strain,
        S=pack_static(t.aux, t.fx, t.fy, scene.walls) if order == 1 else None,
        stats_t=np.zeros((n_strips(nx), ny, NSTAT_ROW)) if order == 1 else None,
        rate_y_t=np.zeros((n_strips(nx), ny + 1)) if order == 1 else None,
        kap_next=np.ones((ny, nx)) if material.k_strain > 0.0 else np.ones((1, 1)),
    )


def active_box(h: np.ndarray, margin: int):
    """Rows [j0, j1) and columns [i0, i1) holding every cell with mass, grown by ``margin`` cells."""
    ny, nx = h.shape
    rows = np.flatnonzero((h > 0.0).any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero((h[rows[0]:rows[-1] + 1] > 0.0).any(axis=0))
    return (max(0, rows[0] - margin), min(ny, rows[-1] + 1 + margin),
            max(0, cols[0] - margin), min(nx, cols[-1] + 1 + margin))


def box_after_step(stats: np.ndarray, box, shape, margin: int):
    """The active box for the next step, from the rows and columns that :func:`solver.sweep.update` found
    holding mass inside ``box`` (all mass lies inside it), so no pass over the whole grid is needed."""
    ny, nx = shape
    j0, j1 = box[0], box[1]
    ihi = stats[j0:j1, ST_IHI]
    rows = np.flatnonzero(ihi >= 0)
    if rows.size == 0:
        return None
    ilo = int(stats[j0:j1, ST_ILO][rows].min())
    return (max(0, j0 + int(rows[0]) - margin), min(ny, j0 + int(rows[-1]) + 1 + margin),
            max(0, ilo - margin), min(nx, int(ihi[rows].max()) + 1 + margin))
