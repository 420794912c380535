"""Throughput benchmark: million cell updates per second of the numba solver against a plain NumPy twin.

    python -m studies.throughput [--sizes 64 128 256 512 1024 2048] [--steps 40] [--repeat 3] [--relief 0.2]
                                 [--earth-pressure switching|isotropic]

Scene: a fully wet square grid on a 35 deg plane (steeper than phi_bed = 29 deg, so a Coulomb block would slide),
dry DFE (lambda = 0), depth 5 cm with 20 % random relief (``--relief``), walls on all edges.  The relief's velocity
differences from cell to cell flip a switching k between active and passive by the sign of div v, and the lateral
pressure and transverse shear it scales hold part of the grid at rest: a few per cent at first order, most of it at
second order (``--earth-pressure isotropic``, k = 1: every stepper's grid slides).  The study prints the share of the
volume at rest at the end of each order's runs, since resting cells and held faces take other paths than moving
ones.  For each size it times ``--steps`` steps (at least 20 on grids above 256^2; median of ``--repeat`` runs, JIT
compile excluded by a warm-up run) of first order (solver.row_sweep) and second order (solver.muscl) with one thread
and with all threads (in pairs of runs back to back, and the median of the pairs' ratios), and the NumPy twin of the
first-order step (solver.reference) in the same process.  A second table gives, on a wet debris grid (one thread,
first order), the cost of each pore-pressure model: the run's rate with λ constant, with the paper's closure (snout
flags and relaxation, no ramp) and with the dilatancy model (solver.dilatancy: transport of hm and hλ by the step's
mass fluxes and the source step), and the model's own kernels timed alone, in ns per cell update.  A third table
sets the first-order rate beside an in-run yardstick, a bare first-order shallow-water HLL kernel written plainly in
numba (:func:`bare_hll_step`), timed on one and all threads in pairs as the solver is (:func:`bare_threads`), and
beside the two roofs: the machine's bandwidth (a NumPy copy) over the bytes a cell update must move
(:func:`bytes_per_update`), and its compute rate (a numba loop of fused multiply-adds, :func:`peak_flops`) over the
floating-point operations of a cell update, counted on the NumPy twin (:func:`ops_per_update`).  A line gives the
floor of a first-order face pass: the Riemann solver alone over a contiguous row (:func:`riemann_ns`).  A fourth
table gives where a first-order step's time goes: the step cut after each of its stages (:func:`stage_costs`).  A
line then gives what a 16x larger dry margin costs (the active box skips dry cells), and one the rates of a real
scene, the USGS flume (:func:`real_scene_rates`).  The rates are whole runs of ``simulate``: they include the first
step's extra sweep for its wave speeds, steps redone for the CFL bound and the copy of each new state.  Ratios are
computed within this run only; the host drifts 15-20 % between runs.  The study says whether it compiled the
first-order step or loaded it from numba's cache, since the two run different copies of the machine code
(:func:`kernel_origin`).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time

import numba
import numpy as np

from solver import Dilatancy, Material, PorePressure, Scene, Terrain, reference, simulate
from solver.plan import initial_state, make_setup
from solver.processes import pore_pressure_process
from solver.riemann import hllc_select, hllc_wet
from solver.row_sweep import UPTO_ALL, step_rows
from solver.steppers import make_stepper

from .experiments import DEBRIS, DILATANCY
from .experiments import DILATANCY_DEBRIS as DILATANT

# the debris of Table 1 with the paper's closure (no ramp: the snout flags and the relaxation run from the start),
# and D-Claw's debris with the dilatancy model (the USGS flume experiments' own); both move on the 35 deg plane
CLOSURE = PorePressure(ramp_time=0.0, drained_snouts=True)


# the depth's random relief from cell to cell (``--relief``), and k (``--earth-pressure``): by the sign of div v
# (the model), whose grid-scale differences flip k between active and passive from cell to cell and hold most of
# the second-order grid at rest at any relief from 0.005 to 0.2, or 1, with which every stepper's grid slides
RELIEF = 0.2
EARTH_PRESSURE = "switching"


def wet_scene(n: int, seed: int = 0) -> tuple[Scene, Material]:
    t = Terrain.plane(35.0, nx=n, ny=n, dx=0.01)
    rng = np.random.default_rng(seed)
    h0 = 0.05 * (1.0 + RELIEF * rng.uniform(-1, 1, size=(n, n)))
    return Scene(t, h0), Material(phi_bed=29.0, phi_int=40.0, earth_pressure=EARTH_PRESSURE)


def numba_rate(n, order, threads, steps, repeat, split: bool = False) -> float:
    """Cell updates per second of :func:`solver.simulate` on the wet debris grid: a first-order or split step
    counts one update a cell, an unsplit second-order step two (its two Heun stages)."""
    return _timed(n, order, threads, steps, repeat, split)[0]


def _timed(n, order, threads, steps, repeat, split: bool = False) -> tuple[float, float]:
    """(rate, share of the volume at rest at the end): resting cells and held faces take other paths than moving
    ones, so the rate is only comparable between runs whose grids are as much at rest."""
    scene, mat = wet_scene(n)
    runs = [_run_rate(scene, mat, order, threads, steps, split) for _ in range(repeat)]
    return float(np.median([r for r, _ in runs])), runs[-1][1]


def _run_rate(scene, mat, order, threads, steps, split) -> tuple[float, float]:
    """(cell updates per second, share of the volume at rest at the end) of one run on ``threads`` threads."""
    numba.set_num_threads(threads)
    r = simulate(scene, mat, t_end=1e9, order=order, stop_at_rest=False, max_steps=steps, track_maxima=False,
                 split=split)
    return r.cell_updates / r.wall_time, 1.0 - r.moving_fraction


def paired_threads(n, order, threads, steps, repeat, split: bool = False) -> tuple[float, float, float, float]:
    """(rate on one thread, rate on ``threads``, their ratio, share at rest on one thread): ``repeat`` pairs of
    runs, one thread then ``threads``, back to back, so that the host's drift over minutes moves both alike; the
    ratio is the median of the pairs' ratios, the rates the medians of each."""
    scene, mat = wet_scene(n)
    pairs = [(_run_rate(scene, mat, order, 1, steps, split), _run_rate(scene, mat, order, threads, steps, split))
             for _ in range(repeat)]
    one, many = [a[0] for a, _ in pairs], [b[0] for _, b in pairs]
    return (float(np.median(one)), float(np.median(many)), float(np.median(np.divide(many, one))),
            pairs[-1][0][1])


