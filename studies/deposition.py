"""When each sand-flume deposit stops: python -m studies.deposition NAME [K_STRAIN] [ORDER] [DX].

Prints the stop rule, deposition and rest times, the volume fraction still moving and the share of the volume
left behind the gate, for the paper's experiment NAME with the given mobilisation strain (0: the paper's switch).
"""

import dataclasses
import sys
import time

from solver import simulate

from .experiments import EXPERIMENTS, SAND_GATE


def main(argv):
    name = argv[0] if argv else "sand_flume_wide"
    k_strain = float(argv[1]) if len(argv) > 1 else None
    order = int(argv[2]) if len(argv) > 2 else 1
    dx = float(argv[3]) if len(argv) > 3 else None
    exp = EXPERIMENTS[name]
    mat = exp.material if k_strain is None else dataclasses.replace(exp.material, k_strain=k_strain)
    scene = exp.scene(dx)
    t0 = time.perf_counter()
    r = simulate(scene, mat, exp.t_end, order=order, pore_pressure=exp.pore_pressure, deposit_threshold=exp.threshold)
    t = scene.terrain
    behind = float((r.depth * t.cell_area)[:, t.x < SAND_GATE].sum() / r.mass_initial) if exp.kind == "sand" else 0.0
    print(f"{name} k_strain={mat.k_strain} order={order} dx={t.dx}: {r.stop_reason} at {r.time:.2f} s, "
          f"deposition_time {r.deposition_time:.2f} s, rest_time {r.rest_time:.2f} s, moving fraction "
          f"{r.moving_fraction:.4f}, behind the gate {behind:.3f}, mass error {r.mass_error:.1e}, "
          f"wall {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
