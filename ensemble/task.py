"""The ensemble task: a pure, importable function from one member's parameters to a labelled xarray.Dataset.

No file writes, no randomness; a member that fails (invalid parameter pair, instability, any exception) comes
back as data: ``status = 2`` and its reason, so the others go on.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import replace

import numpy as np
import xarray as xr

import solver
from solver import Material, PorePressure, Scene, Terrain, simulate
from solver.deposit import deposit_summary

from .study import PARAMETERS, Study

STOP_CODES = {"t_end": 0, "at_rest": 1, "kinetic_energy": 2, "no_mass": 3, "max_steps": 4}
STATUS_PENDING, STATUS_DONE, STATUS_FAILED = 0, 1, 2

SCALARS = {
    "runout": ("m", "distal limit of the deposit along x", "f8"),
    "travel_angle": ("degree", "angle of the line from the release centroid to the distal deposit limit", "f8"),
    "stop_time": ("s", "time at which the run ended", "f8"),
    "stop_rule": ("1", "rule that ended the run", "i1"),
    "deposit_area": ("m2", "true bed area of cells thicker than the deposit threshold", "f8"),
    "volume": ("m3", "volume left on the grid", "f8"),
    "max_thickness": ("m", "maximum final thickness", "f8"),
    "centroid_x": ("m", "volume-weighted x of the final mass", "f8"),
    "centroid_y": ("m", "volume-weighted y of the final mass", "f8"),
    "length": ("m", "extent of the deposit along x", "f8"),
    "width": ("m", "extent of the deposit along y", "f8"),
    "mass_error": ("1", "relative volume balance error |V0 - V - V_out| / V0", "f8"),
    "volume_outflow": ("m3", "volume that left through open edges", "f8"),
    "steps": ("1", "time steps taken", "i8"),
    "cell_updates": ("1", "cell updates computed", "i8"),
    "wall_time": ("s", "wall time of the solver call", "f8"),
}
MAP_ATTRS = {
    "thickness": ("m", "final deposit thickness normal to the bed"),
    "max_depth": ("m", "maximum flow depth normal to the bed"),
    "max_speed": ("m s-1", "maximum depth-averaged speed"),
    "arrival_time": ("s", "first time the depth exceeded the arrival threshold"),
    "lambda_at_rest": ("1", "basal pore-pressure ratio when the cell came to rest"),
}


def nominal_values(study: Study) -> dict[str, float]:
    """One value per declared parameter: fixed values, the first listed value, a distribution's centre."""
    from .params import _ppf, fixed_value
    from .study import Choice
    out = {}
    for k, s in study.parameters.items():
        v = fixed_value(s)
        if v is None:
            v = float(s.values[0]) if isinstance(s, Choice) else float(_ppf(s, np.array([0.5]))[0])
        out[k] = v
    return out


def build_member_inputs(study: Study, values: dict[str, float], scene: bool = True):
    """(scene, material, pore_pressure, numerics dict) of one member; raises ValueError on invalid values."""
    from studies.experiments import EXPERIMENTS
    exp = EXPERIMENTS.get(study.scene.experiment) if study.scene.experiment else None
    base = exp.material if exp is not None else Material()
    mat_kw = {f: getattr(base, f) for f in ("phi_bed", "phi_int", "lambda0", "rho", "rho_f", "viscosity",
                                            "fluid_fraction", "earth_pressure", "k_strain")}
    mat_kw.update(study.material)
    for k in ("phi_bed", "phi_int", "lambda0", "rho", "rho_f", "viscosity", "fluid_fraction", "k_strain"):
        if k in values:
            mat_kw[k] = values[k]
    material = Material(**mat_kw)
    pp = exp.pore_pressure if exp is not None else None
    if study.pore_pressure is not None:
        pp = PorePressure(**study.pore_pressure)
    if pp is not None:
        over = {k: values[k] for k in ("d_body", "d_snout", "ramp_time") if k in values}
        pp = replace(pp, **over)
    num = study.numerics.model_dump()
    for k in ("dx", "cfl"):
        if k in values:
            num[k] = values[k]
    if "order" in values:
        if values["order"] not in (1.0, 2.0):
            raise ValueError(f"order must be 1 or 2, got {values['order']}")
        num["order"] = int(values["order"])
    sc = None
    if scene:
        sc = _scene(study, exp, num["dx"], values.get("volume_scale", 1.0))
    return sc, material, pp, num