def model_rate(n, material, model, steps, repeat) -> float:
    """Whole-run rate, one thread, first order, of ``material`` with the pore-pressure ``model`` (None: λ constant)."""
    numba.set_num_threads(1)
    scene = wet_scene(n)[0]
    rates = []
    for _ in range(repeat):
        r = simulate(scene, material, t_end=1e9, stop_at_rest=False, max_steps=steps, track_maxima=False,
                     pore_pressure=model)
        rates.append(r.cell_updates / r.wall_time)
    return float(np.median(rates))


def process_ns(n, material, model, calls, repeat) -> float:
    """ns per cell of the model's own kernels between two steps (one thread), timed alone over the whole grid."""
    numba.set_num_threads(1)
    scene = wet_scene(n)[0]
    if isinstance(model, Dilatancy):
        material = model.kernel_material(material)
    pore = pore_pressure_process(model, material, scene.terrain.shape)
    setup = make_setup(scene, material, 1, tracer=pore.tracer)
    state = initial_state(scene, material, setup)
    pore.start(state)
    stepper = make_stepper(setup, state, keep_mass_flux=pore.keep_mass_flux)
    box = (0, n, 0, n)
    dt, _ = stepper.step(box, 1e9)
    pore.after_step(state, setup, 0.0, dt, box, stepper)        # compile or load outside the timing
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for k in range(calls):
            pore.after_step(state, setup, dt * (k + 1), dt * (k + 2), box, stepper)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) / (calls * n * n) * 1e9


# what solver.row_sweep's step runs, in order (its UPTO_GATHER .. UPTO_ALL); stage_costs times a step cut after each
STAGES = ("gather the primitives", "k_ap and the wave coefficients", "y faces", "x faces",
          "update: flux balance, sources", "statistics, copy-out")
assert len(STAGES) == UPTO_ALL


def stage_costs(n, calls, repeat) -> list[float]:
    """ns per cell of a first-order step of the wet grid (one thread, after 20 steps) cut after each of its
    stages (``upto`` of :func:`solver.row_sweep.step_rows`, 1 .. len(STAGES)), median of ``repeat`` rounds of
    ``calls`` calls of each cut, the cuts interleaved.  A cut step's output is not a state and is never accepted.
    The differences between successive cuts are what each stage costs; a face stage includes its scalar pass."""
    numba.set_num_threads(1)
    scene, mat = wet_scene(n)
    setup = make_setup(scene, mat, 1)
    state = initial_state(scene, mat, setup)
    stepper = make_stepper(setup, state)
    box = (0, n, 0, n)
    for _ in range(20):
        stepper.step(box, 1e9)
    dt = state.dt_prev
    times = [[] for _ in STAGES]
    for _ in range(repeat):
        for k in range(len(STAGES)):
            for _ in range(calls):
                t0 = time.perf_counter()
                stepper.advance(box, dt, upto=k + 1)
                times[k].append(time.perf_counter() - t0)
    return [float(np.median(t)) / (n * n) * 1e9 for t in times]


