"""The ensemble task: a pure, importable function from one member's parameters to a labelled xarray.Dataset.

No file writes, no randomness; a member that gives no result comes back as data, with its status and reason
(:mod:`ensemble.status`: invalid where its parameters make no model, unstable where the run failed a health check
of :mod:`solver.health`, failed for any other exception), so the others go on.
"""

from __future__ import annotations

import math
import time
import traceback

import numpy as np
import xarray as xr

import solver
from solver import InstabilityError, simulate
from solver._provenance import source_digest
from solver.deposit import deposit_summary, path_summary
from solver.hydrograph import run_summary
from solver.skill import scores

from .inputs import build_member_inputs, member_path
from .schema import PARAMETERS
from .status import STATUS_DONE, STATUS_FAILED, STATUS_INVALID, STATUS_UNSTABLE
from .study import Study

STOP_CODES = {"t_end": 0, "at_rest": 1, "kinetic_energy": 2, "no_mass": 3, "max_steps": 4, "deposited": 5}

SCALARS = {
    "runout": ("m", "distal limit of the deposit: along x on bed-fitted terrain, along the thalweg from its first "
               "vertex on a DEM", "f8"),
    "travel_angle": ("degree", "angle of the line from the release (its centroid on bed-fitted terrain, its top on "
                     "a DEM) to the distal deposit limit", "f8"),
    "runout_peak": ("m", "runout of the flow: the farthest cell whose peak depth exceeded the peak threshold, along "
                    "x or the thalweg (AvaFrame's AIMEC runout)", "f8"),
    "travel_angle_peak": ("degree", "angle of the line from the release to runout_peak", "f8"),
    "affected_area": ("m2", "map area of the cells whose peak depth exceeded the peak threshold", "f8"),
    "csi": ("1", "critical success index TP / (TP + FP + FN) of the affected area against score.reference (NaN: "
            "no reference)", "f8"),
    "hss": ("1", "Heidke skill score of the affected area against score.reference", "f8"),
    "tpr": ("1", "true positive rate TP / (TP + FN) of the affected area against score.reference", "f8"),
    "fpr": ("1", "false positive rate FP / (FP + TN) of the affected area against score.reference", "f8"),
    "stop_time": ("s", "time at which the run ended", "f8"),
    "stop_rule": ("1", "rule that ended the run", "i1"),
    "deposition_time": ("s", "time the deposit took its final footprint (NaN: not formed by the end)", "f8"),
    "rest_time": ("s", "time after which nothing thicker than a grain moved (NaN: still moving at the end)", "f8"),
    "moving_fraction": ("1", "volume fraction still moving at the end of the run, films included", "f8"),
    "deposit_found": ("1", "1 if a cell is thicker than the deposit threshold at the end; 0 if none is (everything "
                      "left the grid or spread thinner), and runout, deposit_area and the deposit's shape are NaN",
                      "i1"),
    "deposit_area": ("m2", "true bed area of cells thicker than the deposit threshold", "f8"),
    "volume": ("m3", "volume left on the grid", "f8"),
    "max_thickness": ("m", "maximum final thickness", "f8"),
    "centroid_x": ("m", "volume-weighted x of the final mass", "f8"),
    "centroid_y": ("m", "volume-weighted y of the final mass", "f8"),
    "length": ("m", "extent of the deposit along x", "f8"),
    "width": ("m", "extent of the deposit along y", "f8"),
    "mass_error": ("1", "relative volume balance error |V0 - V - V_out| / V0", "f8"),
    "volume_outflow": ("m3", "volume that left through open edges", "f8"),
    "snout_share": ("1", "mean share of the wet cells flagged as coarse snouts per step after the ramp (NaN: λ "
                    "does not evolve)", "f8"),
    "peak_speed": ("m s-1", "fastest speed of the run, over cells deeper than the arrival depth", "f8"),
    "speed_bound": ("m s-1", "the scene's physical speed bound (solver.health.speed_bound: free fall down its drop "
                    "plus the release's dry-front speed)", "f8"),
    "steps": ("1", "time steps taken", "i8"),
    "cell_updates": ("1", "cell updates computed", "i8"),
    "wall_time": ("s", "wall time of the solver call", "f8"),
}
GAUGE_ATTRS = {
    "gauge_lambda": dict(units="1", long_name="basal pore-pressure ratio at the gauge"),
    "gauge_surges": dict(units="1", long_name="surges at the gauge: depth peaks of prominence >= 10 % of the "
                         "gauge's peak (solver.hydrograph); NaN: not computed"),
    "gauge_arrival": dict(units="s", long_name="arrival at the gauge: first time the depth exceeds 1 cm "
                          "(solver.hydrograph); NaN: the flow never got there"),
}
MAP_ATTRS = {
    "thickness": ("m", "final deposit thickness normal to the bed"),
    "max_depth": ("m", "maximum flow depth normal to the bed"),
    "max_speed": ("m s-1", "maximum depth-averaged speed while deeper than the arrival depth"),
    "arrival_time": ("s", "first time the depth exceeded the arrival threshold"),
    "lambda_at_rest": ("1", "basal pore-pressure ratio when the cell came to rest"),
}


