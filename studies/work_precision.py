"""Work-precision study: error against wall time, first and second order, on problems with exact or reference
solutions (issue 12; results in ``docs/benchmarks.md``).

    python -m studies.work_precision [--out FOLDER] [--quick] [--problems NAME ...] [--repeat 3] [--threads 1]

Schemes: first order (the row sweep), second order unsplit (MUSCL-minmod with Heun's step) and second order split
(``split=True``: MC-limited MUSCL-Hancock sweeps, :class:`solver.steppers.SecondOrder`).

Problems (every one with the project at the equations of its exact solution):

* ``ritter``: dam break on a dry frictionless bed, 1-D (SWASHES: L = 10 m, dam at 5 m, 5 mm, t = 6 s);
* ``mangeney``: dam break on a 30-degree incline with 20-degree friction, 1-D (Mangeney et al. 2000, t = 2 s);
* ``cap``: the Savage-Hutter parabolic cap on a 40-degree plane with 30-degree friction, 1-D (t = 1.5 s);
* ``radial_wet``, ``radial_nearly_dry``, ``radial_dry``: a circular dam break (h = 1 m inside r < 0.3 m, 0.1 m,
  1 mm or nothing outside, flat bed, t = 0.15 s) on a 2.6 m square, against the 1-D radial reference
  :func:`studies.exact_solutions.radial_dam_break` computed here on 8000 cells;
* the USGS flume's self-convergence (:func:`flume_self_convergence`): runout, maximum deposit thickness and arrival
  at the 67 m gauge at cells of 0.5, 0.25 (the paper's), 0.125 and 0.0625 m, against the finest.

λ0 = 1 (plain shallow water) except on the incline and the cap, which need the friction.  For each problem,
order and resolution: the relative L1 error of the depth, the median wall time of ``--repeat`` runs of
:func:`solver.simulate` (compile time excluded: every kernel runs once first), the steps, and the observed order
between successive resolutions.  The plain NumPy twin (:mod:`solver.reference`, first order) runs the small
resolutions as the baseline of the same scheme.  PyClaw, where installed (``pip install .[bench]`` builds it from
source and needs gfortran), runs on the λ = 1 problems (``PYCLAW_PROBLEMS``) interleaved with the project at
every resolution (:mod:`studies.pyclaw_runs`); where it is not installed the study says so and runs the rest.

Writes ``work_precision.txt`` and a figure per problem (``work_precision_NAME.png``) into ``--out``
(default: ``docs/figures``).  ``--quick`` runs the smallest resolution of each problem once and the flume at 0.5 and
0.25 m (what CI runs).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from solver import Material, Scene, Terrain, simulate
from solver import reference
from solver.plan import initial_state, make_setup

from . import pyclaw_runs
from .exact_solutions import cell_average, mangeney, parabolic_cap, radial_dam_break, ritter

SHALLOW_WATER = Material(phi_bed=0.0, phi_int=30.0, lambda0=1.0)
RADIAL = dict(h_in=1.0, r0=0.3, t_end=0.15, half=1.3)


@dataclass(frozen=True)
class Problem:
    name: str
    sizes: tuple                        # cells along x (1-D) or along each side (2-D)
    twin_sizes: tuple                   # the sizes the NumPy twin runs
    build: Callable                     # n -> (scene, material, t_end)
    truth: Callable                     # (terrain) -> the exact depth on the grid (cell averages in 1-D)
    description: str


def _ritter(n):
    t = Terrain.plane(0.0, nx=n, dx=10.0 / n)
    return Scene(t, np.where(t.x < 5.0, 0.005, 0.0)[None, :]), SHALLOW_WATER, 6.0


def _mangeney(n):
    t = Terrain.plane(30.0, nx=n, dx=60.0 / n, x_min=-30.0)
    return (Scene(t, np.where(t.x < 0.0, 1.0, 0.0)[None, :], boundary="open"),
            Material(phi_bed=20.0, phi_int=30.0, earth_pressure="isotropic"), 2.0)


def _cap(n):
    t = Terrain.plane(40.0, nx=n, dx=11.0 / n, x_min=-3.0)
    h0 = cell_average(lambda x: parabolic_cap(x, 0.0, 0.1, 1.0, 40.0, 30.0, 1.0), t.x, t.dx)
    return Scene(t, h0[None, :]), Material(phi_bed=30.0, phi_int=30.0, earth_pressure="isotropic"), 1.5


def _radial(h_out):
    def build(n):
        half = RADIAL["half"]
        t = Terrain.from_dem(np.zeros((n, n)), dx=2 * half / n, x0=-half, y0=-half)
        X, Y = np.meshgrid(t.x, t.y)
        h = np.where(np.hypot(X, Y) < RADIAL["r0"], RADIAL["h_in"], h_out)
        return Scene(t, h, boundary="open"), SHALLOW_WATER, RADIAL["t_end"]
    return build


_REFERENCES: dict = {}


def _radial_truth(h_out):
    def truth(t):
        if h_out not in _REFERENCES:
            _REFERENCES[h_out] = radial_dam_break(RADIAL["h_in"], RADIAL["r0"], h_out, RADIAL["t_end"],
                                                  RADIAL["half"] * math.sqrt(2.0) + 0.05, n=8000)
        r, h = _REFERENCES[h_out]
        X, Y = np.meshgrid(t.x, t.y)
        return np.interp(np.hypot(X, Y), r, h)
    return truth


# Mangeney: the window starts at x = -15 m, beyond the reach of the finite reservoir's emptying upslope end
PROBLEMS = {
    "ritter": Problem("ritter", (100, 200, 400, 800, 1600), (100, 200, 400),
                      _ritter, lambda t: cell_average(lambda x: ritter(x, 6.0, 5.0, 0.005, 9.81), t.x, t.dx)[None],
                      "Ritter dam break, dry bed, 1-D"),
    "mangeney": Problem("mangeney", (100, 200, 400, 800, 1600), (100, 200, 400), _mangeney,
                        lambda t: cell_average(lambda x: mangeney(x, 2.0, 0.0, 1.0, 30.0, 20.0, 1.0), t.x,
                                               t.dx)[None],
                        "Mangeney dam break on a rough incline, 1-D"),
    "cap": Problem("cap", (100, 200, 400, 800, 1600), (100, 200, 400), _cap,
                   lambda t: cell_average(lambda x: parabolic_cap(x, 1.5, 0.1, 1.0, 40.0, 30.0, 1.0), t.x,
                                          t.dx)[None],
                   "Savage-Hutter parabolic cap on a plane, 1-D"),
    "radial_wet": Problem("radial_wet", (25, 50, 100, 200, 400), (25, 50), _radial(0.1), _radial_truth(0.1),
                          "circular dam break, wet bed (h = 0.1 m outside), 2-D"),
    "radial_nearly_dry": Problem("radial_nearly_dry", (25, 50, 100, 200, 400), (25, 50), _radial(1e-3),
                                 _radial_truth(1e-3), "circular dam break, nearly dry bed (1 mm), 2-D"),
    "radial_dry": Problem("radial_dry", (25, 50, 100, 200, 400), (25, 50), _radial(0.0), _radial_truth(0.0),
                          "circular dam break, dry bed, 2-D"),
}


def _window(problem: Problem, t: Terrain) -> np.ndarray:
    if problem.name == "mangeney":
        return np.broadcast_to(t.x > -15.0, t.shape)
    return np.ones(t.shape, bool)


def rel_l1(h, exact, w) -> float:
    return float(np.abs(h - exact)[w].sum() / np.abs(exact)[w].sum())


def run_solver(problem: Problem, n: int, order: int, repeat: int, split: bool = False):
    """(error, median wall s, steps) of :func:`solver.simulate` (``split``: the split MUSCL-Hancock step)."""
    scene, mat, t_end = problem.build(n)
    times, r = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = simulate(scene, mat, t_end, order=order, stop_at_rest=False, track_maxima=False, split=split)
        times.append(time.perf_counter() - t0)
    exact = problem.truth(scene.terrain)
    return rel_l1(r.depth, exact, _window(problem, scene.terrain)), float(np.median(times)), r.steps


# the problems at lambda = 1 (plain shallow water), which PyClaw's shallow-water solvers solve too
PYCLAW_PROBLEMS = ("ritter", "radial_wet", "radial_nearly_dry", "radial_dry")


def run_pyclaw(problem: Problem, n: int, variant: dict, repeat: int):
    """(error, median wall s, steps) of one PyClaw variant (:mod:`studies.pyclaw_runs`) on the project's grid;
    error ``nan`` where PyClaw's run failed."""
    scene, _, t_end = problem.build(n)
    t = scene.terrain
    x_edges = (t.x[0] - t.dx / 2, t.x[-1] + t.dx / 2)
    y_edges = None if t.shape[0] == 1 else (t.y[0] - t.dy / 2, t.y[-1] + t.dy / 2)
    h0 = np.asarray(scene.depth, float)
    h, wall, steps = pyclaw_runs.run(x_edges, y_edges, h0[0] if y_edges is None else h0, t_end, variant, repeat,
                                     float(h0.max()))
    h = h.reshape(t.shape)
    err = rel_l1(h, problem.truth(t), _window(problem, t)) if np.all(np.isfinite(h)) else math.nan
    return err, wall, steps