@numba.njit(cache=True, error_model="numpy", fastmath=False)
def _hll(hl, ul, vl, hr, ur, vr, g):
    """Plain HLL flux of shallow water across an x face (Einfeldt speeds); returns (F_h, F_u, F_v, |S|max)."""
    cl, cr = math.sqrt(g * hl), math.sqrt(g * hr)
    sl, sr = min(ul - cl, ur - cr), max(ul + cl, ur + cr)
    fl0, fl1, fl2 = hl * ul, hl * ul * ul + 0.5 * g * hl * hl, hl * ul * vl
    fr0, fr1, fr2 = hr * ur, hr * ur * ur + 0.5 * g * hr * hr, hr * ur * vr
    if sl >= 0.0:
        return fl0, fl1, fl2, max(abs(sl), abs(sr))
    if sr <= 0.0:
        return fr0, fr1, fr2, max(abs(sl), abs(sr))
    d = 1.0 / (sr - sl)
    return ((sr * fl0 - sl * fr0 + sl * sr * (hr - hl)) * d,
            (sr * fl1 - sl * fr1 + sl * sr * (hr * ur - hl * ul)) * d,
            (sr * fl2 - sl * fr2 + sl * sr * (hr * vr - hl * vl)) * d, max(abs(sl), abs(sr)))


@numba.njit(parallel=True, cache=True, error_model="numpy")
def bare_hll_step(q, qn, dt, dx, g):
    """One first-order step of wet shallow water on a flat bed with reflecting edges, written plainly: each cell
    computes its four face fluxes (so every face twice) and updates from them.  The in-run yardstick: what a numba
    kernel of the same method family reaches here with none of the debris-flow physics."""
    ny, nx = q.shape[1], q.shape[2]
    c = dt / dx
    for j in numba.prange(ny):
        for i in range(nx):
            h, u, v = q[0, j, i], q[1, j, i] / q[0, j, i], q[2, j, i] / q[0, j, i]
            dh = dm = dn = 0.0
            for di, dj, sgn in ((1, 0, 1.0), (-1, 0, -1.0), (0, 1, 1.0), (0, -1, -1.0)):
                jj, ii = j + dj, i + di
                xface = dj == 0
                un, ut = (u, v) if xface else (v, u)
                if 0 <= jj < ny and 0 <= ii < nx:
                    ho = q[0, jj, ii]
                    uo, vo = q[1, jj, ii] / ho, q[2, jj, ii] / ho
                    uno, uto = (uo, vo) if xface else (vo, uo)
                else:
                    ho, uno, uto = h, -un, ut            # mirror state: a wall
                if sgn > 0:
                    f0, f1, f2, _ = _hll(h, un, ut, ho, uno, uto, g)
                else:
                    f0, f1, f2, _ = _hll(ho, uno, uto, h, un, ut, g)
                dh += sgn * f0
                if xface:
                    dm += sgn * f1
                    dn += sgn * f2
                else:
                    dn += sgn * f1
                    dm += sgn * f2
            qn[0, j, i] = h - c * dh
            qn[1, j, i] = q[1, j, i] - c * dm
            qn[2, j, i] = q[2, j, i] - c * dn


def bare_rate(n, steps, repeat, threads: int = 1) -> float:
    """Cell updates per second of :func:`bare_hll_step` on an n x n wet grid (a fixed CFL-safe step), on
    ``threads`` threads."""
    numba.set_num_threads(threads)
    rng = np.random.default_rng(0)
    q = np.zeros((3, n, n))
    q[0] = 0.05 * (1.0 + 0.2 * rng.uniform(-1, 1, (n, n)))
    qn = np.empty_like(q)
    dx = 0.01
    dt = 0.2 * dx / (math.sqrt(9.81 * q[0].max()) * 2)
    bare_hll_step(q, qn, dt, dx, 9.81)
    rates = []
    for _ in range(repeat):
        a, b = q.copy(), qn
        t0 = time.perf_counter()
        for _ in range(steps):
            bare_hll_step(a, b, dt, dx, 9.81)
            a, b = b, a
        rates.append(n * n * steps / (time.perf_counter() - t0))
    return float(np.median(rates))


