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


def _run(args) -> int:
    from pathlib import Path

    from .runner import run_study
    from .study import load_study

    study = load_study(args.study)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.members is not None and args.members < 1:
        raise ValueError(f"--members must be >= 1, got {args.members}")
    if args.batch < 1:
        raise ValueError(f"--batch must be >= 1, got {args.batch}")
    rep = run_study(study, Path(args.out), workers=args.workers, scheduler=args.scheduler, limit=args.members,
                    retry_failed=args.retry_failed, batch=args.batch, fresh=args.fresh)
    print(f"{study.name}: computed {len(rep.computed)} members ({rep.done} done, {rep.failed} failed), "
          f"skipped {rep.skipped} already stored; {rep.wall:.1f} s wall on {rep.workers} workers "
          f"(+{rep.setup:.1f} s to prepare them), "
          f"{rep.members_per_minute:.1f} members/min, {100 * rep.overhead_fraction:.1f} % of worker time "
          f"outside the solver ({100 * rep.idle_fraction:.1f} % outside any task: scheduling, writes, idle tail)")
    print(f"results: {args.out}  (runout open {args.out}; xarray.open_zarr({str(args.out)!r}))")
    return 0


def _open(args) -> int:
    import xarray as xr

    from .stats import summary
    from .store import failures

    _check_store(args.store)
    ds = xr.open_zarr(args.store)
    print(summary(ds))
    f = failures(args.store)
    for i, reason in sorted(f.items())[:10]:
        if int(ds.status.values[i]) == 2:
            print(f"  failed member {i}: {reason[:200]}")
    return 0


def _plot(args) -> int:
    from pathlib import Path

    import xarray as xr

    from .plots import plot_all

    _check_store(args.store)
    made = plot_all(xr.open_zarr(args.store), Path(args.out), args.threshold)
    for m in made:
        print(m)
    return 0


def _check_store(path) -> None:
    from pathlib import Path
    p = Path(path)
    if not (p / "zarr.json").exists():
        raise ValueError(f"{path!s} is not a runout results store (no zarr.json); make one with runout run")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="runout", description="Debris-flow and granular-avalanche runout.")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("scene", help="run a built-in scene and print where the mass stopped")
    s.add_argument("name", help="collapse | slope")
    s.add_argument("--order", type=int, default=1, help="1 (default) or 2")
    s.add_argument("--dx", type=float, default=None, help="cell size (m)")
    s.add_argument("--t-end", type=float, default=None, help="end time (s)")
    s.set_defaults(func=_scene)
    r = sub.add_parser("run", help="run (or resume) an ensemble study into a zarr store")
    r.add_argument("study", help="study file (TOML)")
    r.add_argument("--out", required=True, help="results store (RESULTS.zarr)")
    r.add_argument("--workers", type=int, default=None, help="local workers (default: all cores)")
    r.add_argument("--scheduler", default=None, help="address of a running dask scheduler (tcp://host:8786)")
    r.add_argument("--members", type=int, default=None, help="run only the first K members of the design")
    r.add_argument("--batch", type=int, default=1, help="members per dask task (for very short members)")
    r.add_argument("--retry-failed", action="store_true", help="run failed members again")
    r.add_argument("--fresh", action="store_true", help="replace an existing store")
    r.set_defaults(func=_run)
    o = sub.add_parser("open", help="summarise a results store")
    o.add_argument("store")
    o.set_defaults(func=_open)
    pl = sub.add_parser("plot", help="exceedance map, runout histogram and scatter, gauge envelopes")
    pl.add_argument("store")
    pl.add_argument("--out", required=True, help="folder for the PNGs")
    pl.add_argument("--threshold", type=float, default=None, help="thickness (m) for the exceedance map")
    pl.set_defaults(func=_plot)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"runout: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("runout: interrupted; finished members are stored, run the same command to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