def run_twin(problem: Problem, n: int, repeat: int):
    """(error, median wall s, steps) of the NumPy twin's first-order step in a plain time loop."""
    scene, mat, t_end = problem.build(n)
    p = make_setup(scene, mat, 1)
    state = initial_state(scene, mat, p)
    args = (p.aux, p.fx, p.fy, scene.walls, state.lam, (p.k_act, p.k_pass), p.mode, p.tanphi, p.sin_phi_int,
            p.visc, p.h_dry, p.open_x, p.open_y)
    kw = dict(curvature=False, transverse=p.transverse, h_tol=p.h_tol)
    times = []
    for _ in range(repeat):
        q, t, steps = state.q.copy(), 0.0, 0
        t0 = time.perf_counter()
        while t < t_end:
            q_new, dt = reference.step(q, *args, cfl=0.8, **kw)
            if dt <= 0.0:
                break
            if t + dt > t_end:
                dt = t_end - t
                q_new, dt = reference.step(q, *args, dt=dt, **kw)
            q, t, steps = q_new, t + dt, steps + 1
        times.append(time.perf_counter() - t0)
    exact = problem.truth(scene.terrain)
    return rel_l1(q[0], exact, _window(problem, scene.terrain)), float(np.median(times)), steps


FLUME_DX = (0.5, 0.25, 0.125, 0.0625)        # m; the paper's cell is 0.25, the finest is the reference
FLUME_GAUGE = 67.0                           # m along the bed: the USGS flume's lowest gauge


