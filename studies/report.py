"""Run an experiment, store what it produced, and turn stored results into pictures and a text report.

Running and analysing are separate: :func:`run` writes ``result.npz`` (every field the analysis needs, with the
grid), and :func:`analyze` reads only that file, so the figures and report can be remade from stored results
(``python -m studies.<name> --analyze-only FOLDER``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from solver import __version__, simulate
from solver.deposit import deposit_summary, front_position

from .experiments import EXPERIMENTS, Experiment


def _when(t, otherwise: str) -> str:
    """``t`` in seconds, or ``otherwise`` where it is missing or NaN."""
    return otherwise if t is None or not np.isfinite(t) else f"at t = {t:.2f} s"


def run(exp: Experiment, out: Path, dx: float | None = None, order: int = 1, snouts: str | None = None,
        k_strain: float | None = None, snout_criterion: str | None = None) -> Path:
    """Simulate the nominal experiment and store the result arrays in ``out/result.npz``.

    ``snouts`` ("drained" or "hydrostatic") and ``snout_criterion`` ("gradient", "step", "none") override the
    experiment's pore-pressure closure (None: the experiment's own, drained snouts on the gradient criterion)."""
    out.mkdir(parents=True, exist_ok=True)
    scene = exp.scene(dx)
    material = exp.material if k_strain is None else replace(exp.material, k_strain=k_strain)
    pp = exp.closure(snouts, snout_criterion)
    t = scene.terrain
    step = exp.map_times[0] / 4
    save = np.round(np.arange(step, exp.t_end + 1e-9, step), 9)
    t0 = time.perf_counter()
    r = simulate(scene, material, exp.t_end, order=order, pore_pressure=pp, save_times=save,
                 gauges=[(g, 0.0) for g in exp.gauges], deposit_threshold=exp.threshold)
    wall = time.perf_counter() - t0
    summary = deposit_summary(r, t, exp.threshold, origin_x=exp.release_x)
    meta = dict(name=exp.name, description=exp.description, citation=exp.citation, dx=t.dx, order=order,
                version=__version__, wall_time_s=wall, solver_wall_time_s=r.wall_time, steps=r.steps,
                cell_updates=r.cell_updates, stop_reason=r.stop_reason, stop_rule=r.stop_rule, time=r.time,
                deposition_time=r.deposition_time, rest_time=r.rest_time, moving_fraction=r.moving_fraction,
                drained_snouts=bool(pp is not None and pp.drained_snouts),
                snout_criterion=pp.snout_criterion if pp is not None else None, k_strain=material.k_strain,
                summary=summary, settings=r.settings)
    np.savez_compressed(
        out / "result.npz", x=t.x, y=t.y, z=t.z, depth=r.depth, u=r.u, v=r.v, max_depth=r.max_depth,
        max_speed=r.max_speed, arrival_time=r.arrival_time, walls=scene.walls, depth0=scene.depth,
        snapshot_times=r.snapshot_times, snapshots=r.snapshots.astype(np.float32),
        gauge_times=r.gauge_times,
        gauge_depth=r.gauge_depth if r.gauge_depth is not None else np.zeros((0, 0)),
        gauge_x=np.asarray(exp.gauges, float), lam=r.lam,
        lam_at_rest=r.lam_at_rest if r.lam_at_rest is not None else np.full(t.shape, np.nan),
        history_time=r.history_time, history_moving=r.history_moving, history_ke=r.history_ke,
        meta=json.dumps(meta, default=float))
    return out / "result.npz"


def _load(folder: Path):
    d = np.load(folder / "result.npz", allow_pickle=False)
    return d, json.loads(str(d["meta"]))


def _isopach(ax, x, y, h, walls, interval, title, units_cm):
    scale = 100.0 if units_cm else 1.0
    top = max(float(h.max()), interval * 1.01)
    levels = np.arange(interval, top + interval, interval)
    X, Y = np.meshgrid(x * scale, y * scale)
    cs = ax.contourf(X, Y, h * 1000.0 if units_cm else h * 100, levels=(levels * (1000 if units_cm else 100)),
                     cmap="viridis")
    ax.contour(X, Y, h, levels=levels, colors="k", linewidths=0.3)
    if walls is not None and walls.any():
        ax.contourf(X, Y, walls.astype(float), levels=[0.5, 1.5], colors=["0.3"])
    ax.set_title(title, fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlabel("x along the bed (%s)" % ("cm" if units_cm else "m"), fontsize=8)
    ax.set_ylabel("y (%s)" % ("cm" if units_cm else "m"), fontsize=8)
    return cs


def _stopping_figure(plt, folder: Path, d, meta) -> None:
    """``stopping.png``: the volume fraction moving and the kinetic energy over its peak against time, with the
    deposition and rest times marked."""
    th, mv, ke = d["history_time"], d["history_moving"], d["history_ke"]
    fig, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")
    ax.semilogy(th, np.maximum(mv, 1e-6), label="volume fraction moving")
    ax.semilogy(th, np.maximum(ke / max(float(ke.max()), 1e-300), 1e-6), label="kinetic energy / peak")
    for key, style in (("deposition_time", "--"), ("rest_time", ":")):
        tk = meta.get(key)
        if tk is not None and np.isfinite(tk):
            ax.axvline(tk, color="k", ls=style, lw=1, label=f"{key.replace('_', ' ')} {tk:.2f} s")
    ax.set_ylim(1e-6, 1.5)
    ax.set_xlabel("time since release (s)")
    ax.set_title(f"{meta['name']}: how the flow stops ({meta['stop_reason']} at {meta['time']:.2f} s)")
    ax.legend(fontsize=8)
    fig.savefig(folder / "stopping.png", dpi=110)
    plt.close(fig)


def analyze(folder: Path) -> dict:
    """Figures and ``report.txt`` from ``folder/result.npz``; returns the report as a dict."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d, meta = _load(folder)
    exp = EXPERIMENTS[meta["name"]]
    sand = exp.kind == "sand"
    x, y, walls = d["x"], d["y"], d["walls"]
    dx = float(meta["dx"])
    times, snaps = d["snapshot_times"], d["snapshots"]
    sel = [int(np.argmin(np.abs(times - tm))) for tm in exp.map_times if tm < float(meta["time"]) - 1e-9]
    # restrict maps to where anything ever went
    ever = d["max_depth"] > exp.threshold * 0.5
    cols = np.flatnonzero(ever.any(axis=0))
    rows = np.flatnonzero(ever.any(axis=1))
    cs = slice(max(0, cols[0] - 4), cols[-1] + 5)
    rs = slice(max(0, rows[0] - 2), rows[-1] + 3)
    panels = [(times[k], snaps[k]) for k in sel] + [(float(meta["time"]), d["depth"])]
    n = len(panels)
    aspect = (y[rs][-1] - y[rs][0] + dx) / (x[cs][-1] - x[cs][0] + dx)
    fig, axes = plt.subplots(n, 1, figsize=(9, 0.8 + n * (0.75 + 7.0 * aspect)), squeeze=False, layout="constrained")
    for ax, (tm, h) in zip(axes[:, 0], panels):
        label = "t = %.2f s" % tm if tm < float(meta["time"]) else "final, t = %.2f s (%s)" % (tm, meta["stop_reason"])
        c = _isopach(ax, x[cs], y[rs], h[rs, cs], walls[rs, cs], exp.contour,
                     f"{exp.name}: thickness, {exp.contour * (1000 if sand else 100):g} "
                     f"{'mm' if sand else 'cm'} isopachs, {label}", sand)
    fig.colorbar(c, ax=axes[:, 0].tolist(), label="thickness (%s)" % ("mm" if sand else "cm"), shrink=0.5)
    fig.savefig(folder / "isopachs.png", dpi=110)
    plt.close(fig)
    if "history_time" in d.files and d["history_time"].size:
        _stopping_figure(plt, folder, d, meta)

    if not sand:
        lam = d["lam_at_rest"]
        fig, ax = plt.subplots(figsize=(9, 3))
        X, Y = np.meshgrid(x[cs], y[rs])
        m = ax.pcolormesh(X, Y, np.where(d["depth"][rs, cs] > exp.threshold, lam[rs, cs], np.nan), cmap="magma",
                          vmin=0.0, vmax=0.9, shading="auto")
        ax.contour(X, Y, d["depth"][rs, cs], levels=[exp.threshold], colors="c", linewidths=0.8)
        fig.colorbar(m, ax=ax, label="λ when the cell came to rest (1)")
        ax.set_aspect("equal")
        ax.set_xlabel("x along the bed (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{exp.name}: basal pore-pressure ratio at deposition (cyan: {exp.threshold * 100:g} cm isopach)",
                     fontsize=9)
        fig.savefig(folder / "lambda_at_deposition.png", dpi=110)
        plt.close(fig)
        fig, ax = plt.subplots(figsize=(8, 4))
        for k, gx in enumerate(d["gauge_x"]):
            ax.plot(d["gauge_times"], d["gauge_depth"][:, k], label=f"x = {gx:g} m")
        ax.set_xlabel("time since gate opening (s)")
        ax.set_ylabel("flow depth normal to the bed (m)")
        ax.set_title(f"{exp.name}: depth at the centre-line gauges")
        ax.legend()
        ax.grid(alpha=0.3)
        fig.savefig(folder / "gauges.png", dpi=110)
        plt.close(fig)

    fronts = [(float(tm), front_position(h, _Grid(x, y, dx), exp.threshold)) for tm, h in zip(times, snaps)]
    s = meta["summary"]
    unit, f = ("cm", 100.0) if sand else ("m", 1.0)
    lines = [f"{exp.name}: {exp.description}", f"source: {exp.citation}",
             f"grid {len(y)} x {len(x)} cells of {dx * f:g} {unit}, order {meta['order']}, runout {__version__}",
             f"run time {meta['wall_time_s']:.1f} s wall on this machine ({meta['steps']} steps, "
             f"{meta['cell_updates'] / 1e6:.1f} M cell updates)",
             f"stopped at t = {meta['time']:.2f} s by rule '{meta['stop_reason']}': {meta['stop_rule']}",
             f"deposit formed {_when(meta.get('deposition_time'), 'by no time (not by the end)')}; all motion "
             f"ceased {_when(meta.get('rest_time'), 'by no time (still moving at the end)')}; volume fraction "
             f"still moving at the end {meta.get('moving_fraction', float('nan')):.3f}", "",
             "front (distal x with thickness above %g %s) over time:" % (exp.threshold * f, unit)]
    step = max(1, len(fronts) // 16)
    lines += [f"  t = {tm:6.2f} s   x_front = {xf * f:8.2f} {unit}" for tm, xf in fronts[::step]]
    lines += ["", f"deposit (thickness > {exp.threshold * f:g} {unit}):",
              f"  runout (distal limit)  {s['runout'] * f:.2f} {unit}",
              f"  rear (proximal limit)  {s['rear'] * f:.2f} {unit}",
              f"  length x width         {s['length'] * f:.2f} x {s['width'] * f:.2f} {unit}",
              f"  area                   {s['area'] * f * f:.1f} {unit}^2",
              f"  volume on the grid     {s['volume'] * f ** 3:.4g} {unit}^3 of {s['mass_initial'] * f ** 3:.4g}",
              f"  max thickness          {s['max_thickness'] * f:.2f} {unit}",
              f"  centroid               ({s['centroid_x'] * f:.2f}, {s['centroid_y'] * f:.2f}) {unit}",
              f"  travel angle           {s['travel_angle']:.1f} deg (release centroid to distal limit)",
              f"  volume balance         out {s['mass_outflow'] * f ** 3:.4g} {unit}^3, relative error "
              f"{s['mass_error']:.1e}"]
    if not sand:
        lam = d["lam_at_rest"][d["depth"] > exp.threshold]
        lam = lam[np.isfinite(lam)]
        if lam.size:
            lines.append(f"  lambda at deposition   median {np.median(lam):.2f}, range {lam.min():.2f}-{lam.max():.2f}")
        for k, gx in enumerate(d["gauge_x"]):
            g = d["gauge_depth"][:, k]
            arr = d["gauge_times"][np.argmax(g > 0.01)] if (g > 0.01).any() else math.nan
            lines.append(f"  gauge x = {gx:g} m: front arrives t = {arr:.2f} s, peak depth {g.max():.2f} m")
    text = "\n".join(lines) + "\n"
    (folder / "report.txt").write_text(text)
    return dict(meta=meta, fronts=fronts, text=text)


class _Grid:
    """The little of a Terrain that front_position needs, rebuilt from stored coordinates."""

    def __init__(self, x, y, dx):
        self.x, self.y, self.dx = x, y, dx


def main(name: str, argv=None) -> None:
    ap = argparse.ArgumentParser(prog=f"python -m studies.{name}", description=EXPERIMENTS[name].description)
    ap.add_argument("--out", type=Path, default=Path("results") / name, help="folder for results and pictures")
    ap.add_argument("--dx", type=float, default=None, help="cell size (m); default the paper's")
    ap.add_argument("--order", type=int, default=1)
    ap.add_argument("--snouts", choices=("drained", "hydrostatic"), default=None,
                    help="what coarse snouts relax towards: lambda = 0 (drained, the debris-flow default) or "
                         "rho_f / rho (hydrostatic, physics.md)")
    ap.add_argument("--snout-criterion", choices=("gradient", "step", "none"), default=None,
                    help="what fall of depth makes a coarse snout (default gradient > 0.001)")
    ap.add_argument("--k-strain", type=float, default=None,
                    help="mobilisation strain of k (default the material's, 0.04; 0: the paper's instantaneous "
                         "switch)")
    ap.add_argument("--analyze-only", action="store_true", help="remake figures and report from stored results")
    a = ap.parse_args(argv)
    try:
        if not a.analyze_only:
            run(EXPERIMENTS[name], a.out, a.dx, a.order, a.snouts, a.k_strain, a.snout_criterion)
        rep = analyze(a.out)
    except (ValueError, FileNotFoundError) as exc:
        raise SystemExit(f"error: {exc}") from None
    print(rep["text"], end="")
    print(f"pictures and report in {a.out}/")
