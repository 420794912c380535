"""Steppers: one time step of a scheme over the active box, each with its own time-step policy.

With ``rate = max_faces(|S| L/A)_x + max_faces(|S| L/A)_y`` of the state a step starts from (``physics.md``
sec. 6), the time step is ``dt = cfl / rate``: the paper's ``max(|v| + c) dt / dx = cfl`` on a 1-D grid and, in
2-D, the sum over the two directions that keeps the unsplit first-order update positive.

* :class:`FirstOrder` (:mod:`solver.row_sweep`) computes fluxes and update in one sweep, so it takes dt from the
  rate of the previous step's state and gets this step's rate back: a step whose own Courant number
  ``dt rate`` came out above ``CFL_MAX`` is redone at ``cfl / rate`` (Clawpack's ``cfl_desired`` / ``cfl_max``
  policy), so every accepted step satisfies the positivity bound.
* :class:`SecondOrder` (:mod:`solver.muscl`) computes the fluxes first and takes exactly that dt.

A third bound caps dt in both (:func:`fall_limit`): ``a dt^2 / 2 <= cfl d`` with ``a`` the largest acceleration
gravity minus the least basal friction can give a cell.  The wave speed of a thin film at rest is near zero, so
its CFL step is long (the whole run for a 1e-6 m film), and the explicit source then gives it ``a dt`` in one
step: 180 m/s after one step of 20 s on a 4.8 m scene, where free fall down the whole scene reaches 11 m/s.  With
the cap no cell gains speed in a step faster than it could by falling a cell.

Either retries a step with half the time step if its update would make a depth negative (a wave-speed estimate
that was too low).  The public API: :meth:`advance` (one trial step of a given length into the stepper's
output, the state untouched), :meth:`accept` (make it the state), :meth:`step` (the policy: choose dt, advance,
redo, accept).  After a step, :attr:`stats` holds the per-row statistics (``ST_*`` of :mod:`solver.state`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .box import copy_box, copy_rows
from .muscl import cell_coefficients, update, x_fluxes, x_holds, y_fluxes, y_holds
from .plan import Setup, State
from .row_sweep import UPTO_ALL, n_strips, pack_static, step_rows
from .state import (DIST, FH, GX, GY, GZ, INVA, LEN, NFLUX, NPRIM, NSTAT, PAREA, PGBED, PGX, PGY, PGZ, PIDX, PIDY,
                    PINVA, PWALL, PWX, PWY, ST_HMIN, ST_OUT, ST_RATE_X)

CFL_MAX = 1.0   # a first-order step whose own Courant number came out above this is redone
MAX_HALVINGS = 40


class _Stepper:
    """What both steppers hold: the run's setup and state, the output :attr:`qn` of a trial step, its per-row
    statistics, and the counts of redone steps."""

    def __init__(self, setup: Setup, state: State, cfl: float = 0.8, keep_mass_flux: bool = False):
        ny, nx = setup.shape
        self.setup, self.state, self.cfl = setup, state, cfl
        self.qn = state.q.copy()
        # the mass flux h v_n through every x face (mfx[j, f]) and y face (mfy[f, i]) of the last step, for a
        # process that carries fields of its own with the flow (solver.dilatancy); (1, 1) when nobody asks
        self.keep_mass_flux = bool(keep_mass_flux)
        self.mfx = np.zeros((ny, nx + 1) if keep_mass_flux else (1, 1))
        self.mfy = np.zeros((ny + 1, nx) if keep_mass_flux else (1, 1))
        self.stats = np.zeros((ny, NSTAT))
        self.rate_y = np.zeros(ny + 1)
        self.cfl_retries = 0            # steps redone because their Courant number came out above CFL_MAX
        self.positivity_retries = 0     # steps retried at half dt because a depth went negative

    def accept(self, box, dt: float) -> None:
        """Make the trial step the state."""
        j0, j1, i0, i1 = box
        copy_box(self.qn, self.state.q, j0, j1, i0, i1, self.setup.fields)
        self.state.dt_prev = dt


class FirstOrder(_Stepper):
    """The paper's first-order Godunov step with sources, by the row sweep."""

    stages = 1

    def __init__(self, setup: Setup, state: State, cfl: float = 0.8, keep_mass_flux: bool = False):
        super().__init__(setup, state, cfl, keep_mass_flux)
        ny, nx = setup.shape
        self.static = pack_static(setup.aux, setup.fx, setup.fy, setup.wall)
        self.stats_t = np.zeros((n_strips(nx), ny, NSTAT))
        self.rate_y_t = np.zeros((n_strips(nx), ny + 1))
        # kap_next starts as the state's k, since a step writes it only where it steps (as it writes qn)
        self.kap_next = state.kap.copy() if setup.k_strain > 0.0 else np.ones((1, 1))
        self.cols = np.zeros((ny, 2), np.int64)       # the columns each row of the last step stepped
        self.rate_prev = None

    def advance(self, box, dt: float, upto: int = UPTO_ALL):
        """One step of length dt from the state into :attr:`qn`; returns ``(outflow volume, positivity ok,
        rate of the state)``.  ``dt = 0`` computes only the rate.  ``upto`` cuts every row of the step after a
        stage (:mod:`solver.row_sweep`'s ``UPTO_*``), to time the stages: the result is then not a step."""
        s, q, p = self.setup, self.state, self
        j0, j1, i0, i1 = box
        step_rows(q.q, p.qn, q.lam, q.kap, p.kap_next, p.static, s.k_act, s.k_pass, s.mode, s.tanphi,
                  s.sin_phi_int, s.visc, s.turb, s.h_dry, s.h_tol, s.h_film, s.open_x[0], s.open_x[1], s.open_y[0],
                  s.open_y[1], s.do_y, s.curvature, s.transverse, s.tracer, s.k_strain, q.dt_prev, dt, j0, j1, i0, i1,
                  numba.get_num_threads(), p.stats_t, p.rate_y_t, p.stats, p.rate_y, p.keep_mass_flux, p.mfx, p.mfy,
                  p.cols, upto)
        st = p.stats[j0:j1]
        rate = float(st[:, ST_RATE_X].max()) + (float(p.rate_y[j0:j1 + 1].max()) if s.do_y else 0.0)
        return dt * float(st[:, ST_OUT].sum()), float(st[:, ST_HMIN].min()) >= 0.0, rate

    def rate(self, box) -> float:
        """``max(|S| L/A)_x + max(|S| L/A)_y`` of the state."""
        return self.advance(box, 0.0)[2]

    def accept(self, box, dt: float) -> None:
        """Make the trial step the state, with the k it relaxed to when k follows a mobilisation strain: only the
        columns each row stepped, since the step changed nothing else (:func:`solver.row_sweep.step_rows`)."""
        j0, j1 = box[0], box[1]
        copy_rows(self.qn, self.state.q, self.cols, j0, j1, self.setup.fields)
        if self.setup.k_strain > 0.0:
            copy_rows(self.kap_next[None], self.state.kap[None], self.cols, j0, j1, 1)
        self.state.dt_prev = dt

    def step(self, box, dt_limit: float):
        """Choose dt (at most ``dt_limit``), advance, redo or halve as needed, accept; returns (dt, outflow)."""
        if self.rate_prev is None:
            self.rate_prev = self.rate(box)
        dt = min(self.cfl / self.rate_prev if self.rate_prev > 0.0 else dt_limit, dt_limit)
        for _ in range(MAX_HALVINGS + 1):     # at most one redo for the CFL bound, then the halvings
            out, ok, rate = self.advance(box, dt)
            if dt * rate > CFL_MAX:
                self.cfl_retries += 1
                dt = min(self.cfl / rate, dt_limit)
            elif ok:
                break
            else:
                self.positivity_retries += 1
                dt *= 0.5
        else:
            raise FloatingPointError(f"depth stayed negative after {MAX_HALVINGS} halvings of the time step")
        self.rate_prev = rate
        self.accept(box, dt)
        return dt, out


