"""The time loop: a stepper, a pore-pressure process, recorders and stop rules, put together by :func:`simulate`.

The loop owns the clock and the bookkeeping only.  Every number on the grid is computed by the stepper
(:mod:`solver.steppers`: first order by the row sweep, second order by the MUSCL passes, each with its own
time-step policy), λ between steps by the pore-pressure process (:mod:`solver.processes`, a no-op for a dry
material), the history by the recorders (:mod:`solver.recorders`) and the decision to stop by the stop rules
(:mod:`solver.stop_rules`).  The loop lands exactly on ``t_end`` and on every time a snapshot is asked for, and
steps only over the active box (:mod:`solver.box`).
"""

from __future__ import annotations

import math
import numbers
import time as _time
from dataclasses import dataclass, field

import numpy as np

from .box import active_box, box_after_step
from .dilatancy import Dilatancy
from .health import Health, InstabilityError, speed_bound
from .material import Material
from .plan import initial_state, make_setup
from .pore_pressure import PorePressure
from .processes import pore_pressure_process
from .recorders import Gauges, Maxima, Snapshots
from .scene import Scene
from .state import GZ, H, HU, HV, ST_CHANGED, ST_CLIPPED, ST_KE, ST_MOVING, ST_MOVING_VOL
from .steppers import fall_limit, make_stepper
from .stop_rules import STOP_REASONS, AtRest, Deposition, KineticEnergy, StepReport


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
    volume_dilated: float = 0.0     # m^3 that dilation added to the flow (dilatancy model; < 0: contraction)
    solid_fraction: np.ndarray | None = None   # m of each cell at the end (dilatancy model)
    snapshot_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    snapshots: np.ndarray | None = None
    gauge_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gauge_depth: np.ndarray | None = None
    gauge_lambda: np.ndarray | None = None     # basal pore-pressure ratio at the gauges (the cell's λ)
    gauge_cells: list = field(default_factory=list)
    lam: np.ndarray | None = None
    lam_at_rest: np.ndarray | None = None
    deposition_time: float = math.nan   # s, when the deposit took its final footprint (NaN: not formed)
    rest_time: float = math.nan         # s, after which nothing thicker than a grain moved (NaN: still moving)
    speed_bound: float = math.nan       # m/s, the fastest the scene allows (solver.health.speed_bound)
    moving_fraction: float = math.nan   # volume fraction with momentum at the end, films included
    history_time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    history_moving: np.ndarray = field(default_factory=lambda: np.zeros(0))   # moving volume fraction per step
    history_ke: np.ndarray = field(default_factory=lambda: np.zeros(0))       # kinetic energy per step (m^5/s^2)
    history_snout: np.ndarray = field(default_factory=lambda: np.zeros(0))    # share of wet cells flagged as
    #                                                  coarse snouts per step (NaN: λ does not evolve, or the ramp)
    settings: dict = field(default_factory=dict)

    @property
    def stop_rule(self) -> str:
        return STOP_REASONS[self.stop_reason]

    @property
    def mass_error(self) -> float:
        """Relative volume balance error ``|V0 + V_dilated - V_final - V_out| / V0``."""
        if self.mass_initial == 0.0:
            return 0.0
        return abs(self.mass_initial + self.volume_dilated - self.mass_final - self.mass_outflow) / \
            self.mass_initial


class Drain:
    """The scene's outflow cells (NODATA outside the valid area of a DEM, :attr:`Scene.sinks`): whatever mass a step
    moves into one leaves the domain, as through an open edge.  Only the sinks beside a cell that is neither a sink
    nor a wall can receive mass, so only those are looked at."""

    def __init__(self, scene: Scene, area: np.ndarray):
        self.cells = None
        if scene.sinks is not None:
            sinks = scene.sinks
            inside = ~sinks & ~scene.walls
            near = np.zeros_like(sinks)
            near[1:] |= inside[:-1]
            near[:-1] |= inside[1:]
            near[:, 1:] |= inside[:, :-1]
            near[:, :-1] |= inside[:, 1:]
            self.cells = np.nonzero(sinks & near)
            self.area = area[self.cells]

    def absorb(self, q: np.ndarray) -> float:
        """Empty the rim sinks of ``q``; returns the volume they held."""
        if self.cells is None:
            return 0.0
        h = q[H][self.cells]
        if not np.any(h > 0.0):
            return 0.0
        q[:, self.cells[0], self.cells[1]] = 0.0
        return float(np.dot(h, self.area))


