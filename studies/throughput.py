"""Throughput benchmark: million cell updates per second of the numba solver against a plain NumPy twin.

    python -m studies.throughput [--sizes 64 128 256 512 1024] [--steps 40] [--repeat 3]

Scene: a fully wet square grid on a 35 deg plane (steeper than phi_bed = 29 deg, so every cell moves and no
face is held), dry DFE (lambda = 0), depth 5 cm with 20 % random relief, walls on all edges.  For each size it
times ``--steps`` steps (at least 20 on grids above 256^2; median of ``--repeat`` runs, JIT compile excluded by a
warm-up run) of first order (solver.row_sweep) and second order (solver.muscl) with one thread and with all
threads, and the NumPy twin of the first-order step (solver.reference) in the same process.  A second table
gives, on a wet debris grid (one thread, first order), the cost of each pore-pressure model: the run's rate with λ
constant, with the paper's closure (snout flags and relaxation, no ramp) and with the dilatancy model
(solver.dilatancy: transport of hm and hλ by the step's mass fluxes and the source step), and the model's own
kernels timed alone, in ns per cell update.  The rates are whole
runs of ``simulate``: they include the first step's extra sweep for its wave speeds, steps redone for the CFL
bound and the copy of each new state.  Ratios are computed within this run only; the host drifts 15-20 % between
runs.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numba
import numpy as np

from solver import Dilatancy, Material, PorePressure, Scene, Terrain, reference, simulate
from solver.plan import initial_state, make_setup
from solver.processes import pore_pressure_process
from solver.steppers import make_stepper

from .experiments import DEBRIS, DILATANCY
from .experiments import DILATANCY_DEBRIS as DILATANT

# the debris of Table 1 with the paper's closure (no ramp: the snout flags and the relaxation run from the start),
# and D-Claw's debris with the dilatancy model (the USGS flume experiments' own); both move on the 35 deg plane
CLOSURE = PorePressure(ramp_time=0.0, drained_snouts=True)


def wet_scene(n: int, seed: int = 0) -> tuple[Scene, Material]:
    t = Terrain.plane(35.0, nx=n, ny=n, dx=0.01)
    rng = np.random.default_rng(seed)
    h0 = 0.05 * (1.0 + 0.2 * rng.uniform(-1, 1, size=(n, n)))
    return Scene(t, h0), Material(phi_bed=29.0, phi_int=40.0)


def numba_rate(n, order, threads, steps, repeat) -> float:
    numba.set_num_threads(threads)
    scene, mat = wet_scene(n)
    rates = []
    for _ in range(repeat):
        r = simulate(scene, mat, t_end=1e9, order=order, stop_at_rest=False, max_steps=steps, track_maxima=False)
        rates.append(r.cell_updates / r.wall_time)
    return float(np.median(rates))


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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 128, 256, 512, 1024])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--numpy-max", type=int, default=512, help="largest size timed with the NumPy twin")
    a = ap.parse_args(argv)
    allt = numba.config.NUMBA_NUM_THREADS
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, numba {numba.__version__}, "
          f"numpy {np.__version__}, {allt} numba threads available")
    numba_rate(32, 1, 1, 3, 1)      # warm-up: compile (or load the cache) outside the timings
    numba_rate(32, 2, 1, 3, 1)
    print("million cell updates per second (median of %d runs of %d steps)" % (a.repeat, a.steps))
    hdr = f"{'grid':>6} {'o1 1thr':>8} {'o1 all':>8} {'o2 1thr':>8} {'o2 all':>8} {'numpy o1':>9} {'o1/numpy':>9}"
    print(hdr)
    for n in a.sizes:
        steps = max(20, a.steps * 256 * 256 // (n * n)) if n > 256 else a.steps
        r11 = numba_rate(n, 1, 1, steps, a.repeat)
        r1a = numba_rate(n, 1, allt, steps, a.repeat)
        r21 = numba_rate(n, 2, 1, steps, a.repeat)
        r2a = numba_rate(n, 2, allt, steps, a.repeat)
        rn = numpy_rate(n, max(3, steps // 4), a.repeat) if n <= a.numpy_max else float("nan")
        print(f"{n:>5}² {r11 / 1e6:8.1f} {r1a / 1e6:8.1f} {r21 / 1e6:8.1f} {r2a / 1e6:8.1f} {rn / 1e6:9.2f} "
              f"{r11 / rn:9.1f}")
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
