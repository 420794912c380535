"""The time loop: adaptive steps over the active box, stop rules, and what a run hands back.

The loop owns the clock and the bookkeeping only; every number on the grid is computed by the kernels of
:mod:`solver.row_sweep` (first order) and :mod:`solver.sweep` (second order).  Time step (``physics.md``
sec. 6): with ``rate = max_faces( |S| L/A )_x + max_faces( |S| L/A )_y`` of the state a step starts from,

    dt = cfl / rate

which is the paper's ``max(|v| + c) dt / dx = cfl`` on a 1-D grid and, in 2-D, the sum over the two directions
that keeps the unsplit first-order update positive.  Second order computes the fluxes first and takes exactly
that dt.  First order computes fluxes and update in one sweep, so it takes dt from the rate of the previous
step's state and gets this step's rate back from the sweep: a step whose own Courant number ``dt rate`` came out
above ``CFL_MAX = 1`` is redone at ``cfl / rate`` (Clawpack's ``cfl_desired`` / ``cfl_max`` policy), so every
accepted step satisfies the positivity bound and most run at a Courant number near ``cfl``.  ``Result.cfl_retries``
counts the redone steps: 1 in 40 in the throughput benchmark (a flow accelerating from rest), about 1 in 4 on the
USGS flume with pore pressure (why the wave speeds jump so often there is not yet investigated).  A step whose
update would
still make a depth negative (it takes a wave-speed estimate that is too low) is rejected and retried with half
the time step.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numba
import numpy as np

from .material import Material
from .plan import Plan, active_box, box_after_step, make_plan
from .pore_pressure import PorePressure, record_rest, relax, set_uniform, snout_flags
from .row_sweep import ST_OUT, ST_RATE_X, step_rows
from .scene import Scene
from .state import FH, H, HU, HV, LEN
from .sweep import (ST_CHANGED, ST_CLIPPED, ST_HMIN, ST_KE, ST_MOVING, cell_coefficients, copy_box,
                    track, update, x_fluxes, y_fluxes)

CFL_MAX = 1.0   # a first-order step whose own Courant number came out above this is redone

STOP_REASONS = {
    "t_end": "reached t_end",
    "at_rest": "every cell at rest and the state unchanged by a full step (a fixed point of the scheme)",
    "kinetic_energy": "kinetic energy below rest_ke_fraction of its peak for rest_duration",
    "no_mass": "no mass left on the grid",
    "max_steps": "reached max_steps",
}


@dataclass
class Result:
    """What :func:`simulate` returns.  Depths are bed-normal (m), volumes in m^3 (mass / density)."""

    depth: np.ndarray
    u: np.ndarray
    v: np.ndarray
    time: float
    steps: int
    cell_updates: int
    stop_reason: str
    max_depth: np.ndarray | None
    max_speed: np.ndarray | None
    arrival_time: np.ndarray | None
    mass_initial: float
    mass_final: float
    mass_outflow: float
    wall_time: float
    positivity_retries: int = 0
    cfl_retries: int = 0            # first-order steps redone because their Courant number came out above 1
    mass_clipped: float = 0.0
    snapshot_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    snapshots: np.ndarray | None = None
    gauge_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gauge_depth: np.ndarray | None = None
    gauge_cells: list = field(default_factory=list)
    lam: np.ndarray | None = None
    lam_at_rest: np.ndarray | None = None
    settings: dict = field(default_factory=dict)

    @property
    def stop_rule(self) -> str:
        return STOP_REASONS[self.stop_reason]

    @property
    def mass_error(self) -> float:
        """Relative volume balance error ``|V0 - V_final - V_out| / V0``."""
        if self.mass_initial == 0.0:
            return 0.0
        return abs(self.mass_initial - self.mass_final - self.mass_outflow) / self.mass_initial


def _check(name, value, lo, hi, lo_open=True, hi_open=False):
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and (value < hi if hi_open else
                                                                                value <= hi)
    if not ok:
        raise ValueError(f"{name} must lie in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}, "
                         f"got {value!r}")


def simulate(scene: Scene, material: Material, t_end: float, order: int = 1, cfl: float = 0.8,
             stop_at_rest: bool = True, *, h_dry: float | None = None, save_times=(), gauges=(),
             track_maxima: bool = True, arrival_depth: float | None = None, rest_ke_fraction: float = 1e-6,
             rest_duration: float = 0.5, max_steps: int = 50_000_000,
             pore_pressure: PorePressure | None = None) -> Result:
    """Run one debris-flow simulation from release (t = 0) to ``t_end`` or until the mass stops.

    Parameters
    ----------
    scene, material : what flows where.
    t_end : end time (s), > 0.
    order : 1 (the paper's first-order Godunov scheme) or 2 (MUSCL-minmod reconstruction with Heun's step).
    cfl : Courant number in (0, 1] (first order: the one aimed at; a step is redone if it came out above 1).
    stop_at_rest : end early when the mass has stopped, by the first of two rules: the state is a fixed point
        of the scheme (every cell at rest and no depth changed in a step), or the kinetic energy has stayed below
        ``rest_ke_fraction`` of its peak for ``rest_duration`` seconds.  ``Result.stop_reason`` names the rule.
    h_dry : depth (m) below which a cell keeps its mass but has no velocity; default 1e-6 of the deepest release.
    save_times : times (s) at which to keep a copy of the depth field (``Result.snapshots``).
    gauges : (x, y) points; the depth of the nearest cell is recorded every step (``Result.gauge_depth``).
    track_maxima : keep maximum depth and speed and the arrival time per cell (skipped, and None, if False).
    arrival_depth : depth (m) that counts as arrival; default 1e-3 of the deepest release.
    pore_pressure : :class:`~solver.pore_pressure.PorePressure` to let λ evolve (hydrostatic before release, a
        ramp to ``material.lambda0``, then advection and diffusive relaxation).  Without it, or for a dry
        material (λ0 = 0 and no fluid), λ stays the constant ``material.lambda0`` and none of that code runs.
        With it, the fixed-point rest rule is only applied after the ramp (a rising λ can remobilise a pile).
    """
    t_end = float(t_end)
    _check("t_end", t_end, 0.0, math.inf, hi_open=True)
    _check("cfl", float(cfl), 0.0, 1.0)
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    _check("rest_ke_fraction", float(rest_ke_fraction), 0.0, 1.0, hi_open=True)
    _check("rest_duration", float(rest_duration), 0.0, math.inf, lo_open=False, hi_open=True)
    save_times = np.sort(np.asarray(save_times, dtype=float).ravel())
    if save_times.size and (not np.all(np.isfinite(save_times)) or save_times[0] < 0.0):
        raise ValueError("save_times must be finite times >= 0 s")
    save_times = save_times[save_times <= t_end]

    terrain = scene.terrain
    plan = make_plan(scene, material, order, h_dry)
    ny, nx = terrain.shape
    hmax0 = float(scene.depth.max())
    if arrival_depth is None:
        arrival_depth = 1e-3 * hmax0
    gauge_cells = [terrain.cell_index(*p) for p in gauges]
    evolve = pore_pressure is not None and not material.dry
    lam_rest = was_moving = snout = None
    rest_after = 0.0
    if evolve:
        pp = pore_pressure
        lam_h = material.lambda_hydrostatic if pp.lambda_hydrostatic is None else float(pp.lambda_hydrostatic)
        plan.tracer = True
        if pp.ramp_time > 0.0:
            plan.lam[:] = lam_h
        elif pp.initial is not None:
            if np.shape(pp.initial) != (ny, nx):
                raise ValueError(f"pore_pressure.initial must have the terrain's shape {(ny, nx)}, "
                                 f"got {np.shape(pp.initial)}")
            plan.lam[:] = pp.initial
        else:
            plan.lam[:] = material.lambda0
        plan.q[3] = plan.q[H] * plan.lam
        snout = np.zeros((ny, nx), np.uint8)
        lam_rest = np.full((ny, nx), np.nan)
        was_moving = np.zeros((ny, nx), np.uint8)
        rest_after = pp.ramp_time
    area = terrain.cell_area
    mass0 = float(np.sum(plan.q[H] * area))

    max_h = max_speed = arrival = None
    if track_maxima:
        max_h = plan.q[H].copy()
        max_speed = np.zeros((ny, nx))
        arrival = np.where(plan.q[H] > arrival_depth, 0.0, np.nan)

    snaps = []
    snap_t = []
    si = 0
    while si < save_times.size and save_times[si] <= 0.0:
        snaps.append(plan.q[H].copy())
        snap_t.append(0.0)
        si += 1
    g_t = [0.0]
    g_h = [[plan.q[H][c] for c in gauge_cells]]

    t = 0.0
    steps = 0
    cell_updates = 0
    outflow = 0.0
    clipped = 0.0
    retries = 0
    cfl_retries = 0
    rate_prev = None
    ke_peak = 0.0
    quiet_since = None
    reason = "t_end"
    wall0 = _time.perf_counter()
    box = active_box(plan.q[H], plan.margin)
    if box is None:
        reason = "no_mass"
    while box is not None and t < t_end:
        if steps >= max_steps:
            reason = "max_steps"
            break
        t_next_save = save_times[si] if si < save_times.size else math.inf
        if order == 1:
            # one sweep computes the fluxes and the update, so dt comes from the last step's wave speeds; the
            # sweep returns this step's, and a step that broke CFL_MAX is redone at the exact cfl
            if rate_prev is None:
                rate_prev = _step_rows(plan, box, 0.0)[2]
            dt = min(cfl / rate_prev if rate_prev > 0.0 else t_end - t, t_end - t, t_next_save - t)
            for attempt in range(41):     # at most one redo for the CFL bound, then the halvings
                out_step, ok, rate = _step_rows(plan, box, dt)
                if dt * rate > CFL_MAX:
                    cfl_retries += 1
                    dt = min(cfl / rate, t_end - t, t_next_save - t)
                elif ok:
                    break
                else:
                    retries += 1
                    dt *= 0.5
            else:
                raise FloatingPointError("depth stayed negative after 40 halvings of the time step")
            rate_prev = rate
            stages = 1
        else:
            rate = _fluxes(plan, plan.q, box, order)
            dt = min(cfl / rate if rate > 0.0 else t_end - t, t_end - t, t_next_save - t)
            for attempt in range(40):
                out_step, ok, stages = _advance(plan, box, order, dt, rate_known=(attempt == 0))
                if ok:
                    break
                retries += 1
                dt *= 0.5
            else:
                raise FloatingPointError("depth stayed negative after 40 halvings of the time step")
        cell_updates += stages * (box[1] - box[0]) * (box[3] - box[2])
        outflow += out_step
        j0, j1, i0, i1 = box
        st = plan.stats[j0:j1]
        clipped += float(st[:, ST_CLIPPED].sum())
        copy_box(plan.qn, plan.q, j0, j1, i0, i1, 4 if plan.tracer else 3)
        if order == 1 and plan.k_strain > 0.0:
            plan.kap[j0:j1, i0:i1] = plan.kap_next[j0:j1, i0:i1]
        plan.dt_prev = dt
        t_new = t + dt
        for target in (t_next_save, t_end):   # land exactly on the times asked for
            if math.isfinite(target) and abs(t_new - target) <= 1e-12 * max(1.0, target):
                t_new = target
        if evolve:
            if t_new <= pp.ramp_time and pp.ramp_time > 0.0:
                set_uniform(plan.q, plan.lam, lam_h + (material.lambda0 - lam_h) * t_new / pp.ramp_time,
                            j0, j1, i0, i1)
            else:
                if t < pp.ramp_time:    # the step that ends the ramp: start from lambda0, relax the remainder
                    set_uniform(plan.q, plan.lam, material.lambda0, j0, j1, i0, i1)
                snout_flags(plan.q, plan.wall, plan.fx, plan.fy, plan.h_dry, pp.snout_threshold, j0, j1, i0, i1,
                            snout)
                relax(plan.q, plan.lam, snout, lam_h, pp.d_body, pp.d_snout, pp.decay_constant,
                      t_new - max(t, pp.ramp_time), plan.h_dry, pp.drained_snouts, j0, j1, i0, i1)
            record_rest(plan.q, plan.lam, was_moving, lam_rest, plan.h_dry, j0, j1, i0, i1)
        t = t_new
        steps += 1
        if track_maxima:
            track(plan.q, plan.h_dry, t, arrival_depth, j0, j1, i0, i1, max_h, max_speed, arrival)
        if gauge_cells:
            g_t.append(t)
            g_h.append([plan.q[H][c] for c in gauge_cells])
        while si < save_times.size and save_times[si] <= t:
            snaps.append(plan.q[H].copy())
            snap_t.append(t)
            si += 1
        moving = bool(st[:, ST_MOVING].any())
        changed = bool(st[:, ST_CHANGED].any())
        ke = float(st[:, ST_KE].sum())
        if stop_at_rest:
            if not moving and not changed and t >= rest_after:
                reason = "at_rest"
                break
            ke_peak = max(ke_peak, ke)
            if ke_peak > 0.0 and ke <= rest_ke_fraction * ke_peak:
                quiet_since = t - dt if quiet_since is None else quiet_since
                if t - quiet_since >= rest_duration:
                    reason = "kinetic_energy"
                    break
            else:
                quiet_since = None
        box = box_after_step(plan.stats, box, (ny, nx), plan.margin)
        if box is None:
            reason = "no_mass"
    wall = _time.perf_counter() - wall0

    h = plan.q[H].copy()
    with np.errstate(invalid="ignore", divide="ignore"):
        wet = h > plan.h_dry
        u = np.where(wet, plan.q[HU] / np.where(wet, h, 1.0), 0.0)
        v = np.where(wet, plan.q[HV] / np.where(wet, h, 1.0), 0.0)
    return Result(
        depth=h, u=u, v=v, time=t, steps=steps, cell_updates=int(cell_updates), stop_reason=reason,
        max_depth=max_h, max_speed=max_speed, arrival_time=arrival, mass_initial=mass0,
        mass_final=float(np.sum(h * area)), mass_outflow=outflow, wall_time=wall, positivity_retries=retries,
        cfl_retries=cfl_retries,
        mass_clipped=clipped, snapshot_times=np.asarray(snap_t), snapshots=np.asarray(snaps) if snaps else None,
        gauge_times=np.asarray(g_t), gauge_depth=np.asarray(g_h) if gauge_cells else None,
        gauge_cells=gauge_cells, lam=plan.lam.copy(), lam_at_rest=lam_rest,
        settings=dict(order=order, cfl=cfl, h_dry=plan.h_dry, arrival_depth=arrival_depth,
                      rest_ke_fraction=rest_ke_fraction, rest_duration=rest_duration, t_end=t_end,
                      curvature=plan.curvature, transverse=plan.transverse, y_sweep=plan.do_y,
                      pore_pressure=evolve),
    )


def _step_rows(plan: Plan, box, dt: float):
    """One first-order step of length dt from plan.q into plan.qn by :func:`solver.row_sweep.step_rows`;
    returns (outflow volume, positivity ok, ``max(|S| L/A)_x + max(|S| L/A)_y`` of plan.q)."""
    j0, j1, i0, i1 = box
    p = plan
    step_rows(p.q, p.qn, p.lam, p.kap, p.kap_next, p.S, p.k_act, p.k_pass, p.mode, p.tanphi, p.sin_phi_int, p.visc,
              p.h_dry, p.h_tol, p.open_x[0], p.open_x[1], p.open_y[0], p.open_y[1], p.do_y, p.curvature,
              p.transverse, p.tracer, p.k_strain, p.dt_prev, dt, j0, j1, i0, i1, numba.get_num_threads(), p.stats_t,
              p.rate_y_t, p.stats, p.rowmax_y)
    st = p.stats[j0:j1]
    rate = float(st[:, ST_RATE_X].max()) + (float(p.rowmax_y[j0:j1 + 1].max()) if p.do_y else 0.0)
    return dt * float(st[:, ST_OUT].sum()), float(st[:, ST_HMIN].min()) >= 0.0, rate


def _fluxes(plan: Plan, q: np.ndarray, box, order: int, reuse_held: bool = False, relax_k: bool = True) -> float:
    """Coefficients and fluxes of state ``q`` over ``box``; returns ``max(|S| L/A)_x + max(|S| L/A)_y``."""
    j0, j1, i0, i1 = box
    p = plan
    cell_coefficients(q, p.aux, p.wall, p.lam, p.k_act, p.k_pass, p.mode, p.h_dry, j0, j1, i0, i1, p.kap, p.kg,
                      p.vel, p.P, p.fx, p.fy, p.k_strain, p.dt_prev if relax_k and not reuse_held else 0.0)
    second = order == 2
    x_fluxes(q, p.vel, p.P, p.kg, p.lam, p.aux, p.fx, p.wall, p.tanphi, p.h_dry, p.open_x[0], p.open_x[1], second, reuse_held,
             j0, j1, i0, i1, p.held_x, p.F, p.rowmax_x)
    rate = float(p.rowmax_x[j0:j1].max())
    if p.do_y:
        y_fluxes(q, p.vel, p.P, p.kg, p.lam, p.aux, p.fy, p.wall, p.tanphi, p.h_dry, p.open_y[0], p.open_y[1], second,
                 reuse_held, j0, j1, i0, i1, p.held_y, p.G, p.rowmax_y)
        rate += float(p.rowmax_y[j0:j1 + 1].max())
    return rate


def _edge_outflow(plan: Plan, box) -> float:
    """Volume flux (m^3/s) leaving through open domain edges, from the fluxes now in F and G."""
    j0, j1, i0, i1 = box
    ny, nx = plan.q.shape[1], plan.q.shape[2]
    p = plan
    out = 0.0
    if p.open_x[0] and i0 == 0:
        out -= float(np.dot(p.fx[LEN, j0:j1, 0], p.F[j0:j1, FH, 0]))
    if p.open_x[1] and i1 == nx:
        out += float(np.dot(p.fx[LEN, j0:j1, nx], p.F[j0:j1, FH, nx]))
    if p.do_y:
        if p.open_y[0] and j0 == 0:
            out -= float(np.dot(p.fy[LEN, 0, i0:i1], p.G[0, FH, i0:i1]))
        if p.open_y[1] and j1 == ny:
            out += float(np.dot(p.fy[LEN, ny, i0:i1], p.G[ny, FH, i0:i1]))
    return out


def _update(plan: Plan, q0, qs, qn, a, dt, box, sources: bool):
    p = plan
    j0, j1, i0, i1 = box
    update(q0, qs, qn, a, dt, p.F, p.G, p.aux, p.fx, p.fy, p.wall, p.lam, p.kap, p.kg, p.P, p.tanphi, p.sin_phi_int,
           p.visc, p.h_dry, p.h_tol, sources, p.do_y, p.curvature, p.transverse, p.tracer, j0, j1, i0, i1, p.stats)
    return float(p.stats[j0:j1, ST_HMIN].min()) >= 0.0


def _advance(plan: Plan, box, order: int, dt: float, rate_known: bool):
    """One step of length dt from plan.q into plan.qn; returns (outflow volume, positivity ok, stages)."""
    q = plan.q
    if not rate_known and order == 2:  # a retry: stage 2 overwrote the fluxes of q (k has already moved)
        _fluxes(plan, q, box, order, relax_k=False)
    if order == 1:
        out = dt * _edge_outflow(plan, box)
        return out, _update(plan, q, q, plan.qn, 0.0, dt, box, True), 1
    out = 0.5 * dt * _edge_outflow(plan, box)
    if not _update(plan, q, q, plan.qs, 0.0, dt, box, False):
        return 0.0, False, 1
    _fluxes(plan, plan.qs, box, order, reuse_held=True)
    out += 0.5 * dt * _edge_outflow(plan, box)
    return out, _update(plan, q, plan.qs, plan.qn, 0.5, dt, box, True), 2