def run_member(study: Study, index: int, values: dict[str, float], member_hash: int) -> xr.Dataset:
    """Simulate one member and return it as a Dataset with a member dimension of length 1."""
    t0 = time.perf_counter()
    try:
        scene, material, pp, num = build_member_inputs(study, values)
    except ValueError as exc:       # the member's parameters make no model: its own status, not a failure
        return failed_member(index, member_hash, f"ValueError: {exc}", time.perf_counter() - t0, STATUS_INVALID)
    try:
        t = scene.terrain
        threshold = study.outputs.threshold or 1e-3 * float(scene.depth.max())
        r = simulate(scene, material, num["t_end"], order=num["order"], cfl=num["cfl"], pore_pressure=pp,
                     split=study.split_for(num["order"]), gauges=study.outputs.gauges, deposit_threshold=threshold,
                     max_wall_time=num["wall_time_limit"], rest_ke_fraction=num["rest_ke_fraction"],
                     rest_duration=num["rest_duration"])
        if r.stop_reason == "wall_time":
            raise TimeoutError(f"numerics.wall_time_limit = {num['wall_time_limit']:g} s reached at t = "
                               f"{r.time:.4g} s of t_end = {num['t_end']:g} s after {r.steps} steps")
        s = deposit_summary(r, t, threshold)     # runout and travel angle come from path_summary
        peak_threshold = study.outputs.peak_threshold or threshold
        along = path_summary(r, scene, threshold, peak_threshold, member_path(study, scene), study.scene.corridor)
        skill = member_scores(study, scene, r.max_depth > peak_threshold)
    except InstabilityError as exc:
        return failed_member(index, member_hash, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0,
                             STATUS_UNSTABLE)
    except Exception as exc:  # a failed member is data, not a lost exception
        reason = f"{type(exc).__name__}: {exc}"
        if not isinstance(exc, (ValueError, FloatingPointError, TimeoutError)):
            reason += " | " + traceback.format_exc(limit=3).replace("\n", " ")
        return failed_member(index, member_hash, reason, time.perf_counter() - t0)
    wall = time.perf_counter() - t0
    vals = dict(**along, **skill, stop_time=r.time,
                deposition_time=r.deposition_time, rest_time=r.rest_time, moving_fraction=r.moving_fraction,
                stop_rule=STOP_CODES[r.stop_reason], deposit_found=int(bool(np.any(r.depth > threshold))),
                deposit_area=s["area"], volume=s["volume"],
                max_thickness=s["max_thickness"], centroid_x=s["centroid_x"], centroid_y=s["centroid_y"],
                length=s["length"], width=s["width"], mass_error=r.mass_error, volume_outflow=r.mass_outflow,
                snout_share=_finite_mean(r.history_snout), peak_speed=float(np.max(r.max_speed)),
                speed_bound=r.speed_bound, steps=r.steps, cell_updates=r.cell_updates,
                wall_time=r.wall_time)
    data = {k: ("member", np.array([vals[k]], dtype=dt), dict(units=units, long_name=long_name))
            for k, (units, long_name, dt) in SCALARS.items()}
    data["status"] = ("member", np.array([STATUS_DONE], "i1"), {})
    data["member_hash"] = ("member", np.array([member_hash], "i8"), {})
    fields = dict(thickness=r.depth, max_depth=r.max_depth, max_speed=r.max_speed, arrival_time=r.arrival_time,
                  lambda_at_rest=r.lam_at_rest if r.lam_at_rest is not None else np.full(t.shape, np.nan))
    for name in study.outputs.maps:
        units, long_name = MAP_ATTRS[name]
        data[name] = (("member", "y", "x"), fields[name][None].astype(np.float32),
                      dict(units=units, long_name=long_name))
    if study.outputs.gauges:
        tg = gauge_times(study)
        g = np.stack([np.interp(tg, r.gauge_times, r.gauge_depth[:, k], right=np.nan)
                      for k in range(len(study.outputs.gauges))])
        data["gauge_depth"] = (("member", "gauge", "gauge_time"), g[None].astype(np.float32),
                               dict(units="m", long_name="flow depth at the gauge, normal to the bed"))
        lam = np.stack([np.interp(tg, r.gauge_times, r.gauge_lambda[:, k], right=np.nan)
                        for k in range(len(study.outputs.gauges))])
        data["gauge_lambda"] = (("member", "gauge", "gauge_time"), lam[None].astype(np.float32),
                                dict(GAUGE_ATTRS["gauge_lambda"]))
        summaries = [run_summary(r.gauge_times, r.gauge_depth[:, k], r.gauge_lambda[:, k])
                     for k in range(len(study.outputs.gauges))]
        for name, key in (("gauge_surges", "surges"), ("gauge_arrival", "arrival")):
            data[name] = (("member", "gauge"), np.array([[getattr(g, key) for g in summaries]], "f4"),
                          dict(GAUGE_ATTRS[name]))
    ds = xr.Dataset(data, coords={"member": ("member", [index])})
    ds.attrs["reason"] = ""
    ds.attrs["task_wall_time"] = wall
    return ds


