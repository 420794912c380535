"""``runout`` command line.  Bad input exits with status 2 and a one-line message, never a traceback."""

from __future__ import annotations

import argparse
import os
import sys


def _amount(v: float) -> str:
    """A volume in cm^3 at lab scale, in m^3 at field scale."""
    return f"{v * 1e6:.3f} cm^3" if v < 1e-3 else f"{v:.4g} m^3"


def _scene(args) -> int:
    import numpy as np

    from solver import simulate
    from solver.deposit import deposit_summary

    from .scenes import get, names

    if args.name == "list":
        for n in names():
            print(f"{n}: {get(n).description}")
        return 0
    if args.name.endswith(".toml"):
        return _study_scene(args)
    if args.maps is not None:
        raise ValueError("--maps writes the maps of a study file's scene (runout scene STUDY.toml --maps FOLDER)")
    src = get(args.name)
    scene, material = src.scene(args.dx), src.material
    t = scene.terrain
    threshold = getattr(src, "threshold", None) or 1e-3 * float(scene.depth.max())
    vol0 = scene.depth * t.cell_area
    release_x = float((vol0.sum(axis=0) * t.x).sum() / vol0.sum())
    print(f"{args.name}: {src.description}")
    print(f"  grid {t.shape[0]} x {t.shape[1]} cells of {t.dx:.3g} m, released volume {_amount(scene.volume)}, "
          f"phi_bed {material.phi_bed} deg, phi_int {material.phi_int} deg, order {args.order or 1}")
    r = simulate(scene, material, t_end=args.t_end or getattr(src, "t_end", 60.0), order=args.order or 1,
                 pore_pressure=src.pore_pressure)
    s = deposit_summary(r, t, threshold, origin_x=release_x)
    print(f"  stopped at t = {r.time:.3f} s after {r.steps} steps ({r.stop_reason}: {r.stop_rule})")
    if not np.isfinite(s["runout"]):
        print(f"  no deposit thicker than {threshold:g} m is left on the grid")
    else:
        print(f"  deposit (thicker than {threshold:g} m): x from {s['rear']:.3f} to {s['runout']:.3f} m "
              f"(length {s['length']:.3f} m, width {s['width']:.3f} m), area {s['area']:.4g} m^2, "
              f"max thickness {s['max_thickness']:.4g} m, centroid ({s['centroid_x']:.3f}, {s['centroid_y']:.3f}) m")
    print(f"  volume balance: initial {_amount(r.mass_initial)}, final {_amount(r.mass_final)}, "
          f"out {_amount(r.mass_outflow)}, relative error {r.mass_error:.1e}")
    print(f"  {r.cell_updates / max(r.wall_time, 1e-9) / 1e6:.1f} million cell updates per second "
          f"({r.wall_time:.2f} s wall, compile time excluded)")
    return 0


