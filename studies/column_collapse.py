"""Axisymmetric sand columns collapsing on a flat bed, beside the runout law of Lube et al. (2004).

    python -m studies.column_collapse [--aspect 0.5 1 2] [--cells 16] [--k-strain 0.04 0]

A cylinder of the flume sand (radius r0 = 5 cm, height a r0) is released at rest on a horizontal bed.  Lube,
Huppert, Sparks and Hallworth (2004, J. Fluid Mech. 508, 175-199) measured, for several granular materials, a final
runout r_inf with ``(r_inf - r0) / r0 = 1.24 a`` for a < 1.7 and ``1.6 a^(1/2)`` above.  The edge of the deposit
here is the farthest cell centre thicker than one grain (``Material.grain_diameter``), averaged over the eight
grid directions (the x, y axes and diagonals) to lessen the staircase of the grid.  Printed per aspect ratio and
per mobilisation strain: Lube's value; the normalised runout, stop rule, deposition time and moving volume
fraction where the default rules stop the run; and the same run carried on to ``t_end``: its runout, when all
motion ceased (NaN: still moving) and the fraction still moving.

Known limit: a depth-averaged Coulomb model has no vertical structure, so a tall column collapses as a shallow
wave; its runout is too long for a > 1 (Kerswell 2005, Phys. Fluids 17, 057101; Mangeney-Castelnau et al. 2005).
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from solver import Scene, Terrain, simulate

from .experiments import SAND

R0 = 0.05                          # m, column radius


def lube_runout(a: float) -> float:
    """(r_inf - r0) / r0 of Lube et al. (2004) for an axisymmetric column of aspect ratio a = h0 / r0."""
    return 1.24 * a if a < 1.7 else 1.6 * math.sqrt(a)


def column_scene(a: float, cells: int) -> Scene:
    """A column of radius R0 and height a R0, ``cells`` cells per radius, on a bed wide enough for twice Lube's
    runout."""
    dx = R0 / cells
    half = R0 * (1.0 + 2.0 * lube_runout(a)) + 4 * dx
    n = 2 * int(math.ceil(half / dx))
    t = Terrain.from_dem(np.zeros((n, n)), dx=dx, x0=-n * dx / 2, y0=-n * dx / 2)
    X, Y = np.meshgrid(t.x, t.y)
    return Scene(t, np.where(np.hypot(X, Y) < R0, a * R0, 0.0), boundary="open")


def deposit_radius(depth: np.ndarray, terrain: Terrain, threshold: float) -> float:
    """Mean over the eight grid directions of the farthest distance from the centre, along that ray of cells,
    of a cell thicker than ``threshold`` (m)."""
    X, Y = np.meshgrid(terrain.x, terrain.y)
    r, theta = np.hypot(X, Y), np.arctan2(Y, X)
    reach = []
    for k in range(8):
        d = np.angle(np.exp(1j * (theta - k * math.pi / 4)))      # angle to the ray, in (-pi, pi]
        on_ray = (np.abs(d) * r <= 0.5 * terrain.dx * math.sqrt(2)) & (depth > threshold)
        reach.append(r[on_ray].max() if on_ray.any() else 0.0)
    return float(np.mean(reach))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m studies.column_collapse", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--aspect", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    ap.add_argument("--cells", type=int, default=16, help="cells per column radius (default 16)")
    ap.add_argument("--k-strain", type=float, nargs="+", default=[SAND.k_strain, 0.0],
                    help="mobilisation strains to compare (0: the paper's instantaneous switch)")
    ap.add_argument("--t-end", type=float, default=5.0)
    a = ap.parse_args(argv)
    print(f"{'a':>5} {'k_strain':>8} {'Lube':>6} {'(r-r0)/r0':>9} {'stop':>10} {'at (s)':>7} {'deposited (s)':>13} "
          f"{'moving':>7} | {'run on to t_end: (r-r0)/r0':>27} {'rest (s)':>8} {'moving':>7}")
    for aspect in a.aspect:
        scene = column_scene(aspect, a.cells)
        for ks in a.k_strain:
            mat = dataclasses.replace(SAND, k_strain=ks)
            r = simulate(scene, mat, a.t_end, deposit_threshold=mat.grain_diameter)
            on = simulate(scene, mat, a.t_end, deposit_threshold=mat.grain_diameter, stop_at_rest=False)
            runout = (deposit_radius(r.depth, scene.terrain, mat.grain_diameter) - R0) / R0
            runout_on = (deposit_radius(on.depth, scene.terrain, mat.grain_diameter) - R0) / R0
            print(f"{aspect:5.2f} {ks:8.3f} {lube_runout(aspect):6.2f} {runout:9.2f} {r.stop_reason:>10} "
                  f"{r.time:7.2f} {r.deposition_time:13.2f} {r.moving_fraction:7.3f} | {runout_on:27.2f} "
                  f"{on.rest_time:8.2f} {on.moving_fraction:7.3f}")


if __name__ == "__main__":
    main()
