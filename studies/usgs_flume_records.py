"""The USGS flume's measured gauge records beside each reading of the pore-pressure closure.

    python -m studies.usgs_flume_records [--dx 0.25] [--out results/usgs_flume_records] [--records CSV]
                                         [--readings drained,hydrostatic,...] [--analyze-only]

Runs the unconfined USGS flume experiment (``studies.experiments``, Table 1 material, the paper's D_body, D_snout
and ramp) once per reading of the closure (:data:`READINGS`), records depth and λ at the measured cross sections
(2, 32 and 66 m), and sets them beside the ensemble-mean records with their standard deviations
(``../shared/data/usgs_flume/sg_smooth_gauges.csv``, or ``--records``; without them the study says so and reports
the runs alone).  Every number in the table comes from :func:`solver.hydrograph.summarize`, applied alike to the
records and to the runs.  No parameter is chosen by this comparison: each comes from Table 1, the paper's text or
the records' README, and the readings are reported side by side, not picked by their fit.

Writes ``runs.npz`` (gauge series, snout-share histories, deposit figures), ``records.png`` and ``report.txt``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from solver import simulate
from solver.deposit import deposit_summary
from solver.hydrograph import run_summary, summarize

from .experiments import EXPERIMENTS

GAUGES = (2.0, 32.0, 66.0)             # m downslope of the gate: the measured cross sections
# each reading: what it changes of the experiment's PorePressure, and where it comes from
READINGS = {
    "drained": (dict(drained_snouts=True), "snouts relax towards 0, gradient criterion 0.001 (the studies' "
                                           "default; paper sec. 2.3: coarse snouts sustain little pore pressure)"),
    "hydrostatic": (dict(drained_snouts=False), "snouts relax towards hydrostatic rho_f/rho (physics.md sec. 7)"),
    "drained-step": (dict(drained_snouts=True, snout_criterion="step"), "drained snouts, a 1 cm depth fall "
                                                                         "across a cell makes a snout"),
    "drained-any": (dict(drained_snouts=True, snout_criterion="none"), "drained snouts, any fall of depth in "
                                                                        "the flow direction makes a snout"),
    "all-drained": (dict(lambda_hydrostatic=0.0), "everything relaxes towards 0 (a drained surface over the "
                                                  "whole flow)"),
    # a separate model, not a reading of the closure: its own parameter table (studies.experiments.DILATANCY)
    "dilatancy": (None, "the dilatancy model of George & Iverson (2014), D-Claw's parameter table for these "
                        "releases (phi_bed 40.7 deg, m0 0.61, m_crit 0.64, k 5e-9 m2, a 0.03, mu 0.01 Pa s)"),
}
DEFAULT_RECORDS = Path(__file__).resolve().parents[2] / "shared" / "data" / "usgs_flume" / "sg_smooth_gauges.csv"
EXPERIMENT = "usgs_flume_unconfined"
T_END = 40.0                           # s: the records end at 25 s; the deposit has formed by then


def records_path(given: Path | None) -> Path:
    return Path(given or os.environ.get("RUNOUT_USGS_RECORDS") or DEFAULT_RECORDS)


def load_records(path: Path) -> dict[float, dict[str, np.ndarray]]:
    """{x: {t, h, sd_h, sigma, sd_sigma, p, sd_p}} from the records CSV (empty stress columns read as NaN)."""
    out: dict[float, dict[str, list]] = {}
    names = dict(t="t_s", h="h_m", sd_h="sd_h_m", sigma="sigma_kpa", sd_sigma="sd_sigma_kpa", p="pbed_kpa",
                 sd_p="sd_pbed_kpa")
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            rec = out.setdefault(float(row["x_m"]), {k: [] for k in names})
            for k, col in names.items():
                rec[k].append(float(row[col]) if row[col] not in ("", None) else math.nan)
    return {x: {k: np.asarray(v) for k, v in rec.items()} for x, rec in out.items()}


def record_summaries(records) -> dict[float, dict]:
    out = {}
    for x, r in records.items():
        has_stress = np.isfinite(r["sigma"]).any()
        out[x] = summarize(r["t"], r["h"], r["sigma"] if has_stress else None,
                           r["p"] if has_stress else None).as_dict()
    return out


def run(out: Path, dx: float | None, readings: list[str]) -> Path:
    """One run per reading; gauge series and summaries in ``out/runs.npz``."""
    exp = EXPERIMENTS[EXPERIMENT]
    scene = exp.scene(dx)
    if not 0.9 * 9.9 < scene.volume < 1.1 * 9.9:
        raise ValueError(f"dx = {scene.terrain.dx:g} m does not resolve the 2 m wide flume and its 9.9 m^3 release "
                         f"({scene.volume:.3g} m^3 on the grid): use dx <= 1 m")
    arrays, meta = {}, dict(dx=scene.terrain.dx, experiment=EXPERIMENT, gauges=GAUGES, readings={})
    for name in readings:
        change, source = READINGS[name]
        model = exp if change is not None else EXPERIMENTS["usgs_flume_dilatancy"]
        pp = replace(exp.pore_pressure, **change) if change is not None else model.pore_pressure
        t0 = time.perf_counter()
        r = simulate(scene, model.material, T_END, pore_pressure=pp, gauges=[(g, 0.0) for g in GAUGES],
                     deposit_threshold=exp.threshold)
        wall = time.perf_counter() - t0
        s = deposit_summary(r, scene.terrain, exp.threshold, origin_x=exp.release_x)
        share = r.history_snout[np.isfinite(r.history_snout)]
        meta["readings"][name] = dict(
            source=source, wall_time_s=wall, steps=r.steps, stop_reason=r.stop_reason, time=r.time,
            runout=s["runout"], max_thickness=s["max_thickness"], outflow_fraction=r.mass_outflow / r.mass_initial,
            snout_share_mean=float(share.mean()) if share.size else math.nan,
            snout_share_max=float(share.max()) if share.size else math.nan,
            gauges={f"{g:g}": run_summary(r.gauge_times, r.gauge_depth[:, k], r.gauge_lambda[:, k]).as_dict()
                    for k, g in enumerate(GAUGES)})
        arrays[f"{name}/t"] = r.gauge_times
        arrays[f"{name}/h"] = r.gauge_depth
        arrays[f"{name}/lam"] = r.gauge_lambda
        arrays[f"{name}/history_t"] = r.history_time
        arrays[f"{name}/history_snout"] = r.history_snout
        print(f"  {name}: {r.steps} steps, {wall:.0f} s, {r.stop_reason} at {r.time:.1f} s")
    out.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out / "runs.npz", meta=json.dumps(meta, default=float), **arrays)
    return out / "runs.npz"


def _row(label, g, ref=None) -> str:
    def num(key, fmt):
        v = g[key]
        text = "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)
        if ref is not None and key != "surges" and text != "-" and math.isfinite(ref[key]):
            text += f" ({v - ref[key]:+{fmt}})"
        return text
    return (f"| {label} | {num('arrival', '.2f')} | {num('peak_depth', '.3f')} | {num('time_above', '.2f')} | "
            f"{g['surges']} | {num('lambda_front', '.2f')} | {num('lambda_body', '.2f')} |")


def analyze(out: Path, records_file: Path) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = np.load(out / "runs.npz", allow_pickle=False)
    meta = json.loads(str(d["meta"]))
    have = records_file.exists()
    records = load_records(records_file) if have else {}
    ref = record_summaries(records) if have else {}
    lines = [f"USGS flume, unconfined, {meta['dx']:g} m cells: gauge records against each reading of the "
             f"pore-pressure closure", ""]
    if not have:
        lines += [f"records not found at {records_file} (give --records or RUNOUT_USGS_RECORDS): the runs alone", ""]
    lines += ["| reading | runout (m) | max deposit (m) | left the grid | wet cells flagged, mean / max | steps | "
              "wall (s) |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for name, m in meta["readings"].items():
        runout = f"{m['runout']:.1f}" if math.isfinite(m["runout"]) else "no deposit"
        flagged = f"{m['snout_share_mean']:.0%} / {m['snout_share_max']:.0%}" if math.isfinite(
            m["snout_share_mean"]) else "- (no snouts in this model)"
        lines.append(f"| {name} | {runout} | {m['max_thickness']:.3f} | {m['outflow_fraction']:.0%} | {flagged} | "
                     f"{m['steps']} | {m['wall_time_s']:.1f} |")
    for g in GAUGES:
        key = f"{g:g}"
        lines += ["", f"gauge x = {g:g} m (in brackets: run minus records)", "",
                  "| | arrival (s) | peak depth (m) | time above 5 cm (s) | surges | λ front | λ body |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        r = ref.get(g)
        if r is not None:
            lines.append(_row("records", r))
        for name, m in meta["readings"].items():
            lines.append(_row(name, m["gauges"][key], r))
    lines += ["", "definitions: solver.hydrograph (arrival at 1 cm, surges of prominence >= 10 % of the peak "
              "after a 0.2 s running mean, λ = sum p / sum sigma over the first 0.2 s after arrival (front) and "
              "behind it while deeper than 5 cm (body))"]
    for name, m in meta["readings"].items():
        lines.append(f"  {name}: {m['source']}")

    fig, axes = plt.subplots(len(GAUGES), 2, figsize=(11, 2.6 * len(GAUGES)), layout="constrained",
                             squeeze=False)
    for k, g in enumerate(GAUGES):
        ax_h, ax_l = axes[k]
        rec = records.get(g)
        if rec is not None:
            ax_h.fill_between(rec["t"], rec["h"] - rec["sd_h"], rec["h"] + rec["sd_h"], color="0.85",
                              label="records ± SD")
            ax_h.plot(rec["t"], rec["h"], color="k", lw=1.2, label="records, mean")
            if np.isfinite(rec["sigma"]).any():
                with np.errstate(invalid="ignore", divide="ignore"):
                    lam = np.where(rec["sigma"] > 0.5, rec["p"] / rec["sigma"], np.nan)
                ax_l.plot(rec["t"], lam, color="k", lw=0.8, label="records, p / σ (σ > 0.5 kPa)")
        for name in meta["readings"]:
            t, h, lam = d[f"{name}/t"], d[f"{name}/h"][:, k], d[f"{name}/lam"][:, k]
            ax_h.plot(t, h, lw=1, label=name)
            ax_l.plot(t, np.where(h > 0.01, lam, np.nan), lw=1, label=name)
        ax_h.set_xlim(0, 25)
        ax_l.set_xlim(0, 25)
        ax_l.set_ylim(-0.1, 2.0)
        ax_h.set_ylabel(f"depth at {g:g} m (m)")
        ax_l.set_ylabel(f"λ at {g:g} m")
        ax_h.grid(alpha=0.3)
        ax_l.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[-1, 1].legend(fontsize=7)
    axes[-1, 0].set_xlabel("time since the gate opened (s)")
    axes[-1, 1].set_xlabel("time since the gate opened (s)")
    fig.suptitle("USGS flume, unconfined: measured records (sand-gravel, smooth bed) and the closure's readings")
    fig.savefig(out / "records.png", dpi=100)
    plt.close(fig)
    text = "\n".join(lines) + "\n"
    (out / "report.txt").write_text(text)
    return text


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m studies.usgs_flume_records", description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results") / "usgs_flume_records")
    ap.add_argument("--dx", type=float, default=None, help="cell size (m); default the paper's 0.25")
    ap.add_argument("--records", type=Path, default=None, help=f"records CSV (default {DEFAULT_RECORDS})")
    ap.add_argument("--readings", default=",".join(READINGS),
                    help=f"comma-separated readings to run, of {', '.join(READINGS)}")
    ap.add_argument("--analyze-only", action="store_true", help="remake the figure and table from runs.npz")
    a = ap.parse_args(argv)
    readings = [r.strip() for r in a.readings.split(",") if r.strip()]
    bad = [r for r in readings if r not in READINGS]
    if bad or not readings:
        ap.error(f"--readings: unknown {', '.join(bad) or '(none given)'}; the readings are {', '.join(READINGS)}")
    if a.dx is not None and not (math.isfinite(a.dx) and 0.03 <= a.dx <= 1.0):
        ap.error(f"--dx must lie in [0.03, 1] m (the flume is 2 m wide), got {a.dx}")
    try:
        if not a.analyze_only:
            run(a.out, a.dx, readings)
        print(analyze(a.out, records_path(a.records)), end="")
    except (ValueError, FileNotFoundError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    print(f"figure and report in {a.out}/")


if __name__ == "__main__":
    main()