def bare_threads(n, threads, steps, repeat) -> float:
    """The bare kernel's rate on ``threads`` threads over that on one, the median of ``repeat`` pairs run back to
    back, as :func:`paired_threads` times the solver: what this host gives two threads of a kernel that shares
    nothing but the memory bus, the yardstick for the solver's ratio."""
    ratios = []
    for _ in range(repeat):
        one = bare_rate(n, steps, 1, 1)
        ratios.append(bare_rate(n, steps, 1, threads) / one)
    numba.set_num_threads(1)
    return float(np.median(ratios))


@numba.njit(cache=True, error_model="numpy")
def _riemann_row(side, out, reps, wet_only):
    """``reps`` passes of HLLC over the faces of one row of cells held as contiguous columns of ``side`` (h, v_n,
    v_t, lambda, kg, c, P, 1/h), the results into ``out``: the Riemann solver with no ring, no hold and no
    update around it."""
    n = side.shape[1] - 1
    for _ in range(reps):
        if wet_only:
            for i in range(n):
                r = hllc_wet(side[0, i], side[1, i], side[2, i], side[3, i], side[4, i], side[5, i], side[6, i],
                             side[7, i], side[0, i + 1], side[1, i + 1], side[2, i + 1], side[3, i + 1],
                             side[4, i + 1], side[5, i + 1], side[6, i + 1], side[7, i + 1])
                for f in range(5):
                    out[f, i] = r[f]
        else:
            for i in range(n):
                r = hllc_select(side[0, i], side[1, i], side[2, i], side[3, i], side[4, i], side[5, i], side[6, i],
                                side[7, i], side[0, i + 1], side[1, i + 1], side[2, i + 1], side[3, i + 1],
                                side[4, i + 1], side[5, i + 1], side[6, i + 1], side[7, i + 1], 1e-6)
                for f in range(5):
                    out[f, i] = r[f]