def _study_scene(args) -> int:
    """One run of a study file's nominal member, with a progress bar over simulated time, its deposit and its
    runout along the thalweg, scored against the study's reference, and optionally its maps."""
    import numpy as np
    from tqdm import tqdm

    from solver import simulate
    from solver.deposit import deposit_summary, path_summary

    from .inputs import build_member_inputs, member_path
    from .study import load_study
    from .task import member_scores

    study = load_study(args.name)
    values = study.nominal_values()
    if args.dx is not None:
        values["dx"] = args.dx
    scene, material, pp, num = build_member_inputs(study, values)
    if args.maps is not None:
        _check_folder("--maps", args.maps)
    t = scene.terrain
    path = member_path(study, scene)
    t_end = args.t_end or num["t_end"]
    threshold = study.outputs.threshold or 1e-3 * float(scene.depth.max())
    peak_threshold = study.outputs.peak_threshold or threshold
    print(f"{study.name}: {t.description}, released volume {_amount(scene.volume)}, rheology {material.rheology}, "
          f"phi_bed {material.phi_bed:g} deg, order {args.order or num['order']}")
    with tqdm(total=t_end, unit="s", desc="simulated", bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} s "
              "[{elapsed}<{remaining}]", disable=None) as bar:
        def progress(now, bar=bar):
            if now - bar.n >= 0.01 * t_end or now >= t_end:
                bar.update(now - bar.n)
        r = simulate(scene, material, t_end, order=args.order or num["order"], cfl=num["cfl"], pore_pressure=pp,
                     deposit_threshold=threshold, progress=progress, rest_ke_fraction=num["rest_ke_fraction"],
                     rest_duration=num["rest_duration"])
    s = deposit_summary(r, t, threshold)
    a = path_summary(r, scene, threshold, peak_threshold, path, study.scene.corridor)
    along = "along the thalweg" if t.frame == "map" else "along x"
    print(f"  stopped at t = {r.time:.1f} s after {r.steps} steps ({r.stop_reason}: {r.stop_rule}); "
          f"{r.wall_time:.1f} s wall, {r.cfl_retries} steps redone")
    print(f"  runout {along}: deposit (> {threshold:g} m) {a['runout']:.1f} m, travel angle "
          f"{a['travel_angle']:.1f} deg; flow (peak depth > {peak_threshold:g} m) {a['runout_peak']:.1f} m, "
          f"{a['travel_angle_peak']:.1f} deg")
    print(f"  affected area (peak depth > {peak_threshold:g} m) {a['affected_area'] / 1e4:.3g} ha; deposit area "
          f"{s['area'] / 1e4:.3g} ha, max thickness {s['max_thickness']:.3g} m; peak depth "
          f"{np.nanmax(r.max_depth):.3g} m, peak speed {np.nanmax(r.max_speed):.3g} m/s")
    if study.score is not None:
        sc = member_scores(study, scene, r.max_depth > peak_threshold)
        print(f"  against {study.score.reference}: CSI {sc['csi']:.3f}, HSS {sc['hss']:.3f}, TPR {sc['tpr']:.3f}, "
              f"FPR {sc['fpr']:.4f}")
    print(f"  volume balance: initial {_amount(r.mass_initial)}, final {_amount(r.mass_final)}, "
          f"out {_amount(r.mass_outflow)}, relative error {r.mass_error:.1e}")
    if args.maps is not None:
        from pathlib import Path

        from .export import RasterWriter
        fmt = args.format or ("geotiff" if _has_rasterio() else "asc")
        w = RasterWriter(t.x, t.y, t.crs, fmt)
        Path(args.maps).mkdir(exist_ok=True)
        nodata = ~t.valid_mask
        for name, field in (("max_depth", r.max_depth), ("max_speed", r.max_speed), ("thickness", r.depth),
                            ("arrival_time", r.arrival_time)):
            print("  wrote", w.write(Path(args.maps) / name, np.where(nodata, np.nan, field), name))
    return 0


def _has_rasterio() -> bool:
    try:
        import rasterio  # noqa: F401
    except ImportError:
        return False
    return True


EXIT_FAILED_MEMBERS = 3         # runout run: the run finished, and the store holds members not done


def _run(args) -> int:
    from .runner import run_study
    from .study import load_study

    study = load_study(args.study)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.members is not None and args.members < 1:
        raise ValueError(f"--members must be >= 1, got {args.members}")
    if args.batch < 1:
        raise ValueError(f"--batch must be >= 1, got {args.batch}")
    rep = run_study(study, args.out, workers=args.workers, scheduler=args.scheduler, limit=args.members,
                    retry_failed=args.retry_failed, batch=args.batch, fresh=args.fresh,
                    accept_cost=args.accept_cost)
    counts = ", ".join(f"{n} {k}" for k, n in rep.counts.items() if n or k in ("done", "failed"))
    print(f"{study.name}: computed {len(rep.computed)} members ({counts}), "
          f"skipped {rep.skipped} already stored; {rep.wall:.1f} s wall on {rep.workers} workers "
          f"(+{rep.setup:.1f} s to prepare them), "
          f"{rep.members_per_minute:.1f} members/min, {100 * rep.overhead_fraction:.1f} % of worker time "
          f"outside the solver ({100 * rep.idle_fraction:.1f} % outside any task: scheduling, writes, idle tail)")
    print(f"results: {args.out}  (runout open {args.out}; xarray.open_zarr({str(args.out)!r}))")
    from .status import STATUS_NAMES
    from .store import open_status
    status = open_status(args.out)[1]
    not_done = {name: int((status == code).sum()) for code, name in enumerate(STATUS_NAMES) if name not in
                ("pending", "done")}
    if any(not_done.values()):
        what = ", ".join(f"{n} {k}" for k, n in not_done.items() if n)
        print(f"runout: {sum(not_done.values())} of {status.size} members are not done ({what}; runout open "
              f"{args.out} lists them with their reasons; runout run ... --retry-failed runs them again)",
              file=sys.stderr)
        return EXIT_FAILED_MEMBERS
    return 0