def _number(name, value) -> float:
    """``value`` as a float, or ValueError naming the argument: a string ("1"), None or a bool is not a number here
    (float() would read "1" as 1 and True as 1.0)."""
    if isinstance(value, (bool, str, bytes)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return float(value)


def _check(name, value, lo, hi, lo_open=True, hi_open=False):
    value = _number(name, value)
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and (value < hi if hi_open else
                                                                                value <= hi)
    if not ok:
        raise ValueError(f"{name} must lie in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}, "
                         f"got {value!r}")


def check_gauges(gauges, terrain) -> list:
    """The gauge points as (x, y) floats, each finite and on the grid (within half a cell of its outer centres)."""
    out = []
    xlo, xhi = terrain.x[0] - 0.5 * terrain.dx, terrain.x[-1] + 0.5 * terrain.dx
    ylo, yhi = terrain.y[0] - 0.5 * terrain.dy, terrain.y[-1] + 0.5 * terrain.dy
    try:
        gauges = list(gauges)
    except TypeError:
        raise ValueError(f"gauges must be a list of points (x, y) in metres, got {gauges!r}") from None
    for k, p in enumerate(gauges):
        try:
            x, y = (float(v) for v in p)
        except (TypeError, ValueError):
            raise ValueError(f"gauges[{k}] must be a point (x, y) in metres, got {p!r}") from None
        if not (math.isfinite(x) and math.isfinite(y) and xlo <= x <= xhi and ylo <= y <= yhi):
            raise ValueError(f"gauges[{k}] = ({x:g}, {y:g}) must lie on the grid: x in [{xlo:g}, {xhi:g}], "
                             f"y in [{ylo:g}, {yhi:g}] m")
        out.append((x, y))
    return out


def simulate(scene: Scene, material: Material, t_end: float, order: int = 1, cfl: float = 0.8,
             stop_at_rest: bool = True, *, h_dry: float | None = None, save_times=(), gauges=(),
             track_maxima: bool = True, arrival_depth: float | None = None, rest_ke_fraction: float = 1e-6,
             rest_duration: float = 0.5, max_steps: int = 50_000_000,
             pore_pressure: PorePressure | Dilatancy | None = None, deposit_threshold: float | None = None,
             deposit_ke_fraction: float = 1e-3, deposit_window: float | None = None,
             max_wall_time: float | None = None, progress=None, check: bool = True, split: bool = False) -> Result:
    """Run one debris-flow simulation from release (t = 0) to ``t_end`` or until the mass stops.

    Parameters
    ----------
    scene, material : what flows where.
    t_end : end time (s), > 0.
    order : 1 (the paper's first-order Godunov scheme) or 2 (MUSCL-minmod reconstruction with Heun's step).
    cfl : Courant number in (0, 1] (first order: the one aimed at; a step is redone if it came out above 1).
    stop_at_rest : end early when the mass has stopped, by the first of three rules: the state is a fixed point
        of the scheme (every cell at rest and no depth changed in a step), the kinetic energy has stayed below
        ``rest_ke_fraction`` of its peak for ``rest_duration`` seconds, or the deposit is formed
        (:class:`~solver.stop_rules.Deposition`).  ``Result.stop_reason`` names the rule.  Cells thinner than
        ``material.grain_diameter`` count for none of them.  With ``False`` the run goes on to ``t_end`` and
        still reports ``deposition_time``, ``rest_time`` and ``moving_fraction``.
    h_dry : depth (m) below which a cell keeps its mass but has no velocity; default 1e-6 of the deepest release.
    save_times : times (s) at which to keep a copy of the depth field (``Result.snapshots``).
    gauges : (x, y) points; the depth of the nearest cell is recorded every step (``Result.gauge_depth``).
    track_maxima : keep maximum depth and speed and the arrival time per cell (skipped, and None, if False).  The
        speed counts while a cell is deeper than ``arrival_depth``: thinner films are no flow yet (and a sheet's
        numerical remnant keeps its speed after the sheet has left, :mod:`solver.health`).
    arrival_depth : depth (m) that counts as arrival; default 1e-3 of the deepest release.
    pore_pressure : :class:`~solver.pore_pressure.PorePressure` to let λ evolve (hydrostatic before release, a
        ramp to ``material.lambda0``, then advection and diffusive relaxation).  Without it, or for a dry
        material (λ0 = 0 and no fluid), λ stays the constant ``material.lambda0`` and none of that code runs.
        With it, the fixed-point rest rule is only applied after the ramp (a rising λ can remobilise a pile).
        A :class:`~solver.dilatancy.Dilatancy` runs the dilatancy model instead (solid fraction and basal pore
        pressure carried with the flow, D-Claw's source step and momentum equations with κ = 1; the material gives
        φ_bed, ρ_f and the viscosity): ``Result.lam`` is then p_b / (ρ g_z h), ``Result.solid_fraction`` holds m
        and ``Result.volume_dilated`` the volume dilation added.
    deposit_threshold : thickness (m) of the isopach whose footprint the deposition rule watches; default 1e-2 of
        the deepest release.
    deposit_ke_fraction, deposit_window : the deposition rule: kinetic energy below this fraction of its peak and
        the footprint's limits unchanged to the cell for ``deposit_window`` s; default 50 cell crossings of the
        release's gravity wave, ``50 dx / sqrt(g_z h0_max)``.  See ``docs/deposition.md``.
    max_wall_time : wall-clock seconds after which the run ends with ``stop_reason = "wall_time"`` (None: no limit).
    progress : called as ``progress(t)`` after every step (a progress bar over simulated time; None: nothing).
    check : after every step, check that the state is finite, no depth is negative, no cell is faster than the
        scene's kinematic bound and the step has not collapsed, and at the end that the volume balances
        (:mod:`solver.health`); a failed check raises :class:`~solver.health.InstabilityError` naming the check,
        the step, the time and the cell.
    split : second order only: dimensionally split steps (an x sweep and a y sweep, alternating in order, each with
        its own Courant number, :class:`~solver.steppers.SecondOrder`) instead of the unsplit step whose time step
        sums the two directions' wave speeds; about half the steps on a 2-D flow (``docs/benchmarks.md``).  No
        effect on a 1-D grid.
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a solver.Scene, got {type(scene).__name__}")
    if not isinstance(material, Material):
        raise ValueError(f"material must be a solver.Material, got {type(material).__name__}")
    if pore_pressure is not None and not isinstance(pore_pressure, (PorePressure, Dilatancy)):
        raise ValueError(f"pore_pressure must be a solver.PorePressure, a solver.Dilatancy or None, got "
                         f"{type(pore_pressure).__name__}")
    t_end = _number("t_end", t_end)
    _check("t_end", t_end, 0.0, math.inf, hi_open=True)
    _check("cfl", cfl, 0.0, 1.0)
    if isinstance(max_steps, bool) or not isinstance(max_steps, numbers.Integral) or max_steps < 1:
        raise ValueError(f"max_steps must be an integer >= 1, got {max_steps!r}")
    if arrival_depth is not None:
        _check("arrival_depth", arrival_depth, 0.0, math.inf, hi_open=True)
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    if not isinstance(split, (bool, np.bool_)):
        raise ValueError(f"split must be True or False, got {split!r}")
    if split and order != 2:
        raise ValueError("split = True needs order = 2: the first-order scheme is unsplit")
    _check("rest_ke_fraction", rest_ke_fraction, 0.0, 1.0, hi_open=True)
    _check("rest_duration", rest_duration, 0.0, math.inf, lo_open=False, hi_open=True)
    if max_wall_time is not None:
        _check("max_wall_time", max_wall_time, 0.0, math.inf, hi_open=True)
    _check("deposit_ke_fraction", deposit_ke_fraction, 0.0, 1.0, hi_open=True)
    try:
        save_times = np.sort(np.asarray(save_times, dtype=float).ravel())
    except (TypeError, ValueError):
        raise ValueError(f"save_times must be times in seconds, got {save_times!r}") from None
    if save_times.size and (not np.all(np.isfinite(save_times)) or save_times[0] < 0.0):
        raise ValueError("save_times must be finite times >= 0 s")
    save_times = save_times[save_times <= t_end]

    terrain = scene.terrain
    ny, nx = terrain.shape
    gauges = check_gauges(gauges, terrain)
    hmax = float(scene.depth.max())
    if deposit_threshold is None:
        deposit_threshold = 1e-2 * hmax
    _check("deposit_threshold", deposit_threshold, 0.0, math.inf, hi_open=True)
    if deposit_window is None:
        gz = float(terrain.aux[GZ].max())
        deposit_window = 50.0 * min(terrain.dx, terrain.dy if ny > 1 else terrain.dx) / math.sqrt(
            max(gz * hmax, 1e-300))
    _check("deposit_window", deposit_window, 0.0, math.inf, hi_open=True)
    pore = pore_pressure_process(pore_pressure, material, (ny, nx))
    dilatant = isinstance(pore_pressure, Dilatancy)
    if dilatant:
        material = pore_pressure.kernel_material(material)
    setup = make_setup(scene, material, order, h_dry, tracer=pore.tracer, transverse=False if dilatant else None,
                       split=split, lam_fixed=pore.name is None and not dilatant)
    state = initial_state(scene, material, setup)
    pore.start(state)
    stepper = make_stepper(setup, state, cfl, keep_mass_flux=pore.keep_mass_flux)
    q = state.q
    if arrival_depth is None:
        arrival_depth = 1e-3 * hmax
    area = terrain.cell_area
    mass0 = float(np.sum(q[H] * area))

    maxima = Maxima(q, max(setup.h_dry, arrival_depth), arrival_depth) if track_maxima else None
    snapshots = Snapshots(q, save_times)
    gauge_rec = Gauges(q, [terrain.cell_index(*p) for p in gauges], pore.lambda_of(state))
    recorders = [r for r in (maxima, gauge_rec if gauge_rec.cells else None) if r is not None]
    deposition = Deposition(deposit_ke_fraction, deposit_window)
    rules = [AtRest(after=pore.rest_after), KineticEnergy(rest_ke_fraction, rest_duration)] if stop_at_rest else []
    history_t, history_moving, history_ke, history_snout = [], [], [], []
    last_moving = 0.0
    moving_now = True

    drain = Drain(scene, area)
    d = min(terrain.dx, terrain.dy) if ny > 1 else terrain.dx
    dt_fall = fall_limit(setup, d, 1.0 if (pore.name is not None or dilatant) else material.lambda0, float(cfl))
    speed0 = 0.0
    if scene.velocity is not None:
        speed0 = float(np.max(np.hypot(*np.broadcast_arrays(*scene.velocity))))
    bound = speed_bound(terrain, scene.depth, setup.k_pass, speed0)
    health = Health(terrain, bound, d, hmax, setup.k_pass, float(cfl), setup.h_dry, setup.h_tol) if check else None

    def footprint():
        """Index limits of the cells thicker than the deposit threshold (None: none are)."""
        j0, j1, i0, i1 = box
        limits = active_box(np.asarray(q[H, j0:j1, i0:i1] > deposit_threshold, dtype=float), 0)
        return None if limits is None else (j0 + limits[0], j0 + limits[1], i0 + limits[2], i0 + limits[3])

    t = 0.0
    steps = 0
    cell_updates = 0
    outflow = 0.0
    clipped = 0.0
    reason = "t_end"
    wall0 = _time.perf_counter()
    box = active_box(q[H], setup.margin)
    if box is None:
        reason = "no_mass"
    while box is not None and t < t_end:
        if steps >= max_steps:
            reason = "max_steps"
            break
        if max_wall_time is not None and _time.perf_counter() - wall0 > max_wall_time:
            reason = "wall_time"
            break
        t_stop = min(snapshots.next_time(), t_end)
        left = t_stop - t
        try:
            dt, out_step = stepper.step(box, min(left, dt_fall))
        except FloatingPointError as exc:       # the halvings of a step whose depth stayed negative
            raise InstabilityError("positivity", steps + 1, t, detail=str(exc)) from None
        cell_updates += stepper.stages * (box[1] - box[0]) * (box[3] - box[2])
        outflow += out_step
        st = stepper.stats[box[0]:box[1]]
        clipped += float(st[:, ST_CLIPPED].sum())
        t_new = t + dt
        for target in (snapshots.next_time(), t_end):   # land exactly on the times asked for
            if math.isfinite(target) and abs(t_new - target) <= 1e-12 * max(1.0, target):
                t_new = target
        pore.after_step(state, setup, t, t_new, box, stepper)
        outflow += drain.absorb(q)
        t = t_new
        steps += 1
        if health is not None:
            health.after_step(q, box, steps, t, dt, left)
        if progress is not None:
            progress(t)
        for rec in recorders:
            rec.record(q, t, box)
        snapshots.record(q, t, box)
        moving_now = bool(st[:, ST_MOVING].any())
        if moving_now:
            last_moving = t
        report = StepReport(t=t, dt=dt, moving=moving_now, changed=bool(st[:, ST_CHANGED].any()),
                            kinetic_energy=float(st[:, ST_KE].sum()), footprint=footprint)
        volume = float(st[:, ST_MOVING_VOL].sum())
        history_t.append(t)
        history_moving.append(volume / (mass0 - outflow) if mass0 > outflow else 0.0)
        history_ke.append(report.kinetic_energy)
        history_snout.append(pore.snout_share)
        deposited = deposition.check(report)
        stop = next((r for r in (rule.check(report) for rule in rules) if r is not None), None)
        if stop is None and stop_at_rest and deposited is not None:
            stop = deposited
        if stop is not None:
            reason = stop
            break
        box = box_after_step(stepper.stats, box, (ny, nx), setup.margin)
        if box is None:
            reason = "no_mass"
    wall = _time.perf_counter() - wall0
    if reason == "at_rest":
        deposition.at_rest(last_moving)

    h = q[H].copy()
    with np.errstate(invalid="ignore", divide="ignore"):
        wet = h > setup.h_dry
        u = np.where(wet, q[HU] / np.where(wet, h, 1.0), 0.0)
        v = np.where(wet, q[HV] / np.where(wet, h, 1.0), 0.0)
    result = Result(
        depth=h, u=u, v=v, time=t, steps=steps, cell_updates=int(cell_updates), stop_reason=reason,
        max_depth=maxima.max_depth if maxima else None, max_speed=maxima.max_speed if maxima else None,
        arrival_time=maxima.arrival_time if maxima else None, mass_initial=mass0,
        mass_final=float(np.sum(h * area)), mass_outflow=outflow, wall_time=wall,
        positivity_retries=stepper.positivity_retries, cfl_retries=stepper.cfl_retries, mass_clipped=clipped,
        volume_dilated=float(pore.volume_change),
        solid_fraction=pore.m.copy() if dilatant else None,
        snapshot_times=np.asarray(snapshots.times),
        snapshots=np.asarray(snapshots.depths) if snapshots.depths else None,
        gauge_times=np.asarray(gauge_rec.times),
        gauge_depth=np.asarray(gauge_rec.depths) if gauge_rec.cells else None, gauge_cells=gauge_rec.cells,
        gauge_lambda=np.asarray(gauge_rec.lams) if gauge_rec.cells else None,
        lam=pore.lambda_of(state).copy(), lam_at_rest=pore.lam_at_rest, deposition_time=deposition.time,
        rest_time=last_moving if not moving_now else math.nan,
        speed_bound=bound,
        moving_fraction=history_moving[-1] if history_moving else 0.0,
        history_time=np.asarray(history_t), history_moving=np.asarray(history_moving),
        history_ke=np.asarray(history_ke), history_snout=np.asarray(history_snout),
        settings=dict(order=order, split=setup.split, cfl=cfl, h_dry=setup.h_dry, arrival_depth=arrival_depth,
                      rest_ke_fraction=rest_ke_fraction, rest_duration=rest_duration, t_end=t_end,
                      deposit_threshold=float(deposit_threshold), deposit_ke_fraction=float(deposit_ke_fraction),
                      deposit_window=float(deposit_window), grain_diameter=material.grain_diameter,
                      curvature=setup.curvature, transverse=setup.transverse, y_sweep=setup.do_y,
                      pore_pressure=pore.name is not None, pore_model=pore.name),
    )
    if health is not None:
        Health.at_end(result.mass_error, steps, t)
    return result