_REFERENCES: dict = {}


def reference_footprint(study: Study, terrain) -> np.ndarray | None:
    """The footprint of score.reference on the member's grid (read once per process), or None."""
    if study.score is None:
        return None
    from .gis import reference_footprint as read
    threshold = study.score.threshold or study.outputs.peak_threshold or study.outputs.threshold
    if threshold is None:
        raise ValueError("score.threshold: give the reference map's threshold (or outputs.peak_threshold)")
    key = (study.score.reference, threshold, terrain.shape, float(terrain.x[0]), float(terrain.y[0]))
    if key not in _REFERENCES:
        _REFERENCES.clear()
        _REFERENCES[key] = read(study.score.reference, terrain, threshold)
    return _REFERENCES[key]


def member_scores(study: Study, scene, affected: np.ndarray) -> dict:
    """csi, hss, tpr, fpr of a member's affected cells against the study's reference footprint, counted in cells
    (all of one map area on the regular grid; NODATA cells left out); NaN without a reference."""
    ref = reference_footprint(study, scene.terrain)
    if ref is None:
        return dict(csi=math.nan, hss=math.nan, tpr=math.nan, fpr=math.nan)
    sc = scores(affected, ref, valid=scene.terrain.valid_mask)
    return {k: sc[k] for k in ("csi", "hss", "tpr", "fpr")}


def _finite_mean(a: np.ndarray) -> float:
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else math.nan


def failed_member(index: int, member_hash: int, reason: str, wall: float = 0.0,
                  status: int = STATUS_FAILED) -> xr.Dataset:
    """The record of a member that produced no result: fill values, its ``status`` (failed, invalid or unstable,
    :mod:`ensemble.status`) and the reason."""
    data = {k: ("member", np.array([np.nan if dt.startswith("f") else -1], dtype=dt),
                dict(units=units, long_name=long_name)) for k, (units, long_name, dt) in SCALARS.items()}
    data["status"] = ("member", np.array([status], "i1"), {})
    data["member_hash"] = ("member", np.array([member_hash], "i8"), {})
    ds = xr.Dataset(data, coords={"member": ("member", [index])})
    ds.attrs["reason"] = reason
    ds.attrs["task_wall_time"] = wall
    return ds


def gauge_times(study: Study) -> np.ndarray:
    dt = study.outputs.gauge_dt
    return np.arange(0.0, study.numerics.t_end + 0.5 * dt, dt)


def parameter_attrs(name: str) -> dict:
    """CF attributes of a parameter coordinate, from the parameter's declaration."""
    p = PARAMETERS[name]
    attrs = dict(units=p.units, long_name=p.doc, allowed_range=p.interval)
    if p.labels is not None:            # CF flags: the coordinate holds codes, these say what they mean
        attrs["flag_values"] = list(p.values)
        attrs["flag_meanings"] = " ".join(p.labels)
    if math.isfinite(p.lo):
        attrs["valid_min"] = p.lo
    if math.isfinite(p.hi):
        attrs["valid_max"] = p.hi
    return attrs


def solver_version() -> str:
    """What names the solver in member hashes and stores: the package version and the digest of the solver's
    sources and toolchain (:func:`solver._provenance.source_digest`), e.g. ``0.2.0+449d495a6741b99f``.  Any change
    of a kernel's source, an inlined helper, the LLVM options or the numba / llvmlite version changes it."""
    return f"{solver.__version__}+{source_digest()}"