def _scene(study: Study, exp, dx, volume_scale) -> Scene:
    if exp is not None:
        sc = exp.scene(dx)
    else:
        terrain = Terrain.from_file(study.scene.dem, dx=study.scene.dem_dx)
        if dx is not None and not math.isclose(dx, terrain.dx):
            raise ValueError(f"numerics.dx = {dx} differs from the DEM's cell size {terrain.dx}; resample the DEM")
        if study.scene.release is not None:
            depth = Terrain.from_file(study.scene.release, dx=study.scene.dem_dx).z
            if depth.shape != terrain.shape:
                raise ValueError(f"release raster shape {depth.shape} differs from the DEM's {terrain.shape}")
            depth = np.clip(depth, 0.0, None)
        else:
            e = study.scene.release_ellipse
            X, Y = np.meshgrid(terrain.x, terrain.y)
            r2 = ((X - e["x"]) / e["rx"]) ** 2 + ((Y - e["y"]) / e["ry"]) ** 2
            depth = e["depth"] * np.clip(1.0 - r2, 0.0, None)
        sc = Scene(terrain, depth, boundary=study.scene.boundary)
    if volume_scale != 1.0:
        sc = Scene(sc.terrain, sc.depth * volume_scale, walls=sc.walls, boundary=sc.edges)
    return sc


def run_member(study: Study, index: int, values: dict[str, float], member_hash: int) -> xr.Dataset:
    """Simulate one member and return it as a Dataset with a member dimension of length 1."""
    t0 = time.perf_counter()
    try:
        scene, material, pp, num = build_member_inputs(study, values)
        t = scene.terrain
        threshold = study.outputs.threshold or 1e-3 * float(scene.depth.max())
        r = simulate(scene, material, num["t_end"], order=num["order"], cfl=num["cfl"], pore_pressure=pp,
                     gauges=study.outputs.gauges)
        vol0 = scene.depth * t.cell_area
        release_x = float((vol0.sum(axis=0) * t.x).sum() / vol0.sum())
        s = deposit_summary(r, t, threshold, origin_x=release_x)
        if not np.all(np.isfinite(r.depth)):
            raise FloatingPointError("non-finite depth in the result")
    except Exception as exc:  # a failed member is data, not a lost exception
        reason = f"{type(exc).__name__}: {exc}"
        if not isinstance(exc, (ValueError, FloatingPointError)):
            reason += " | " + traceback.format_exc(limit=3).replace("\n", " ")
        return failed_member(index, member_hash, reason, time.perf_counter() - t0)
    wall = time.perf_counter() - t0
    vals = dict(runout=s["runout"], travel_angle=s["travel_angle"], stop_time=r.time,
                stop_rule=STOP_CODES[r.stop_reason], deposit_area=s["area"], volume=s["volume"],
                max_thickness=s["max_thickness"], centroid_x=s["centroid_x"], centroid_y=s["centroid_y"],
                length=s["length"], width=s["width"], mass_error=r.mass_error, volume_outflow=r.mass_outflow,
                steps=r.steps, cell_updates=r.cell_updates, wall_time=r.wall_time)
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
    ds = xr.Dataset(data, coords={"member": ("member", [index])})
    ds.attrs["reason"] = ""
    ds.attrs["task_wall_time"] = wall
    return ds


def failed_member(index: int, member_hash: int, reason: str, wall: float = 0.0) -> xr.Dataset:
    """The record of a member that produced no result: fill values, ``status = 2`` and the reason."""
    data = {k: ("member", np.array([np.nan if dt.startswith("f") else -1], dtype=dt),
                dict(units=units, long_name=long_name)) for k, (units, long_name, dt) in SCALARS.items()}
    data["status"] = ("member", np.array([STATUS_FAILED], "i1"), {})
    data["member_hash"] = ("member", np.array([member_hash], "i8"), {})
    ds = xr.Dataset(data, coords={"member": ("member", [index])})
    ds.attrs["reason"] = reason
    ds.attrs["task_wall_time"] = wall
    return ds


def gauge_times(study: Study) -> np.ndarray:
    dt = study.outputs.gauge_dt
    return np.arange(0.0, study.numerics.t_end + 0.5 * dt, dt)


def parameter_attrs(name: str) -> dict:
    units, lo, hi, doc = PARAMETERS[name]
    return dict(units=units, long_name=doc, valid_min=lo, valid_max=hi)


def solver_version() -> str:
    return solver.__version__