def fall_limit(setup: Setup, d: float, lam_max: float, cfl: float) -> float:
    """The longest step (s) over which gravity, less the least basal friction, moves a cell from rest by at most
    ``cfl`` cells: ``sqrt(2 cfl d / a)`` with ``d`` the smaller cell size and ``a = max(0, |g_bed| - (1 - lam_max)
    tan(phi_bed) g_z)`` over the cells that are not walls (infinite where no cell can accelerate).  ``lam_max`` is
    the largest basal pore-pressure ratio the run can reach (1 where it evolves)."""
    aux = setup.aux
    gb = np.hypot(aux[GX], aux[GY])
    a = gb - (1.0 - lam_max) * setup.tanphi * aux[GZ]
    a = a[(setup.wall == 0) & np.isfinite(a)]
    a_max = float(a.max()) if a.size else 0.0
    if not a_max > 0.0:
        return math.inf
    return math.sqrt(2.0 * cfl * d / a_max)


class SecondOrder(_Stepper):
    """Second order, by one of two steps; sources after the last stage or sweep.

    Unsplit (the default): MUSCL-minmod face states with Heun's two-stage Runge-Kutta step, both directions'
    fluxes in each stage, ``dt = cfl / (rate_x + rate_y)``.  Heun with minmod is TVD only up to a Courant number of
    1/2 per direction, which the summed rate keeps.

    Split (``setup.split``): MUSCL-Hancock sweeps, one per direction (Toro 2009, sec. 14.4 and 16.3): the face
    states are the MC-limited reconstruction advanced half a step by the 1-D equations along the sweep
    (:func:`solver.faces.face_flux` with ``nu``), one flux pass and one update a sweep; in 2-D an x sweep and a y
    sweep, their order alternating from step to step (Strang 1968).  Each sweep is TVD up to a Courant number of 1
    in its own direction, so ``dt = cfl / max(rate_x, rate_y)``: about half the steps of the unsplit step on a
    flow that moves along both axes, each cheaper (a Hancock pass over each direction's faces, against Heun's two
    passes over both).  k and kg are decided once, from the state the step starts from, and kept by both sweeps,
    so that x and y see the same lateral stress.  The faces held by the static Coulomb hold are decided for both
    directions from that state too (the second sweep's by :meth:`_holds`, which computes no flux) and kept
    through the step, so a state at rest that friction holds stays a fixed point.  Each direction's rate is
    estimated by the last sweep that ran in it; a step whose sweeps came out above ``CFL_MAX`` is redone at
    ``cfl`` over the larger rate.
    """

    stages = 2

    def __init__(self, setup: Setup, state: State, cfl: float = 0.8, keep_mass_flux: bool = False):
        super().__init__(setup, state, cfl, keep_mass_flux)
        ny, nx = setup.shape
        self.split = bool(setup.split)
        if self.split:
            self.stages = 1     # a split step takes each cell through one update of the scheme, as first order does
        self.x_first = True
        self.sweep_rate = None          # split: the rates of the last x and y sweeps, the next step's estimates
        self.qs = state.q.copy()
        self.q1 = state.q.copy() if self.split and setup.do_y else None
        self.vel = np.zeros((2, ny, nx))
        self.P = np.zeros((ny, NPRIM, nx))
        # the static rows of the packed cells, which the vector pass over faces reads beside the stage's own
        self.P[:, PWALL, :] = setup.wall != 0
        self.P[:, PINVA, :] = setup.aux[INVA]
        self.P[:, PGX, :] = setup.aux[GX]
        self.P[:, PGY, :] = setup.aux[GY]
        self.P[:, PGZ, :] = setup.aux[GZ]
        self.P[:, PAREA, :] = 1.0 / setup.aux[INVA]
        self.P[:, PIDX, :] = 1.0 / (setup.fx[DIST, :, :-1] + setup.fx[DIST, :, 1:])
        self.P[:, PIDY, :] = 1.0 / (setup.fy[DIST, :-1, :] + setup.fy[DIST, 1:, :])
        self.P[:, PGBED, :] = np.hypot(setup.aux[GX], setup.aux[GY])
        self.P[:, PWX, :] = 0.5 * (setup.fx[DIST, :, :-1] + setup.fx[DIST, :, 1:])
        self.P[:, PWY, :] = 0.5 * (setup.fy[DIST, :-1, :] + setup.fy[DIST, 1:, :])
        self.kg = np.zeros((ny, nx))
        self.F = np.zeros((ny, NFLUX, nx + 1))
        self.G = np.zeros((ny + 1, NFLUX, nx))
        self.held_x = np.zeros((ny, nx + 1), np.uint8)
        self.held_y = np.zeros((ny + 1, nx), np.uint8)
        self.rate_x = np.zeros(ny)

    def fluxes(self, q: np.ndarray, box, reuse_held: bool = False, relax_k: bool = True, x: bool = True,
               y: bool = True, half_dt: float = 0.0, coefficients: bool = True):
        """Coefficients and fluxes of the stage state ``q`` (through the x faces if ``x``, the y faces if ``y``
        and the grid is 2-D); returns the rates ``(rate_x, rate_y)`` (0 for a direction left out).
        ``reuse_held``: keep the faces held at the start of the step; ``relax_k``: let k relax with strain over
        the last step; ``half_dt``: the face states, as :func:`solver.muscl.x_fluxes` (0 MUSCL, > 0 MUSCL-Hancock,
        < 0 first order); ``coefficients``: False where those of ``q`` are already in place."""
        s, p = self.setup, self
        j0, j1, i0, i1 = box
        if coefficients:
            self.coefficients(q, box, self.state.dt_prev if relax_k and not reuse_held else 0.0)
        rx = ry = 0.0
        if x:
            x_fluxes(q, p.vel, p.kg, self.state.lam, s.aux, s.fx, s.wall, s.tanphi, s.h_dry, s.open_x[0],
                     s.open_x[1], reuse_held, j0, j1, i0, i1, p.held_x, p.F, p.rate_x, half_dt, p.P)
            rx = float(p.rate_x[j0:j1].max())
        if y and s.do_y:
            y_fluxes(q, p.vel, p.kg, self.state.lam, s.aux, s.fy, s.wall, s.tanphi, s.h_dry, s.open_y[0],
                     s.open_y[1], reuse_held, j0, j1, i0, i1, p.held_y, p.G, p.rate_y, half_dt, p.P)
            ry = float(p.rate_y[j0:j1 + 1].max())
        return rx, ry

    def coefficients(self, q: np.ndarray, box, dt_prev: float = 0.0, keep_k: bool = False) -> None:
        """Velocities, k, kg and the packed primitives of ``q`` (:func:`solver.muscl.cell_coefficients`; k relaxes
        with strain over ``dt_prev``; ``keep_k``: velocities and primitives only)."""
        s, p = self.setup, self
        j0, j1, i0, i1 = box
        cell_coefficients(q, s.aux, self.state.lam, s.k_act, s.k_pass, s.mode, s.h_dry, j0, j1, i0, i1,
                          self.state.kap, p.kg, p.vel, p.P, s.k_strain, dt_prev, keep_k)

    def _holds(self, q: np.ndarray, box, x: bool) -> None:
        """The holds of the x faces (``x``) or the y faces of ``q``, its coefficients in place, as the first-order
        step decides them (:func:`solver.muscl.x_holds`), without their fluxes."""
        s, p = self.setup, self
        j0, j1, i0, i1 = box
        if x:
            x_holds(q, p.vel, p.kg, self.state.lam, s.aux, s.fx, s.wall, s.tanphi, s.h_dry, j0, j1, i0, i1, p.held_x,
                    p.P)
        else:
            y_holds(q, p.vel, p.kg, self.state.lam, s.aux, s.fy, s.wall, s.tanphi, s.h_dry, j0, j1, i0, i1, p.held_y,
                    p.P)

    def _edge_outflow(self, box, x: bool = True, y: bool = True) -> float:
        """Volume flux (m^3/s) leaving through open domain edges, from the fluxes now in F (if ``x``) and G (if
        ``y``)."""
        s, p = self.setup, self
        j0, j1, i0, i1 = box
        ny, nx = s.shape
        out = 0.0
        if x and s.open_x[0] and i0 == 0:
            out -= float(np.dot(s.fx[LEN, j0:j1, 0], p.F[j0:j1, FH, 0]))
        if x and s.open_x[1] and i1 == nx:
            out += float(np.dot(s.fx[LEN, j0:j1, nx], p.F[j0:j1, FH, nx]))
        if y and s.do_y:
            if s.open_y[0] and j0 == 0:
                out -= float(np.dot(s.fy[LEN, 0, i0:i1], p.G[0, FH, i0:i1]))
            if s.open_y[1] and j1 == ny:
                out += float(np.dot(s.fy[LEN, ny, i0:i1], p.G[ny, FH, i0:i1]))
        return out

    def _update(self, q0, qs, qn, a, dt, box, sources: bool, x: bool = True, y: bool = True) -> bool:
        s, p = self.setup, self
        j0, j1, i0, i1 = box
        update(q0, qs, qn, self.state.q, a, dt, p.F, p.G, s.aux, s.fx, s.fy, self.state.lam,
               self.state.kap, p.kg, p.P, s.tanphi, s.sin_phi_int, s.visc, s.turb, s.h_dry, s.h_tol, s.h_film,
               sources, s.do_y, s.curvature, s.transverse, s.tracer, max(1.0, s.k_pass), j0, j1, i0, i1, p.stats,
               x, y)
        return float(p.stats[j0:j1, ST_HMIN].min()) >= 0.0

    def _heun(self, box, dt: float):
        """Heun's unsplit step of length dt from the state into :attr:`qn`, the state's fluxes already in F and G;
        returns ``(outflow volume, positivity ok)``."""
        q = self.state.q
        out = 0.5 * dt * self._edge_outflow(box)
        if not self._update(q, q, self.qs, 0.0, dt, box, False):
            return 0.0, False
        if self.keep_mass_flux:
            self._keep_mass_flux(box, 0.0)
        self.fluxes(self.qs, box, reuse_held=True)
        if self.keep_mass_flux:
            self._keep_mass_flux(box, 1.0)
        out += 0.5 * dt * self._edge_outflow(box)
        return out, self._update(q, self.qs, self.qn, 0.5, dt, box, True)

    def _sweep(self, q0, qn, dt: float, box, x: bool, sources: bool, coefficients: bool = True,
               decide: bool = False):
        """One MUSCL-Hancock sweep of length dt from ``q0`` into ``qn`` along x (``x``) or y: ``coefficients``
        False where the velocities of q0 are in place (k and kg are the step's in any case), ``decide`` to decide
        its faces' holds (else keep them); returns ``(outflow volume, positivity ok, rate of its faces)``."""
        if coefficients:
            self.coefficients(q0, box, keep_k=True)
        rate = max(self.fluxes(q0, box, reuse_held=not decide, x=x, y=not x, half_dt=0.5 * dt,
                               coefficients=False))
        self.sweep_rate[0 if x else 1] = rate
        if self.keep_mass_flux:
            self._keep_mass_flux(box, 0.0, x, not x, whole=True)
        out = dt * self._edge_outflow(box, x, not x)
        return out, self._update(q0, q0, qn, 0.0, dt, box, sources, x, not x), rate

    def advance(self, box, dt: float, fluxes_known: bool = False):
        """One step of length dt from the state into :attr:`qn`; returns ``(outflow volume, positivity ok,
        rate)``.  Unsplit: the rate of the state (nan if ``fluxes_known``: :meth:`fluxes` of the state has just
        run, k already moved).  Split: the larger rate of the sweeps' faces (each direction's in
        :attr:`sweep_rate`); ``fluxes_known``: the state's coefficients are in place and the first sweep decides
        its holds (the first try of a step)."""
        q = self.state.q
        if not self.split:
            rate = math.nan
            if not fluxes_known:
                rate = sum(self.fluxes(q, box, relax_k=False))
            out, ok = self._heun(box, dt)
            return out, ok, rate
        first = fluxes_known
        if not self.setup.do_y:
            return self._sweep(q, self.qn, dt, box, True, True, not first, first)
        x1 = self.x_first
        out1, ok, rate1 = self._sweep(q, self.q1, dt, box, x1, False, not first, first)
        if not ok:
            return 0.0, False, rate1
        out2, ok, rate2 = self._sweep(self.q1, self.qn, dt, box, not x1, True)
        return out1 + out2, ok, max(rate1, rate2)

    def _keep_mass_flux(self, box, stage: float, x: bool = True, y: bool = True, whole: bool = False) -> None:
        """The step's mass flux: Heun's is the mean of its two stages' (store half of stage 1's, then add half of
        stage 2's); a sweep's (``whole``) is its one flux, for its direction (``x``, ``y``)."""
        j0, j1, i0, i1 = box
        p = self
        do_y = self.setup.do_y and y
        w = 1.0 if whole else 0.5
        if stage == 0.0:
            if x:
                p.mfx[j0:j1, i0:i1 + 1] = w * p.F[j0:j1, FH, i0:i1 + 1]
            if y:
                p.mfy[j0:j1 + 1, i0:i1] = w * p.G[j0:j1 + 1, FH, i0:i1] if do_y else 0.0
        else:
            if x:
                p.mfx[j0:j1, i0:i1 + 1] += 0.5 * p.F[j0:j1, FH, i0:i1 + 1]
            if do_y:
                p.mfy[j0:j1 + 1, i0:i1] += 0.5 * p.G[j0:j1 + 1, FH, i0:i1]

    def step(self, box, dt_limit: float):
        """Fluxes of the state, dt = cfl / rate (at most ``dt_limit``), the step, a redo if a split step came out
        above ``CFL_MAX``, halvings if a depth would go negative, accept; returns (dt, outflow)."""
        if self.split:
            rate = self._split_rate(box)
        else:
            rate = sum(self.fluxes(self.state.q, box))
        dt = min(self.cfl / rate if rate > 0.0 else dt_limit, dt_limit)
        known = True
        for _ in range(MAX_HALVINGS + 2):
            out, ok, rate2 = self.advance(box, dt, fluxes_known=known)
            known = False
            if self.split and ok and dt * rate2 > CFL_MAX:
                self.cfl_retries += 1
                rate = max(rate, rate2)
                dt = min(self.cfl / rate, dt_limit)
            elif ok:
                break
            else:
                self.positivity_retries += 1
                dt *= 0.5
        else:
            raise FloatingPointError(f"depth stayed negative after {MAX_HALVINGS} halvings of the time step")
        if self.split:
            self.x_first = not self.x_first
        self.accept(box, dt)
        return dt, out

    def _split_rate(self, box) -> float:
        """The state's coefficients (k relaxed over the last step, kept through the step by both sweeps) and the
        rate a split step starts from.  The second sweep's faces are held or not as the state at the step's start
        decides (:meth:`_holds`); the first sweep decides its own on the same state.  The rate of each direction
        is estimated by the last sweep that ran in it (a step that comes out above ``CFL_MAX`` is redone); the
        first step takes both from first-order fluxes of the state, which also decide both directions' holds."""
        q = self.state.q
        if self.sweep_rate is None:
            self.sweep_rate = [0.0, 0.0]
            return max(self.fluxes(q, box, half_dt=-1.0))
        self.coefficients(q, box, self.state.dt_prev)
        if self.setup.do_y:
            self._holds(q, box, not self.x_first)
        return max(self.sweep_rate)


def make_stepper(setup: Setup, state: State, cfl: float = 0.8, keep_mass_flux: bool = False):
    """The stepper of ``setup.order``; ``keep_mass_flux``: store every face's mass flux of the last step."""
    return (FirstOrder if setup.order == 1 else SecondOrder)(setup, state, cfl, keep_mass_flux)
