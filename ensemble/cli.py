"""``runout`` command line.  Bad input exits with status 2 and a one-line message, never a traceback."""

from __future__ import annotations

import argparse
import sys


def _scene(args) -> int:
    from solver import simulate
    from solver.deposit import deposit_summary
    from studies.scenes import SCENES

    if args.name not in SCENES:
        raise ValueError(f"scene must be one of {sorted(SCENES)}, got {args.name!r}")
    scene, material, t_end, threshold, release_x, desc = SCENES[args.name](**({"dx": args.dx} if args.dx else {}))
    print(f"{args.name}: {desc}")
    print(f"  grid {scene.terrain.shape[0]} x {scene.terrain.shape[1]} cells of {scene.terrain.dx * 100:.2g} cm, "
          f"released volume {scene.volume * 1e6:.1f} cm^3, phi_bed {material.phi_bed} deg, "
          f"phi_int {material.phi_int} deg, order {args.order}")
    r = simulate(scene, material, t_end=args.t_end or t_end, order=args.order)
    s = deposit_summary(r, scene.terrain, threshold, origin_x=release_x)
    print(f"  stopped at t = {r.time:.3f} s after {r.steps} steps ({r.stop_reason}: {r.stop_rule})")
    print(f"  deposit (thicker than {threshold * 1000:g} mm): x from {s['rear']:.3f} to {s['runout']:.3f} m "
          f"(length {s['length']:.3f} m, width {s['width']:.3f} m), area {s['area'] * 1e4:.1f} cm^2, "
          f"max thickness {s['max_thickness'] * 1000:.1f} mm, centroid ({s['centroid_x']:.3f}, "
          f"{s['centroid_y']:.3f}) m")
    print(f"  volume balance: initial {r.mass_initial * 1e6:.3f} cm^3, final {r.mass_final * 1e6:.3f} cm^3, "
          f"out {r.mass_outflow * 1e6:.3f} cm^3, relative error {r.mass_error:.1e}")
    print(f"  {r.cell_updates / max(r.wall_time, 1e-9) / 1e6:.1f} million cell updates per second "
          f"({r.wall_time:.2f} s wall, compile time excluded)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="runout", description="Debris-flow and granular-avalanche runout.")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("scene", help="run a built-in scene and print where the mass stopped")
    s.add_argument("name", help="collapse | slope")
    s.add_argument("--order", type=int, default=1, help="1 (default) or 2")
    s.add_argument("--dx", type=float, default=None, help="cell size (m)")
    s.add_argument("--t-end", type=float, default=None, help="end time (s)")
    s.set_defaults(func=_scene)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"runout: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
