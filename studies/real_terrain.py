"""The Kot avalanche path beside AvaFrame com1DFA: cost, runout, footprint, and what the bed curvature does.

    python -m studies.real_terrain [--data ../shared/data/avaframe_kot] [--figure docs/figures/kot.png]

Runs ``studies/kot.toml``'s scene (plain Coulomb, mu = 0.5, the 5 m DEM with NODATA, the release polygon, the
AIMEC thalweg) with the solver's own stop rules, then the same to AvaFrame's stop time and with AvaFrame's stop
rule (kinetic energy below 1 % of its peak), and three variants of the bed curvature: the diagonal-only tensor
of the previous release (no twist term), none at all, and the normal curvature along the fall line from a
smoother stencil; last, AvaFrame's default friction mu = 0.155 on Kot and on an idealised parabola.  "Off the
path" is the affected area more than 150 m from ``path_aimec``: a flow that spills into a neighbouring gully.  Every row is scored against AvaFrame's peak thickness (``avaframe_mu0.5/pft.asc``) and its
runout measured along ``path_aimec`` the same way as AvaFrame's (``solver.thalweg``, peak thickness > 0.1 m).
AvaFrame's own figures are from the data's README; its runout and area are recomputed here from its map.
Timings are CPU seconds of the solver call on this machine, compile time excluded (a warm-up run first).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from ensemble.gis import thalweg_from_vector
from ensemble.inputs import build_member_inputs, member_path
from ensemble.plots import hillshade
from ensemble.study import load_study
from ensemble.task import member_scores
from solver import Scene, Terrain, simulate
from solver.deposit import path_summary
from solver.skill import scores
from solver.state import CXX, CXY, CYY
from solver.terrain import _facet_curvature
from solver.thalweg import Path as Thalweg
from solver.thalweg import runout_along_path

ROOT = Path(__file__).resolve().parent
DEFAULT_DATA = ROOT.parents[1] / "shared" / "data" / "avaframe_kot"
AVAFRAME = dict(stop=71.5, steps=715, cpu=32.7, vmax=44.9, hmax=6.84)     # the data's README
THRESHOLD = 0.1
OFF_PATH = 150.0        # m from path_aimec: a footprint farther out has left the gully AvaFrame's path follows


def _with_aux(scene: Scene, change) -> Scene:
    aux = scene.terrain.aux.copy()
    change(aux, scene.terrain)
    t = dataclasses.replace(scene.terrain, aux=aux)
    return Scene(t, scene.depth, walls=scene.walls, boundary=scene.edges, outside=scene.outside)


def _diagonal_only(aux, t):
    aux[CXX] = np.where(t.valid_mask, _facet_curvature(t.z, t.dx, 1), 0.0)
    aux[CYY] = np.where(t.valid_mask, _facet_curvature(t.z, t.dy, 0), 0.0)
    aux[CXY] = 0.0


def _none(aux, t):
    aux[[CXX, CYY, CXY]] = 0.0


def _fall_line(aux, t):
    """The normal curvature along the fall line, from central differences of central differences (a 5-cell
    stencil), for both axes: what a flow straight down the slope feels, smoothed over two cells."""
    p, q = np.gradient(t.z, t.dx, axis=1), np.gradient(t.z, t.dy, axis=0)
    zxx, zyy, zxy = np.gradient(p, t.dx, axis=1), np.gradient(q, t.dy, axis=0), np.gradient(p, t.dy, axis=0)
    g = np.maximum(np.hypot(p, q), 1e-12)
    a, b = -p / g, -q / g
    k = (zxx * a * a + 2 * zxy * a * b + zyy * b * b) / (np.sqrt(1 + p * p + q * q) * (1 + (p * a + q * b) ** 2))
    aux[CXX] = aux[CYY] = np.where(t.valid_mask, k, 0.0)
    aux[CXY] = 0.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--figure", type=Path, default=None, help="write the footprints over a hillshade (PNG)")
    ap.add_argument("--quick", action="store_true", help="only the solver's own run")
    args = ap.parse_args(argv)
    if not (args.data / "dem_5m.asc").exists():
        print(f"real_terrain: no Kot data in {args.data} (the shared data); nothing to compare")
        return 0
    study = load_study(ROOT / "kot.toml")
    values = dict(study.nominal_values(), phi_bed=float(study.material["phi_bed"]))
    scene, material, _, num = build_member_inputs(study, values)
    path = member_path(study, scene)
    t = scene.terrain
    ref_map = Terrain.from_file(args.data / "avaframe_mu0.5" / "pft.asc")
    ref_peak = np.where(ref_map.valid_mask, ref_map.z, 0.0)
    ref = runout_along_path(ref_peak, t.x, t.y, path, THRESHOLD)
    ref1 = runout_along_path(ref_peak, t.x, t.y, path, 1.0)
    print(f"Kot, {t.description}; release {scene.volume:.0f} m^3; mu = 0.5 plain Coulomb; order 1, cfl "
          f"{num['cfl']}; scored against AvaFrame's peak thickness > {THRESHOLD} m")
    simulate(scene, material, 1.0)          # compile (or load) the kernels outside the timings
    rows = [("AvaFrame com1DFA 2.1 (README; runout, area from its map)", None, None)]
    cases = [("runout, its own stop rules", scene, dict(t_end=num["t_end"]))]
    if not args.quick:
        cases += [
            ("  to AvaFrame's stop time, 71.5 s", scene, dict(t_end=AVAFRAME["stop"], stop_at_rest=False)),
            ("  AvaFrame's stop rule (KE < 1 % of peak)", scene,
             dict(t_end=num["t_end"], rest_ke_fraction=0.01, rest_duration=0.1)),
            ("  curvature without the twist term (before)", _with_aux(scene, _diagonal_only), dict(t_end=num["t_end"])),
            ("  fall-line curvature, 5-cell stencil", _with_aux(scene, _fall_line), dict(t_end=num["t_end"])),
            ("  no curvature", _with_aux(scene, _none), dict(t_end=num["t_end"])),
        ]
    results = {}
    for label, sc, kw in cases:
        t0 = time.process_time()
        r = simulate(sc, material, order=1, cfl=num["cfl"], deposit_threshold=THRESHOLD, **kw)
        cpu = time.process_time() - t0
        results[label] = r
        rows.append((label, r, cpu))
    head = ("| | stop (s) | steps (redone) | CPU (s) | runout > 0.1 m (m) | > 1 m (m) | travel angle | "
            "area > 0.1 m (ha) | > 1 m (ha) | off the path (ha) | peak speed (m/s) | CSI | HSS | TPR |")
    X, Y = np.meshgrid(t.x, t.y)
    _, dist = path.project(X.ravel(), Y.ravel())
    far = (dist.reshape(t.shape) > OFF_PATH) & t.valid_mask
    print(head)
    print("|" + " --- |" * (head.count("|") - 1))
    cell = t.dx * t.dy
    for label, r, cpu in rows:
        if r is None:
            print(f"| {label} | {AVAFRAME['stop']} | {AVAFRAME['steps']} | {AVAFRAME['cpu']} | {ref['runout_s']:.0f} | "
                  f"{ref1['runout_s']:.0f} | 31.6 | {ref['affected_area'] / 1e4:.2f} | "
                  f"{ref1['affected_area'] / 1e4:.2f} | "
                  f"{np.count_nonzero(far & (ref_peak > THRESHOLD)) * cell / 1e4:.2f} | "
                  f"{AVAFRAME['vmax']} | 1 | 1 | 1 |")
            continue
        a = path_summary(r, scene, THRESHOLD, THRESHOLD, path)
        a1 = path_summary(r, scene, 1.0, 1.0, path)
        s = member_scores(study, scene, r.max_depth > THRESHOLD)
        print(f"| {label} | {r.time:.1f} ({r.stop_reason}) | {r.steps} ({r.cfl_retries}) | {cpu:.1f} | "
              f"{a['runout_peak']:.0f} | {a1['runout_peak']:.0f} | {a['travel_angle_peak']:.1f} | "
              f"{a['affected_area'] / 1e4:.2f} | {a1['affected_area'] / 1e4:.2f} | "
              f"{np.count_nonzero(far & (r.max_depth > THRESHOLD)) * cell / 1e4:.2f} | {np.nanmax(r.max_speed):.1f} | "
              f"{s['csi']:.3f} | {s['hss']:.3f} | {s['tpr']:.3f} |")
    if args.figure is not None:
        _figure(args.figure, t, path, ref_peak, results, thalweg_from_vector(args.data / "path" / "path_aimec.shp"))
    if not args.quick:
        _low_friction(scene, material, path, num["cfl"])
    return 0


def _low_friction(scene, material, path, cfl):
    """AvaFrame's default friction mu = 0.155 on Kot (Coulomb and Voellmy, xi = 4000 m/s^2) and on an idealised
    parabola: the cases that did not finish before.  The parabola falls 1000 m over 2.5 km as
    z = 1000 (1 - x / 2500)^2 onto a flat, 500 m wide, 5 m cells, a 200 x 200 m release 1 m deep, open edges."""
    print("\n| mu = 0.155 | stop (s) | steps (redone) | CPU (s) | smallest step (s) | volume out | runout (m) | "
          "peak speed (m/s) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    phi = float(np.degrees(np.arctan(0.155)))
    x = np.arange(0.0, 4000.0, 5.0) + 2.5
    y = np.arange(-250.0, 250.0, 5.0) + 2.5
    X, Y = np.meshgrid(x, y)
    parabola = Terrain.from_dem(np.where(X < 2500.0, 1000.0 * (1.0 - X / 2500.0) ** 2, 0.0), dx=5.0)
    cases = [("Kot, coulomb", scene, dataclasses.replace(material, phi_bed=phi), path),
             ("Kot, voellmy xi = 4000", scene, dataclasses.replace(material, phi_bed=phi, rheology="voellmy",
                                                                  xi=4000.0), path),
             ("parabola, coulomb (4 km long)", Scene(parabola, np.where((X > 100) & (X < 300) & (np.abs(Y) < 100),
                                                                        1.0, 0.0), boundary="open"),
              dataclasses.replace(material, phi_bed=phi), Thalweg(np.array([[0.0, 0.0], [4000.0, 0.0]])))]
    for label, sc, mat, pth in cases:
        t0 = time.process_time()
        r = simulate(sc, mat, 600.0, cfl=cfl, deposit_threshold=THRESHOLD)
        cpu = time.process_time() - t0
        run = path_summary(r, sc, THRESHOLD, THRESHOLD, pth)["runout_peak"]
        dt_min = float(np.diff(np.concatenate([[0.0], r.history_time]))[:-1].min())
        print(f"| {label} | {r.time:.1f} ({r.stop_reason}) | {r.steps} ({r.cfl_retries}) | {cpu:.1f} | {dt_min:.3f} | "
              f"{r.mass_outflow / r.mass_initial:.3f} | {run:.0f} | {np.nanmax(r.max_speed):.1f} |")


def _figure(path_png: Path, t, path, ref_peak, results, drawn):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    shade = hillshade(np.where(t.valid_mask, t.z, np.nan), t.dx, t.dy)
    extent = (t.x[0] - t.dx / 2, t.x[-1] + t.dx / 2, t.y[0] - t.dy / 2, t.y[-1] + t.dy / 2)
    keys = [k for k in results if "before" in k or "own" in k or "no curvature" in k]
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 5.2), sharey=True)
    for ax, key in zip(np.atleast_1d(axes), keys):
        ax.imshow(shade, cmap="gray", origin="lower", extent=extent)
        mine = results[key].max_depth > THRESHOLD
        theirs = ref_peak > THRESHOLD
        rgba = np.zeros(t.shape + (4,))
        rgba[theirs & ~mine] = (0.1, 0.3, 1.0, 0.6)
        rgba[mine & ~theirs] = (1.0, 0.3, 0.0, 0.6)
        rgba[mine & theirs] = (0.2, 0.7, 0.2, 0.6)
        ax.imshow(rgba, origin="lower", extent=extent)
        ax.plot(drawn.xy[:, 0], drawn.xy[:, 1], "k--", lw=1)
        sc = scores(mine, theirs, valid=t.valid_mask)
        ax.set_title(f"{key.strip()}\nCSI {sc['csi']:.2f}", fontsize=9)
        ax.set_xlabel("x (m, EPSG:31287)")
    np.atleast_1d(axes)[0].set_ylabel("y (m)")
    fig.suptitle("peak thickness > 0.1 m: green both, blue AvaFrame only, orange runout only; dashed: path_aimec",
                 fontsize=9)
    fig.tight_layout()
    path_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path_png, dpi=110)
    print(f"figure: {path_png}")


if __name__ == "__main__":
    raise SystemExit(main())
