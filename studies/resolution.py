"""Resolution study: the nominal experiment at cell sizes 2, 1, 1/2 (and with --finest 1/4) of the paper's.

    python -m studies.resolution NAME [--out FOLDER] [--finest] [--snouts drained|hydrostatic]

Writes ``resolution.txt`` (deposit metrics per cell size and their change between successive halvings) and
``profiles.png`` (final centre-line thickness per cell size).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from solver import simulate
from solver.deposit import deposit_summary

from .experiments import EXPERIMENTS

KEYS = ("runout", "rear", "centroid_x", "area", "max_thickness", "travel_angle")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m studies.resolution", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("name", choices=sorted(EXPERIMENTS))
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--finest", action="store_true", help="add a fourth level at 1/4 of the paper's cell size")
    ap.add_argument("--snouts", choices=("drained", "hydrostatic"), default=None,
                    help="what coarse snouts relax towards (default: the experiment's, drained)")
    a = ap.parse_args(argv)
    exp = EXPERIMENTS[a.name]
    out = a.out or Path("results") / f"{a.name}_resolution"
    out.mkdir(parents=True, exist_ok=True)
    factors = (2.0, 1.0, 0.5) + ((0.25,) if a.finest else ())
    pp = exp.closure(a.snouts)
    rows, profiles = [], []
    for f in factors:
        dx = exp.dx * f
        scene = exp.scene(dx)
        t0 = time.perf_counter()
        r = simulate(scene, exp.material, exp.t_end, pore_pressure=pp, track_maxima=False)
        wall = time.perf_counter() - t0
        s = deposit_summary(r, scene.terrain, exp.threshold, origin_x=exp.release_x)
        s.update(dx=dx, wall=wall, steps=r.steps)
        rows.append(s)
        j = int(np.argmin(np.abs(scene.terrain.y)))
        profiles.append((dx, scene.terrain.x, r.depth[j]))
    unit, scale = ("cm", 100.0) if exp.kind == "sand" else ("m", 1.0)
    lines = [f"resolution study: {exp.name} ({exp.description})",
             f"deposit threshold {exp.threshold * scale:g} {unit}; lengths in {unit}, area in {unit}^2", "",
             f"{'dx':>8} {'runout':>8} {'rear':>8} {'centroid':>9} {'area':>9} {'max h':>7} {'angle':>6} "
             f"{'stop':>6} {'rule':>15} {'wall s':>7}"]
    for s in rows:
        lines.append(f"{s['dx'] * scale:8.3g} {s['runout'] * scale:8.2f} {s['rear'] * scale:8.2f} "
                     f"{s['centroid_x'] * scale:9.2f} {s['area'] * scale ** 2:9.1f} {s['max_thickness'] * scale:7.2f} "
                     f"{s['travel_angle']:6.1f} {s['stop_time']:6.2f} {s['stop_reason']:>15} {s['wall']:7.1f}")
    lines += ["", "change from the previous (coarser) level:"]
    for a_, b in zip(rows[:-1], rows[1:]):
        parts = []
        for k in ("runout", "centroid_x", "area", "max_thickness"):
            d = (b[k] - a_[k]) * (scale ** 2 if k == "area" else scale)
            parts.append(f"{k} {d:+.2f}")
        lines.append(f"  {a_['dx'] * scale:g} -> {b['dx'] * scale:g} {unit}: " + ", ".join(parts))
    text = "\n".join(lines) + "\n"
    (out / "resolution.txt").write_text(text)
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(9, 3.5), layout="constrained")
        for dx, x, h in profiles:
            ax.plot(x * scale, h * scale, label=f"dx = {dx * scale:g} {unit}")
        ax.set_xlabel(f"x along the bed ({unit})")
        ax.set_ylabel(f"final thickness on the centre line ({unit})")
        ax.set_title(f"{exp.name}: deposit against cell size")
        ax.legend()
        ax.grid(alpha=0.3)
        fig.savefig(out / "profiles.png", dpi=110)
        plt.close(fig)
    except ImportError:
        pass
    print(text, end="")


if __name__ == "__main__":
    main()