def riemann_ns(n, repeat, wet_only) -> float:
    """ns per face of :func:`solver.riemann.hllc_select` (or :func:`solver.riemann.hllc_wet`) over the n faces
    of a wet, moving row like the wet grid's (depth 5 cm with the study's relief, velocities of 0.1 m/s from
    cell to cell, a switching k), min of ``repeat`` rounds: the floor of a first-order face pass on this
    machine."""
    rng = np.random.default_rng(0)
    h = 0.05 * (1.0 + RELIEF * rng.uniform(-1, 1, n + 1))
    kg = 9.81 * math.cos(math.radians(35)) * rng.choice([0.76, 1.0, 4.05], n + 1)
    side = np.stack([h, 0.1 * rng.standard_normal(n + 1), 0.1 * rng.standard_normal(n + 1), np.zeros(n + 1), kg,
                     np.sqrt(kg * h), 0.5 * kg * h * h, 1.0 / h])
    out = np.empty((5, n))
    reps = max(1, 4_000_000 // n)
    _riemann_row(side, out, 1, wet_only)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        _riemann_row(side, out, reps, wet_only)
        times.append(time.perf_counter() - t0)
    return min(times) / (reps * n) * 1e9


def bandwidth(mb: int = 256, repeat: int = 5) -> float:
    """The machine's memory bandwidth (bytes/s) by NumPy's copy of an array far larger than the caches (each byte
    read once and written once, counted twice)."""
    a = np.ones(mb * 2 ** 20 // 8)
    b = np.empty_like(a)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        np.copyto(b, a)
        times.append(time.perf_counter() - t0)
    return 2 * a.nbytes / min(times)


def bytes_per_update(n: int, order: int) -> int:
    """The bytes a cell update must move at least: the state read and written, the terrain's fields and the face
    geometry read (8 bytes each), the wall mask (1 byte); second order also writes and reads back its x and y face
    fluxes and the cell coefficients of two stages.  The kernels keep everything else in cache-sized scratch."""
    scene, mat = wet_scene(n)
    p = make_setup(scene, mat, order)
    state = initial_state(scene, mat, p)
    per = 8 * (2 * state.q.shape[0] + p.aux.shape[0] + p.fx.shape[0] + p.fy.shape[0]) + 1
    if order == 2:
        per = 2 * per + 8 * 2 * 2 * 5          # two stages; F and G (5 components) written and read per stage
    return int(per)


# ufuncs that count as floating-point operations, one an element; min, max, abs, compares and selects do not
FLOP_UFUNCS = frozenset({np.add, np.subtract, np.multiply, np.true_divide, np.negative, np.sqrt, np.square,
                         np.reciprocal, np.exp, np.expm1, np.log, np.tanh, np.power, np.hypot})
# those that count as other vector operations: they cost an instruction a lane, but no roof counts them
OTHER_UFUNCS = frozenset({np.maximum, np.minimum, np.fmax, np.fmin, np.absolute, np.greater, np.greater_equal,
                          np.less, np.less_equal, np.equal, np.not_equal, np.logical_and, np.logical_or,
                          np.logical_not, np.sign, np.copysign})


class _Counted(np.ndarray):
    """An array whose ufuncs on floating-point elements are tallied in ``_Counted.tally`` (``"flops"``, ``"other"``):
    every operation on or producing one is counted and gives a ``_Counted`` back, so a step given its inputs as
    ``_Counted`` arrays counts its own work, reductions included."""

    tally = {"flops": 0, "other": 0}

    def __array_ufunc__(self, ufunc, method, *inputs, out=None, **kwargs):
        args = [x.view(np.ndarray) if isinstance(x, _Counted) else x for x in inputs]
        if out is not None:
            kwargs["out"] = tuple(o.view(np.ndarray) if isinstance(o, _Counted) else o for o in out)
        result = getattr(ufunc, method)(*args, **kwargs)
        arrays = [np.asarray(x) for x in args]
        if any(a.dtype.kind == "f" for a in arrays):
            size = arrays[0].size if method != "__call__" else np.broadcast(*arrays).size
            key = "flops" if ufunc in FLOP_UFUNCS else ("other" if ufunc in OTHER_UFUNCS else None)
            if key is not None:
                _Counted.tally[key] += size
        if out is not None:
            return out[0] if len(out) == 1 else out
        return _counted(result)

    def __array_function__(self, func, types, args, kwargs):
        # np.where, np.stack and the like would give plain arrays, whose later arithmetic went uncounted
        return _counted(super().__array_function__(func, types, args, kwargs))


def _counted(x):
    if isinstance(x, tuple):
        return tuple(_counted(r) for r in x)
    return x.view(_Counted) if isinstance(x, np.ndarray) and not isinstance(x, _Counted) else x


def ops_per_update(n: int, order: int) -> tuple[float, float]:
    """(floating-point operations, other vector operations) per cell update of a step of the wet debris grid (after
    20 steps of the solver, with its k relaxing by strain as the solver's runs do), counted on the NumPy twin
    (:func:`solver.reference.step` / ``step_muscl``): every ufunc's elements, reductions included, once the inputs
    are :class:`_Counted` arrays.  The twin computes the scheme as the kernels do, every branch of the Riemann
    solver, the hold and the sources in select form for every face and cell; it recomputes a few things that the
    kernels keep (velocities, a cell's signal speed), so the count is an upper estimate of the kernels' work.  An
    unsplit second-order step counts as its two stage updates."""
    scene, mat = wet_scene(n)
    setup = make_setup(scene, mat, order)
    state = initial_state(scene, mat, setup)
    stepper = make_stepper(setup, state)
    numba.set_num_threads(1)
    for _ in range(20):
        stepper.step((0, n, 0, n), 1e9)
    c = lambda a: np.asarray(a).view(_Counted)
    s = setup
    args = dict(aux=c(s.aux), fx=c(s.fx), fy=c(s.fy), wall=s.wall.astype(bool), lam=c(state.lam),
                material_k=(s.k_act, s.k_pass), mode=s.mode, tanphi=s.tanphi, sin_phi_int=s.sin_phi_int, visc=s.visc,
                turb=s.turb, h_dry=s.h_dry, open_x=s.open_x, open_y=s.open_y, curvature=s.curvature,
                transverse=s.transverse, tracer=s.tracer, kap_prev=c(state.kap.copy()), strain_k=s.k_strain,
                dt_prev=state.dt_prev, h_tol=s.h_tol)
    _Counted.tally.update(flops=0, other=0)
    (reference.step if order == 1 else reference.step_muscl)(c(state.q.copy()), cfl=0.8, **args)
    updates = n * n * (1 if order == 1 else 2)
    return _Counted.tally["flops"] / updates, _Counted.tally["other"] / updates


@numba.njit(fastmath=True, cache=True, error_model="numpy")
def _fma_loop(y, a, b, reps):
    """``y = a y + b`` sixteen times over each element of ``y`` (held in L1), ``reps`` times: a chain of fused
    multiply-adds (two operations each) an element, the elements independent, so that the vector units, not the
    loads or a chain's latency, bound the loop."""
    for _ in range(reps):
        for i in range(y.shape[0]):
            v = y[i]
            for _ in range(16):         # unrolled in full by LLVM, then vectorised over i
                v = a * v + b
            y[i] = v
    return y


def peak_flops(repeat: int) -> float:
    """Floating-point operations per second of one thread on :func:`_fma_loop` over 256 doubles, the best of
    ``repeat`` runs: the host's compute roof as a numba loop reaches it."""
    numba.set_num_threads(1)
    y = np.ones(256)
    reps = 150_000
    _fma_loop(y, 0.999999, 1e-7, 10)
    rates = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        _fma_loop(y, 0.9999999, 1e-7, reps)
        rates.append(2.0 * 16 * y.size * reps / (time.perf_counter() - t0))
    return float(np.max(rates))


def margin_cost(repeat: int):
    """A sand release on a 100 x 50 grid and the same release with a 16x larger dry margin (400 x 200): median wall
    s of each, and the big grid's effective rate (whole-grid cell updates per second)."""
    mat = Material(phi_bed=25.0, phi_int=35.0)
    walls = []
    for nx, ny in ((100, 50), (400, 200)):
        t = Terrain.plane(30.0, nx=nx, ny=ny, dx=0.01)
        h = np.zeros(t.shape)
        h[20:30, 5:20] = 0.02
        times, r = [], None
        for _ in range(repeat):
            r = simulate(Scene(t, h), mat, 1.0, stop_at_rest=False)
            times.append(r.wall_time)
        walls.append((float(np.median(times)), nx * ny * r.steps))
    (ws, _), (wb, whole) = walls
    return ws, wb, whole / wb


def real_scene_rates(repeat: int) -> tuple[tuple[int, int], float, int, float, float]:
    """The USGS flume at the paper's 0.25 m with the paper's closure, run to rest on one thread: (grid shape,
    median wall s, steps, active-box cell updates per second, whole-grid cell updates per second).  The box is the
    rectangle around the mass; within it the first-order sweep steps only the columns near the mass
    (:func:`solver.row_sweep._row_ranges`), so both rates count cells the sweep left as they were."""
    from .experiments import EXPERIMENTS

    numba.set_num_threads(1)
    e = EXPERIMENTS["usgs_flume_unconfined"]
    scene = e.scene()
    runs = [simulate(scene, e.material, e.t_end, pore_pressure=e.pore_pressure) for _ in range(repeat)]
    wall = float(np.median([r.wall_time for r in runs]))
    r = runs[-1]
    return scene.depth.shape, wall, r.steps, r.cell_updates / wall, scene.depth.size * r.steps / wall


def numpy_rate(n, steps, repeat) -> float:
    scene, mat = wet_scene(n)
    p = make_setup(scene, mat, 1)
    state = initial_state(scene, mat, p)
    args = (p.aux, p.fx, p.fy, scene.walls, state.lam, (p.k_act, p.k_pass), p.mode, p.tanphi, p.sin_phi_int,
            p.visc, p.h_dry, p.open_x, p.open_y)
    rates = []
    for _ in range(repeat):
        q = state.q.copy()
        t0 = time.perf_counter()
        for _ in range(steps):
            q, _dt = reference.step(q, *args, cfl=0.8, curvature=False, transverse=True)
        rates.append(n * n * steps / (time.perf_counter() - t0))
    return float(np.median(rates))


def kernel_origin() -> str:
    """Whether this process compiled the first-order step or loaded it from numba's cache.  The two run
    different machine code: a process runs the first definition of each function it loads, which is the
    function's own compile where it compiled the kernels and the copies in ``step_rows``'s module where it
    loaded that from the cache (``docs/kernels.md``, "Which copy of a kernel runs")."""
    stats = getattr(step_rows, "stats", None)
    if stats is None:
        return "numba's JIT is disabled (NUMBA_DISABLE_JIT): the kernels run as Python"
    hits = sum(stats.cache_hits.values())
    misses = sum(stats.cache_misses.values())
    if hits and not misses:
        return "the first-order step was loaded from numba's cache"
    if misses and not hits:
        return "the first-order step was compiled in this process"
    return f"the first-order step was loaded {hits} and compiled {misses} times"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 128, 256, 512, 1024])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--numpy-max", type=int, default=512, help="largest size timed with the NumPy twin")
    ap.add_argument("--relief", type=float, default=0.2, help="the depth's random relief, a fraction of 5 cm")
    ap.add_argument("--earth-pressure", choices=("switching", "isotropic"), default="switching",
                    help="k of the wet grid: by the sign of div v, or 1")
    a = ap.parse_args(argv)
    if not 0.0 <= a.relief < 1.0:
        ap.error(f"--relief must lie in [0, 1), got {a.relief}")
    global RELIEF, EARTH_PRESSURE
    RELIEF, EARTH_PRESSURE = a.relief, a.earth_pressure
    allt = numba.config.NUMBA_NUM_THREADS
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, numba {numba.__version__}, "
          f"numpy {np.__version__}, {allt} numba threads available")
    numba_rate(32, 1, 1, 3, 1)      # warm-up: compile (or load the cache) outside the timings
    numba_rate(32, 1, allt, 3, 1)   # and start the threads
    numba_rate(32, 2, 1, 3, 1)
    numba_rate(32, 2, 1, 3, 1, split=True)
    print(f"kernels: {kernel_origin()}")
    print("million cell updates per second (median of %d runs of %d steps; an unsplit second-order step counts two "
          "updates a cell, its two stages, a split one one); rest%%: share of the volume at rest at the end, one "
          "thread" % (a.repeat, a.steps))
    print("o1 x, o2 x: the rate on all threads over that on one, the median of the ratios of runs made in pairs "
          "back to back")
    hdr = (f"{'grid':>6} {'o1 1thr':>8} {'o1 all':>8} {'o1 x':>5} {'o2 1thr':>8} {'o2 all':>8} {'o2 x':>5} "
           f"{'o2s 1thr':>9} {'numpy o1':>9} {'o1/numpy':>9} {'rest% o1':>8} {'o2':>5} {'o2s':>5}")
    print(hdr)
    for n in a.sizes:
        steps = max(20, a.steps * 256 * 256 // (n * n)) if n > 256 else a.steps
        r11, r1a, x1, rest1 = paired_threads(n, 1, allt, steps, a.repeat)
        r21, r2a, x2, rest2 = paired_threads(n, 2, allt, steps, a.repeat)
        r2s, rest2s = _timed(n, 2, 1, steps, a.repeat, split=True)
        rn = numpy_rate(n, max(3, steps // 4), a.repeat) if n <= a.numpy_max else float("nan")
        print(f"{n:>5}² {r11 / 1e6:8.1f} {r1a / 1e6:8.1f} {x1:5.2f} {r21 / 1e6:8.1f} {r2a / 1e6:8.1f} {x2:5.2f} "
              f"{r2s / 1e6:9.1f} {rn / 1e6:9.2f} {r11 / rn:9.1f} {100 * rest1:5.0f} {100 * rest2:5.0f} "
              f"{100 * rest2s:5.0f}")
    bw = bandwidth()
    peak = peak_flops(max(3, a.repeat))
    print(f"\nyardstick and roofs: a bare first-order shallow-water HLL kernel (studies.throughput.bare_hll_step) on "
          f"the same grids, one thread; memory bandwidth {bw / 1e9:.1f} GB/s (NumPy copy), compute "
          f"{peak / 1e9:.0f} GFLOP/s (a numba loop of fused multiply-adds, one thread); the DFE kernel's rate if "
          f"bound by memory = bandwidth / bytes per update, if bound by compute = GFLOP/s / flops per update")
    print(f"bare x: the bare kernel's rate on all threads over that on one (pairs back to back, as o1 x above): "
          f"what this host gives {allt} threads of a kernel that shares nothing but the memory")
    print(f"{'grid':>6} {'bare HLL':>9} {'bare x':>7} {'o1 1thr':>8} {'o1/bare':>8} {'B/upd o1':>9} {'roof o1':>8} "
          f"{'B/upd o2':>9} {'roof o2':>8}")
    numba.set_num_threads(1)
    for n in a.sizes:
        steps = max(20, a.steps * 256 * 256 // (n * n)) if n > 256 else a.steps
        rb = bare_rate(n, steps, a.repeat)
        xb = bare_threads(n, allt, steps, a.repeat)
        r11 = numba_rate(n, 1, 1, steps, a.repeat)
        b1, b2 = bytes_per_update(n, 1), bytes_per_update(n, 2)
        print(f"{n:>5}² {rb / 1e6:9.1f} {xb:7.2f} {r11 / 1e6:8.1f} {r11 / rb:8.2f} {b1:9d} {bw / b1 / 1e6:8.0f} "
              f"{b2:9d} {bw / b2 / 1e6:8.0f}")
    n_ops = min(a.sizes)
    (f1, o1), (f2, o2) = ops_per_update(n_ops, 1), ops_per_update(n_ops, 2)
    ridge = peak / bw
    lower = lambda f, b: "memory" if f / b < ridge else "compute"
    print(f"flops per cell update, counted on the NumPy twin at {n_ops}² (ops_per_update; compares, min, max and abs "
          f"besides): first order {f1:.0f} ({o1:.0f}), second order {f2:.0f} ({o2:.0f}) a stage.  Intensity "
          f"{f1 / b1:.2f} and {f2 / b2:.2f} flop/byte against the ridge's {ridge:.1f}: the lower roof is "
          f"{lower(f1, b1)}'s for first order and {lower(f2, b2)}'s for second; memory {bw / b1 / 1e6:.0f} and "
          f"{bw / b2 / 1e6:.0f} M/s, compute {peak / f1 / 1e6:.0f} and {peak / f2 / 1e6:.0f}.  At {r11 / 1e6:.1f} "
          f"M/s first order reaches {100 * r11 * b1 / bw:.0f} % of the memory roof and {100 * r11 * f1 / peak:.0f} % "
          f"of the compute roof.")
    n_stage = 256 if 256 in a.sizes else min(a.sizes)
    ns_sel, ns_wet = (riemann_ns(n_stage, max(3, a.repeat), w) for w in (False, True))
    print(f"\nthe Riemann solver alone, over the {n_stage} faces of a wet moving row held contiguously (no ring, no "
          f"hold, no update), one thread: hllc_select {ns_sel:.1f} ns a face, hllc_wet {ns_wet:.1f}; a first-order "
          f"step has two faces a cell, so these alone bound it at {1e3 / (2 * ns_sel):.0f} / "
          f"{1e3 / (2 * ns_wet):.0f} M cell updates/s")
    cum = stage_costs(n_stage, 20, a.repeat)
    print(f"\nwhere a first-order step's time goes, {n_stage}², one thread: ns per cell of the step cut after each "
          f"stage (solver.row_sweep.step_rows, upto), and the stage's own share")
    print(f"{'stage':>32} {'ns/cell':>8} {'this stage':>11} {'share':>6}")
    prev = 0.0
    for name, c in zip(STAGES, cum):
        print(f"{name:>32} {c:8.1f} {c - prev:11.1f} {100 * (c - prev) / cum[-1]:5.0f}%")
        prev = c
    ws, wb, eff = margin_cost(a.repeat)
    print(f"\ndry margin, one thread, first order: a release on 100 x 50 cells {ws * 1e3:.1f} ms, the same with a 16x "
          f"larger dry margin (400 x 200) {wb * 1e3:.1f} ms ({wb / ws:.2f}x); effective rate of the big grid "
          f"{eff / 1e6:.0f} M whole-grid cell updates/s")
    (ny, nx), wall, steps, box_rate, grid_rate = real_scene_rates(a.repeat)
    print(f"a real scene, one thread: the USGS flume at 0.25 m ({ny} x {nx} cells) with the paper's closure, to rest "
          f"in {steps} steps, {wall:.2f} s (median of {a.repeat}); {box_rate / 1e6:.1f} M active-box and "
          f"{grid_rate / 1e6:.0f} M whole-grid cell updates/s")
    numba.set_num_threads(allt)
    print("\npore-pressure models, one thread, first order: million cell updates per second of the whole run, and "
          "the model's own kernels alone (ns per cell update)")
    print(f"{'grid':>6} {'λ const':>8} {'closure':>8} {'λ const*':>9} {'dilatancy':>10} {'closure ns':>11} "
          f"{'dilatancy ns':>13}")
    for n in [s for s in a.sizes if s <= 512]:
        steps = max(20, a.steps * 256 * 256 // (n * n)) if n > 256 else a.steps
        rates = [model_rate(n, m, pp, steps, a.repeat) / 1e6 for m, pp in
                 ((DEBRIS, None), (DEBRIS, CLOSURE), (DILATANT, None), (DILATANT, DILATANCY))]
        ns = [process_ns(n, m, pp, 10, a.repeat) for m, pp in ((DEBRIS, CLOSURE), (DILATANT, DILATANCY))]
        print(f"{n:>5}² {rates[0]:8.1f} {rates[1]:8.1f} {rates[2]:9.1f} {rates[3]:10.1f} {ns[0]:11.1f} {ns[1]:13.1f}")
    print("  * D-Claw's debris with λ constant: the dilatancy model's kernel material (κ = 1), transverse shear on")
    numba.set_num_threads(allt)


if __name__ == "__main__":
    main()
