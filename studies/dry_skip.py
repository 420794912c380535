"""What skipping the pore-pressure model saves on a dry scene.

    python -m studies.dry_skip

The wide-gate sand flume is run (a) dry, where ``simulate`` skips every line of the pore-pressure model even
when a ``PorePressure`` is passed, and (b) with the model forced on by giving the sand a trace of pore fluid
(rho_f = 1e-3 kg/m3, lambda0 = 0), which runs the h-lambda transport, the snout flags and the relaxation every
step while leaving the flow practically unchanged.  Median of 3 runs each, in one process.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from solver import PorePressure, simulate

from .experiments import EXPERIMENTS


def main() -> None:
    e = EXPERIMENTS["sand_flume_wide"]
    scene = e.scene()
    dry = e.material
    trace = replace(dry, rho_f=1e-3)
    pp = PorePressure(ramp_time=0.0)
    simulate(scene, trace, 0.05, pore_pressure=pp)        # compile both paths first
    simulate(scene, dry, 0.05, pore_pressure=pp)
    out = {}
    for name, mat in (("dry (model skipped)", dry), ("trace of fluid (model runs)", trace)):
        times, res = [], None
        for _ in range(3):
            t0 = time.perf_counter()
            res = simulate(scene, mat, 2.0, pore_pressure=pp, stop_at_rest=False)
            times.append(time.perf_counter() - t0)
        out[name] = (float(np.median(times)), res)
        print(f"{name:30s} {np.median(times):6.2f} s for {res.steps} steps "
              f"({res.cell_updates / np.median(times) / 1e6:.1f} M cell updates/s), "
              f"pore-pressure model {'on' if res.settings['pore_pressure'] else 'off'}")
    (a, ra), (b, rb) = out.values()
    print(f"speed-up from skipping the model: {b / a:.2f}x; largest depth difference {np.abs(ra.depth - rb.depth).max():.1e} m")


if __name__ == "__main__":
    main()