def flume_self_convergence(dxs=FLUME_DX, order: int = 1, repeat: int = 1) -> list:
    """The USGS flume (unconfined runout, the paper's nominal closure) at each cell size: ``(dx, runout, maximum
    deposit thickness, arrival at the 67 m gauge, median wall s, steps)``.  There is no exact solution; each level
    is judged against the finest."""
    from solver.deposit import deposit_summary
    from solver.hydrograph import run_summary

    from .experiments import EXPERIMENTS
    exp = EXPERIMENTS["usgs_flume_unconfined"]
    rows = []
    for dx in dxs:
        scene = exp.scene(dx)
        times, r = [], None
        for _ in range(repeat):
            t0 = time.perf_counter()
            r = simulate(scene, exp.material, exp.t_end, order=order, pore_pressure=exp.closure(),
                         gauges=[(FLUME_GAUGE, 0.0)], deposit_threshold=exp.threshold)
            times.append(time.perf_counter() - t0)
        s = deposit_summary(r, scene.terrain, exp.threshold, origin_x=exp.release_x)
        arrival = run_summary(r.gauge_times, r.gauge_depth[:, 0], r.gauge_lambda[:, 0]).arrival
        rows.append((dx, s["runout"], s["max_thickness"], arrival, float(np.median(times)), r.steps))
    return rows


def time_at_error(rows: list, error: float) -> float:
    """Wall time a curve of ``(N, error, wall, steps)`` rows takes to reach ``error``, by log-log interpolation
    between its two bracketing resolutions (nan outside the curve's range or where it failed)."""
    pts = sorted((r[1], r[2]) for r in rows if math.isfinite(r[1]) and r[1] > 0.0)
    for (e0, t0), (e1, t1) in zip(pts, pts[1:]):
        if e0 <= error <= e1:
            if e1 == e0:
                return t0
            w = math.log(error / e0) / math.log(e1 / e0)
            return math.exp((1.0 - w) * math.log(t0) + w * math.log(t1))
    return math.nan


def equal_error_lines(rows: dict, ours: tuple = ("order 2, split", "order 2", "order 1")) -> list:
    """For every PyClaw point that ran, the project's times to the same error, as ratios to PyClaw's time."""
    out = []
    for label, rs in rows.items():
        if not label.startswith("PyClaw"):
            continue
        for n, err, wall, _ in rs:
            if not math.isfinite(err):
                continue
            ratios = []
            for mine in ours:
                t = time_at_error(rows.get(mine, []), err)
                ratios.append(f"{mine} {t / wall:.2f}x" if math.isfinite(t) else f"{mine} -")
            out.append(f"  {label} at N = {n} (error {err:.3g}, {wall:.3g} s): time to its error, " +
                       ", ".join(ratios))
    return out