def _open(args) -> int:
    import xarray as xr

    from .stats import format_point, one_line, point, summary, table

    _check_store(args.store)
    for flag, path in (("--csv", args.csv), ("--parquet", args.parquet)):
        if path is not None:
            _check_writable(flag, path)
    if args.parquet is not None:
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ValueError("--parquet needs pyarrow, which is not installed: pip install pyarrow (or "
                             "pip install \"runout[parquet]\"), or write --csv instead") from None
    ds = xr.open_zarr(args.store)
    if args.at is not None:
        print(format_point(point(ds, *args.at)))
    if args.csv is not None or args.parquet is not None:
        t = table(ds)
        for path, write in ((args.csv, t.to_csv), (args.parquet, t.to_parquet)):
            if path is not None:
                try:
                    write(path)
                except OSError as exc:
                    raise ValueError(f"cannot write {path}: {exc.strerror or exc}") from None
                print(f"{path}: {len(t)} members x {t.shape[1]} columns")
    if args.at is not None or args.csv is not None or args.parquet is not None:
        return 0
    print(summary(ds))
    t = table(ds)
    failed = t[t.status.isin(["failed", "invalid", "unstable"])]
    shown = 20
    for i, row in failed.iloc[:shown].iterrows():
        print(f"  {row.status} member {i}: {one_line(row.reason)}")
    if len(failed) > shown:
        print(f"  ... and {len(failed) - shown} more members not done (runout open {args.store} --csv FILE lists "
              f"every member with its reason)")
    return 0


def _check_writable(flag: str, path: str) -> None:
    from pathlib import Path
    p = Path(path)
    if not str(path).strip() or p.is_dir():
        raise ValueError(f"{flag} must name a file to write, got {str(path)!r}")
    if not p.parent.is_dir():
        raise ValueError(f"{flag} {path}: the folder {str(p.parent)!r} does not exist")


def _check_folder(flag: str, path: str) -> None:
    from pathlib import Path
    p = Path(path)
    if not str(path).strip() or (p.exists() and not p.is_dir()):
        raise ValueError(f"{flag} must name a folder (made if missing), got {str(path)!r}")
    if not p.exists() and not p.parent.is_dir():
        raise ValueError(f"{flag} {path}: the folder {str(p.parent)!r} does not exist")


def _plot(args) -> int:
    from pathlib import Path

    import xarray as xr

    from .plots import plot_all

    _check_store(args.store)
    made = plot_all(xr.open_zarr(args.store), Path(args.out), args.threshold)
    for m in made:
        print(m)
    return 0


def _export(args) -> int:
    from .export import export

    _check_store(args.store)
    _check_folder("--to", args.to)
    files = export(args.store, args.to, fmt=args.format, members=args.members == "all", threshold=args.threshold,
                   quantiles=args.quantiles)
    print(f"{args.to}: {len(files)} rasters ({args.format}) and export.json")
    return 0


def _check_store(path) -> None:
    from .store import is_store
    if not is_store(path):
        raise ValueError(f"{path!s} is not a runout results store; make one with runout run")


