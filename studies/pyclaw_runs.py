"""PyClaw (Clawpack 5.14, classic wave-propagation, Fortran kernels) on the work-precision study's shallow-water
problems, for :mod:`studies.work_precision`: the same domain, grid, initial depth, end time and error against the
same exact or reference solution as the project's runs.

    pip install .[bench]        # builds Clawpack from source: needs gfortran

Variants (``VARIANTS``): the HLLE solver at first order, HLLE with the MC limiter at second order, and the Roe
solver with entropy fix and the MC limiter at second order, unsplit with both transverse corrections
(corner-transport upwind, ``transverse_waves = 2``) and dimensionally split (Godunov splitting, PyClaw's
``dimensional_split``); the HLLE ones are unsplit without transverse waves.  CTU and splitting are what let a
Courant number approach 1 in each direction at once.  Extrapolation
(outflow) at every edge, as the project's open edges; ``cfl_desired`` / ``cfl_max`` 0.9 / 1.0, and 0.45 / 0.5 for
the unsplit 2-D runs without transverse waves (PyClaw's recommended values; at 0.9 HLLE blows up); the first
step is sized from the release's gravity-wave speed so that it is not rejected.

A run whose depth ends non-finite (or that raises) is reported with error ``nan``: Roe and second-order HLLE
meet dry or nearly dry beds with a negative or zero depth, from which their wave speeds are not real.

Time is the wall time of ``solver.evolve_to_time`` alone, on the thread that calls it (the Fortran kernels here are
not threaded); setting up the solution and the Riemann solver is left out, as the project's compile time is.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

VARIANTS = {
    "PyClaw HLLE o1": dict(solver="hlle", order=1, transverse=0),
    "PyClaw HLLE o2 MC": dict(solver="hlle", order=2, transverse=0),
    "PyClaw Roe o2 MC (CTU)": dict(solver="roe", order=2, transverse=2),
    "PyClaw Roe o2 MC (split)": dict(solver="roe", order=2, transverse=0, split=True),
}
G = 9.81


def available() -> bool:
    try:
        import clawpack.pyclaw  # noqa: F401
        import clawpack.riemann  # noqa: F401
    except ImportError:
        return False
    return True


def _solver(dim: int, variant: dict):
    from clawpack import pyclaw, riemann
    rs = {(1, "hlle"): riemann.shallow_hlle_1D, (1, "roe"): riemann.shallow_roe_with_efix_1D,
          (2, "hlle"): riemann.shallow_hlle_2D, (2, "roe"): riemann.shallow_roe_with_efix_2D}[dim, variant["solver"]]
    solver = (pyclaw.ClawSolver1D if dim == 1 else pyclaw.ClawSolver2D)(rs)
    solver.order = variant["order"]
    solver.limiters = pyclaw.limiters.tvd.MC if variant["order"] == 2 else pyclaw.limiters.tvd.minmod
    if dim == 2:
        solver.dimensional_split = bool(variant.get("split", False))
        solver.transverse_waves = variant["transverse"]
    solver.all_bcs = pyclaw.BC.extrap
    # PyClaw's recommended Courant numbers: 0.9 / 1.0 with the transverse corrections (and in 1-D), 0.45 / 0.5
    # unsplit without them (at 0.9 HLLE blows up on the wet bed)
    unsplit_plain = dim == 2 and variant["transverse"] == 0 and not variant.get("split", False)
    solver.cfl_desired, solver.cfl_max = (0.45, 0.5) if unsplit_plain else (0.9, 1.0)
    solver.max_steps = 100_000
    return solver


def run(x_edges: tuple, y_edges: tuple | None, h0: np.ndarray, t_end: float, variant: dict, repeat: int,
        h_wave: float):
    """``(depth at t_end, median wall s, steps)`` of one PyClaw variant from the depth ``h0`` at rest on the cells of
    ``x_edges`` (and ``y_edges``: ``(lower, upper)``); ``h_wave``: the depth whose gravity-wave speed sizes the
    first step.  The depth is all ``nan`` where the run failed."""
    from clawpack import pyclaw
    dim = 1 if y_edges is None else 2
    ny, nx = (1, h0.shape[-1]) if dim == 1 else h0.shape
    dims = [pyclaw.Dimension(x_edges[0], x_edges[1], nx, name="x")]
    if dim == 2:
        dims.append(pyclaw.Dimension(y_edges[0], y_edges[1], ny, name="y"))
    dx = (x_edges[1] - x_edges[0]) / nx
    times, depth, steps = [], None, 0
    for _ in range(repeat):
        solver = _solver(dim, variant)
        solver.dt_initial = 0.5 * dx / math.sqrt(G * h_wave)
        domain = pyclaw.Domain(dims)
        state = pyclaw.State(domain, 2 + dim)
        state.problem_data["grav"] = G
        state.problem_data["dry_tolerance"] = 1e-3      # read by some of the solvers; not by these
        state.problem_data["efix"] = True
        state.q[...] = 0.0
        # PyClaw's arrays are (field, x, y); the project's (y, x)
        state.q[0] = h0.reshape(-1) if dim == 1 else h0.T
        sol = pyclaw.Solution(state, domain)
        solver.setup(sol)
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                status = solver.evolve_to_time(sol, t_end)
            h = np.array(sol.state.q[0], dtype=float)
            steps = int(status["numsteps"])
        except Exception:       # a dry bed: PyClaw's solvers give up with an exception of their own
            h, steps = np.full(h0.shape, np.nan), -1
        times.append(time.perf_counter() - t0)
        depth = h.reshape(h0.shape) if dim == 1 else h.T
        if not np.all(np.isfinite(depth)):
            depth = np.full(h0.shape, np.nan)
            break
    return depth, float(np.median(times)), steps