def observed(errors) -> list:
    e = np.asarray(errors, float)
    return [math.nan] + list(np.log2(e[:-1] / e[1:]))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m studies.work_precision", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "figures")
    ap.add_argument("--quick", action="store_true", help="the smallest resolution of each problem, once")
    ap.add_argument("--problems", nargs="*", default=list(PROBLEMS), choices=list(PROBLEMS))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1, help="numba threads (default 1: one thread each)")
    ap.add_argument("--no-flume", action="store_true", help="leave out the USGS flume's self-convergence")
    ap.add_argument("--no-pyclaw", action="store_true", help="leave out PyClaw even where it is installed")
    args = ap.parse_args(argv)
    import numba
    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    repeat = 1 if args.quick else args.repeat
    args.out.mkdir(parents=True, exist_ok=True)
    with_pyclaw = pyclaw_runs.available() and not args.no_pyclaw
    if with_pyclaw:
        pyclaw = f"PyClaw runs beside the project on {', '.join(PYCLAW_PROBLEMS)}"
    elif args.no_pyclaw:
        pyclaw = "PyClaw left out (--no-pyclaw)"
    else:
        pyclaw = "PyClaw is not installed (pip install .[bench], which needs gfortran): its curves are left out"
    lines = [f"work-precision study: {numba.get_num_threads()} numba thread(s), median of {repeat} run(s), "
             f"compile time excluded; {pyclaw}", ""]
    print(lines[0])
    results = {}
    for name in args.problems:
        prob = PROBLEMS[name]
        sizes = prob.sizes[:1] if args.quick else prob.sizes
        for order, split in ((1, False), (2, False), (2, True)):   # compile (or load) every kernel before timing
            sc, mat, _ = prob.build(sizes[0])
            simulate(sc, mat, 1e-3, order=order, stop_at_rest=False, track_maxima=False, split=split)
        runs = [("order 1", lambda n: run_solver(prob, n, 1, repeat), sizes),
                ("order 2", lambda n: run_solver(prob, n, 2, repeat), sizes),
                ("order 2, split", lambda n: run_solver(prob, n, 2, repeat, split=True), sizes),
                ("NumPy twin, order 1", lambda n: run_twin(prob, n, repeat),
                 [n for n in sizes if n in prob.twin_sizes])]
        if with_pyclaw and name in PYCLAW_PROBLEMS:
            runs += [(label, (lambda v: lambda n: run_pyclaw(prob, n, v, repeat))(v), sizes)
                     for label, v in pyclaw_runs.VARIANTS.items()]
        rows = {label: [] for label, _, _ in runs}
        for n in sizes:                         # interleaved: every solver at one resolution, then the next
            for label, fn, ns in runs:
                if n in ns:
                    rows[label].append((n, *fn(n)))
        results[name] = rows
        lines.append(f"{name}: {prob.description}")
        lines.append(f"  {'solver':<26}{'N':>6}{'L1 error':>12}{'order':>7}{'wall s':>10}{'steps':>8}")
        for label, rs in rows.items():
            for (n, err, wall, steps), p in zip(rs, observed([r[1] for r in rs])):
                lines.append(f"  {label:<26}{n:>6}{err:>12.4g}{p:>7.2f}{wall:>10.4g}{steps:>8}")
        equal = equal_error_lines(rows)
        if equal:
            lines.append("  at equal error (the project's time by log-log interpolation, over PyClaw's):")
            lines += equal
        lines.append("")
        print("\n".join(lines[-(3 + sum(len(r) for r in rows.values()) + len(equal) + bool(equal)):]))
        if not args.quick:
            _figure(args.out / f"work_precision_{name}.png", prob, rows)
    if not args.no_flume:
        dxs = FLUME_DX[:2] if args.quick else FLUME_DX
        rows = flume_self_convergence(dxs)          # one run each: the finest takes minutes
        results["usgs_flume"] = rows
        fine = rows[-1]
        lines.append(f"usgs_flume: USGS flume, unconfined runout, first order, against the finest grid "
                     f"(dx = {fine[0]:g} m); one run each")
        lines.append(f"  {'dx m':>8}{'runout m':>10}{'diff':>8}{'max thick m':>13}{'diff':>8}"
                     f"{'arrival 67 m, s':>17}{'diff':>8}{'wall s':>9}{'steps':>7}")
        for dx, ro, mt, ar, wall, steps in rows:
            lines.append(f"  {dx:>8g}{ro:>10.3f}{ro - fine[1]:>8.3f}{mt:>13.4f}{mt - fine[2]:>8.4f}{ar:>17.3f}"
                         f"{ar - fine[3]:>8.3f}{wall:>9.3g}{steps:>7}")
        lines.append("")
        print("\n".join(lines[-(3 + len(rows)):]))
    (args.out / "work_precision.txt").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out / 'work_precision.txt'}")
    return results


def _figure(path: Path, prob: Problem, rows: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for label, rs in rows.items():
        if rs:
            ax.loglog([r[2] for r in rs], [r[1] for r in rs], "s--" if label.startswith("PyClaw") else "o-",
                      label=label)
    ax.set_xlabel("wall time of the solve (s, one thread)")
    ax.set_ylabel("relative L1 error of the depth")
    ax.set_title(prob.description, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