class _Version(argparse.Action):
    """``--version``: the package version and the digest of the solver's sources (computed only when asked)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_line())
        parser.exit()


def version_line() -> str:
    """``runout 0.2.0 (solver 449d495a6741b99f)``."""
    from solver import __version__
    from solver._provenance import source_digest
    return f"runout {__version__} (solver {source_digest()})"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="runout", description="Debris-flow and granular-avalanche runout.")
    p.add_argument("--version", action=_Version, help="print the version and the solver's source digest, and exit")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("scene", help="run a built-in scene and print where the mass stopped (list: name them)")
    s.add_argument("name", help="a built-in scene: collapse, slope, one of the paper's experiments, or 'list'; or "
                   "a study file (STUDY.toml), whose nominal member runs with a progress bar")
    s.add_argument("--order", type=int, default=None, help="1 (default) or 2")
    s.add_argument("--maps", default=None, metavar="FOLDER", help="study files: write the run's maps (peak depth "
                   "and speed, deposit, arrival time) into FOLDER with the DEM's CRS")
    s.add_argument("--format", default=None, choices=["geotiff", "asc"], help="format of --maps (default geotiff "
                   "where rasterio is installed, else asc)")
    s.add_argument("--dx", type=float, default=None, help="cell size (m)")
    s.add_argument("--t-end", type=float, default=None, help="end time (s)")
    s.set_defaults(func=_scene)
    r = sub.add_parser("run", help="run (or resume) an ensemble study into a zarr store",
                       epilog="exit status: 0 every member done; 2 bad input (nothing run or changed); 3 the run "
                              "finished and the store holds members not done (failed, invalid or unstable); 130 "
                              "interrupted")
    r.add_argument("study", help="study file (TOML)")
    r.add_argument("--out", required=True, help="results store (RESULTS.zarr)")
    r.add_argument("--workers", type=int, default=None, help="local workers (default: all cores)")
    r.add_argument("--scheduler", default=None, help="address of a running dask scheduler (tcp://host:8786)")
    r.add_argument("--members", type=int, default=None, help="run only the first K members of the design")
    r.add_argument("--batch", type=int, default=1, help="members per dask task (for very short members)")
    r.add_argument("--retry-failed", action="store_true", help="run failed members again")
    r.add_argument("--fresh", action="store_true", help="replace an existing store (only a runout store is ever "
                   "deleted)")
    r.add_argument("--accept-cost", action="store_true", help="run even where the estimated cells, time steps, "
                   "memory or store size of the study exceed the limits (ensemble.cost)")
    r.set_defaults(func=_run)
    o = sub.add_parser("open", help="summarise a results store, list its failed members, write its members as a "
                       "table, or query one cell of its maps")
    o.add_argument("store")
    o.add_argument("--csv", metavar="FILE", default=None, help="write one row per member (ensemble.table) as CSV")
    o.add_argument("--parquet", metavar="FILE", default=None, help="the same as Parquet (needs pyarrow)")
    o.add_argument("--at", nargs=2, type=float, metavar=("X", "Y"), default=None,
                   help="for the cell nearest (X, Y), each map's exceedance probability and 5/50/95 %% quantiles "
                   "over the done members")
    o.set_defaults(func=_open)
    pl = sub.add_parser("plot", help="exceedance map, runout histogram and scatter, gauge envelopes")
    pl.add_argument("store")
    pl.add_argument("--out", required=True, help="folder for the PNGs")
    pl.add_argument("--threshold", type=float, default=None, help="thickness (m) for the exceedance map")
    pl.set_defaults(func=_plot)
    ex = sub.add_parser("export", help="write per-member and ensemble maps (GeoTIFF or ESRI ASCII, with the CRS)")
    ex.add_argument("store")
    ex.add_argument("--to", required=True, metavar="FOLDER", help="folder for the rasters (created)")
    ex.add_argument("--format", default="geotiff", choices=["geotiff", "asc"],
                    help="geotiff (default; needs the geo extra) or asc (ESRI ASCII grid with a .prj)")
    ex.add_argument("--members", default="all", choices=["all", "none"],
                    help="write every done member's maps (default) or only the ensemble's")
    ex.add_argument("--threshold", type=float, default=None,
                    help="depth (m) for the exceedance maps (default: the study's deposit and peak thresholds)")
    ex.add_argument("--quantiles", type=float, nargs="*", default=[0.05, 0.5, 0.95],
                    help="quantiles across members to write (default 0.05 0.5 0.95)")
    ex.set_defaults(func=_export)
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
    except BrokenPipeError:         # `runout open STORE | head`: the reader left; what it wanted it has
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
