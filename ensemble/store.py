"""One zarr store per study: a template written first, then one region per member as it completes.

Layout (dims ``member, y, x`` and, with gauges, ``gauge, gauge_time``): scalars and ``status`` along member,
float32 maps chunked one member per chunk, every varied parameter a float64 coordinate on member.  A member's
data is written before its ``status`` flag, so an interrupted run never shows a member as done without its data
(the worst case is a member redone).  A single writer (the driver) does all writes, so no two writers ever touch
one chunk.  Failure reasons and a log of what each run computed live beside the arrays in
``runout_failures.json`` and ``runout_runs.jsonl``; ``runout_run.lock`` names the one runner writing the store
(:class:`StoreLock`).  The template is written under a hidden name and renamed into place, so a store either
exists whole or not at all.

The store's attributes carry its provenance: the study file, the solver that computed the members (package
version and source digest, :func:`ensemble.task.solver_version`), the versions of the packages that ran it, the
varied parameters in the study file's order (zarr lists coordinates sorted) and ``runout_store``, the mark by which
the runner recognises a store of its own before it resumes or replaces one.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import socket
import warnings
from datetime import datetime, timezone
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import dask.array as da
import numpy as np
import xarray as xr

from solver._provenance import source_digest

from .inputs import member_path
from .params import fixed, varied
from .status import STATUS_CODES, STATUS_MEANINGS
from .task import (GAUGE_ATTRS, MAP_ATTRS, SCALARS, STOP_CODES, gauge_times, parameter_attrs, reference_footprint,
                   solver_version)

warnings.filterwarnings("ignore", message=".*Consolidated metadata.*")

FAILURES = "runout_failures.json"
RUNS = "runout_runs.jsonl"
LOCK = "runout_run.lock"        # held by the one runner writing into the store
SCALAR_BLOCK = 256
MARK = "runout_store"           # attribute that marks a runout results store
FORMAT = 2                      # its value: the layout of this module (1: stores of runout 0.1, unmarked)
PACKAGES = ("numpy", "numba", "llvmlite", "xarray", "zarr", "dask", "distributed", "scipy", "pydantic", "SALib",
            "pandas")


def package_versions() -> dict[str, str]:
    """Versions of python and of the packages that compute and store the members."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def root_attrs(path) -> dict | None:
    """The attributes of the zarr group at ``path`` (read from its ``zarr.json``), or None if it holds none."""
    meta = Path(path) / "zarr.json"
    try:
        return json.loads(meta.read_text()).get("attributes", {})
    except (OSError, ValueError, AttributeError):
        return None


def is_store(path) -> bool:
    """Whether ``path`` is a results store written by runout (this version's mark, or the layout of 0.1)."""
    attrs = root_attrs(path)
    if not isinstance(attrs, dict):
        return False
    if MARK in attrs:
        return True
    return "study_digest" in attrs and str(attrs.get("title", "")).startswith("runout ensemble")


def study_digest(study) -> str:
    d = study.model_dump(exclude={"source_path", "description"})
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def constant_parameters(study, scene) -> dict[str, float]:
    """Every parameter of :data:`ensemble.schema.PARAMETERS` that the study does not vary, with the value all its
    members share: fixed in [parameters], set in [material], [pore_pressure], [dilatancy] or [numerics], or the
    built-in scene's (or the solver's) own.  ``dx`` is the template scene's cell size; a value that is not a number (a
    pore-pressure ratio left to follow rho_f / rho) is left out."""
    from .schema import PARAMETERS
    nominal = study.nominal_values()
    names = set(varied(study))
    mat = study.member_material(nominal)
    pp = study.member_pore_pressure(nominal)
    num = study.member_numerics(nominal)
    out = {}
    for name, p in PARAMETERS.items():
        if name in names:
            continue
        if p.group == "material":
            v = getattr(mat, name)
        elif p.group in ("pore_pressure", "dilatancy"):
            v = getattr(pp, name, None) if pp is not None else None
        elif p.group == "numerics":
            v = num.get(name)
            if name == "dx" and v is None:
                v = float(scene.terrain.dx)
        else:
            v = nominal.get(name, p.default)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            out[name] = float(v)
    return out


def grid_coords(t) -> dict:
    """The map grid as CF coordinates: x, y, the bed elevation (NaN on NODATA) and, where the terrain has a CRS,
    a ``crs`` grid-mapping variable with ``crs_wkt`` and GDAL's ``spatial_ref`` (what rioxarray and GDAL read)."""
    mapped = t.frame == "map"
    coords = {
        "x": ("x", t.x, dict(units="m", axis="X", long_name="x coordinate of cell centres" +
                             ("" if mapped else " along the bed"),
                             **({"standard_name": "projection_x_coordinate"} if t.crs else {}))),
        "y": ("y", t.y, dict(units="m", axis="Y", long_name="y coordinate of cell centres",
                             **({"standard_name": "projection_y_coordinate"} if t.crs else {}))),
        "elevation": (("y", "x"), np.where(t.valid_mask, t.z, np.nan).astype(np.float32),
                      dict(units="m", long_name="bed elevation (NaN: NODATA)")),
    }
    if t.crs:
        coords["crs"] = ((), np.int32(0), dict(crs_wkt=t.crs, spatial_ref=t.crs,
                                               long_name="coordinate reference system of x and y"))
        coords["elevation"][2]["grid_mapping"] = "crs"
    return coords


def create(path: Path, study, table: dict, hashes: np.ndarray, scene) -> None:
    """Write the template: coordinates, fill values and metadata; no member data."""
    n = table["_n"]
    t = scene.terrain
    coords = {"member": ("member", np.arange(n, dtype=np.int32), dict(standard_name="realization",
                                                                       long_name="ensemble member"))}
    for k, v in table.items():
        if k != "_n":
            coords[k] = ("member", v.astype(np.float64), parameter_attrs(k))
    data = {}
    for k, (units, long_name, dt) in SCALARS.items():
        fill = np.nan if dt.startswith("f") else -1
        data[k] = ("member", da.full(n, fill, dtype=dt, chunks=-1), dict(units=units, long_name=long_name))
    data["stop_rule"][2]["flag_values"] = list(STOP_CODES.values())
    data["stop_rule"][2]["flag_meanings"] = " ".join(STOP_CODES)
    data["status"] = ("member", da.zeros(n, dtype="i1", chunks=-1),
                      dict(long_name="member status", flag_values=STATUS_CODES, flag_meanings=STATUS_MEANINGS))
    data["member_hash"] = ("member", da.from_array(hashes, chunks=-1),
                           dict(long_name="content hash of parameters, numerics and solver version"))
    ny, nx = t.shape
    grid = grid_coords(t) if study.outputs.maps else {}
    coords.update(grid)
    thalweg = member_path(study, scene)
    if thalweg is not None:
        coords["thalweg_x"] = ("thalweg_vertex", thalweg.xy[:, 0], dict(units="m", long_name="x of the thalweg's "
                               "vertices (runout is measured along it from the first)"))
        coords["thalweg_y"] = ("thalweg_vertex", thalweg.xy[:, 1], dict(units="m", long_name="y of the thalweg's "
                               "vertices"))
    ref = reference_footprint(study, t) if study.outputs.maps else None
    if ref is not None:
        coords["reference_footprint"] = (("y", "x"), ref.astype(np.int8), dict(
            long_name="reference footprint the members are scored against (score.reference above its threshold)",
            source=str(study.score.reference), flag_values=[0, 1], flag_meanings="not_affected affected",
            **({"grid_mapping": "crs"} if "crs" in grid else {})))
    for name in study.outputs.maps:
        units, long_name = MAP_ATTRS[name]
        data[name] = (("member", "y", "x"), da.full((n, ny, nx), np.nan, dtype="f4", chunks=-1),
                      dict(units=units, long_name=long_name, **({"grid_mapping": "crs"} if "crs" in grid else {})))
    if study.outputs.gauges:
        tg = gauge_times(study)
        g = np.asarray(study.outputs.gauges, float)
        coords["gauge"] = ("gauge", np.arange(len(g), dtype=np.int32))
        coords["gauge_x"] = ("gauge", g[:, 0], dict(units="m", long_name="gauge x"))
        coords["gauge_y"] = ("gauge", g[:, 1], dict(units="m", long_name="gauge y"))
        coords["gauge_time"] = ("gauge_time", tg, dict(units="s", long_name="time since release"))
        data["gauge_depth"] = (("member", "gauge", "gauge_time"),
                               da.full((n, len(g), len(tg)), np.nan, dtype="f4", chunks=-1),
                               dict(units="m", long_name="flow depth at the gauge, normal to the bed"))
        data["gauge_lambda"] = (("member", "gauge", "gauge_time"),
                                da.full((n, len(g), len(tg)), np.nan, dtype="f4", chunks=-1),
                                dict(GAUGE_ATTRS["gauge_lambda"]))
        for name in ("gauge_surges", "gauge_arrival"):
            data[name] = (("member", "gauge"), da.full((n, len(g)), np.nan, dtype="f4", chunks=-1),
                          dict(GAUGE_ATTRS[name]))
    ds = xr.Dataset(data, coords=coords)
    src = Path(study.source_path).read_text() if study.source_path and Path(study.source_path).exists() else ""
    ds.attrs.update(
        Conventions="CF-1.11", title=f"runout ensemble: {study.name}", source=f"runout {solver_version()}",
        **{MARK: FORMAT}, solver_version=solver_version(), solver_digest=source_digest(),
        package_versions=json.dumps(package_versions()), varied_parameters=json.dumps(varied(study)),
        study_name=study.name, study_description=study.description, study_file=src,
        study_digest=study_digest(study), created=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        design=study.design.kind, design_n=study.design.n, seed=study.design.seed,
        numerics=json.dumps(study.numerics.model_dump()), fixed_parameters=json.dumps(fixed(study)),
        constant_parameters=json.dumps(constant_parameters(study, scene)),
        deposit_threshold_m=study.outputs.threshold or "1e-3 of the deepest release",
        peak_threshold_m=study.outputs.peak_threshold or study.outputs.threshold or "1e-3 of the deepest release",
        scene=json.dumps(study.scene.model_dump()))
    enc = {v: {"chunks": (1,) + ds[v].shape[1:]} for v in ds.data_vars if ds[v].ndim > 1}
    # scalars in blocks of SCALAR_BLOCK members: a per-member write rewrites one small block (the driver is the
    # only writer, so sharing a block is safe), and reading status for 1e5 members touches 400 chunks, not 1e5
    enc.update({v: {"chunks": (min(n, SCALAR_BLOCK),)} for v in ds.data_vars if ds[v].ndim == 1})
    # written under a hidden name and renamed when complete: a run killed here leaves no half-made store at
    # ``path`` (which every later run would refuse), only a partial folder that the next create removes
    path = Path(path)
    for old in path.parent.glob(f".{path.name}.partial-*"):
        if not _alive(old.name.rsplit("-", 1)[-1]):
            shutil.rmtree(old, ignore_errors=True)
    tmp = path.parent / f".{path.name}.partial-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    ds.to_zarr(tmp, mode="w-", compute=False, zarr_format=3, consolidated=True, encoding=enc)
    try:
        os.rename(tmp, path)
    except OSError:                     # another run made the store meanwhile: its lock decides who writes
        shutil.rmtree(tmp, ignore_errors=True)
        if not is_store(path):
            raise ValueError(f"cannot create the results store {path}: something else appeared there") from None


def _alive(pid) -> bool:
    """Whether process ``pid`` (an int or its decimal string) runs on this host."""
    try:
        pid = int(pid)
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (ValueError, OverflowError):
        return False
    except PermissionError:
        return True
    return pid > 0


class StoreLock:
    """The store's run lock: a file ``runout_run.lock`` in the store, made with O_EXCL, naming the host, pid and
    start time of the runner that holds it.  A second runner refuses to write into a locked store (two runners
    would each compute every pending member, 28-32 of 32 twice).  A lock whose holder has died on this host (a
    killed run) is stale and taken over; a lock held from another host cannot be checked and is refused with the
    path to remove if that run is known to be over.  Used as a context manager."""

    def __init__(self, path: Path):
        self.file = Path(path) / LOCK
        self.held = False

    def holder(self) -> dict | None:
        try:
            return json.loads(self.file.read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            return {}

    def acquire(self) -> None:
        me = dict(host=socket.gethostname(), pid=os.getpid(),
                  started=datetime.now(timezone.utc).isoformat(timespec="seconds"))
        for _ in range(3):
            try:
                fd = os.open(self.file, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                h = self.holder()
                if h is None:
                    continue                        # released meanwhile: try again
                if h.get("host") == me["host"] and not _alive(h.get("pid", -1)):
                    self.file.unlink(missing_ok=True)       # stale: its runner was killed
                    continue
                where = f"pid {h.get('pid')} on {h.get('host')}" if h else "a runner whose lock file is unreadable"
                raise ValueError(f"{self.file.parent} is being written by another run ({where}, since "
                                 f"{h.get('started', '?')}); wait for it to finish, or, if that run is over, "
                                 f"remove {self.file}") from None
            with os.fdopen(fd, "w") as fh:
                json.dump(me, fh)
            self.held = True
            return
        raise ValueError(f"cannot take the run lock {self.file}: it keeps changing hands")

    def check(self) -> None:
        """Refuse (as acquire would) if another live runner holds the lock, without taking it."""
        self.acquire()
        self.release()

    def release(self) -> None:
        if self.held:
            self.file.unlink(missing_ok=True)
            self.held = False

    def __enter__(self):
        self.acquire()
        return self

    def __exit__(self, *exc):
        self.release()


def open_status(path: Path):
    ds = xr.open_zarr(path, consolidated=True)
    return ds.attrs, ds["status"].values.copy(), ds["member_hash"].values.copy()


class Writer:
    """The driver's single writer: the zarr group is opened once, and each member is written into its own
    region with the data first and the status flag last.  (An xarray region write per member reopens the store
    and rereads its metadata: about 50 ms per member here, against about 30 ms for these direct writes.)"""

    def __init__(self, path: Path):
        import zarr
        self.group = zarr.open_group(str(path), mode="r+")
        self._arrays = {}

    def _array(self, name):
        if name not in self._arrays:
            self._arrays[name] = self.group[name]
        return self._arrays[name]

    def write(self, ds1: xr.Dataset) -> None:
        i = int(ds1.member.values[0])
        for name in ds1.data_vars:
            if name != "status":
                self._array(name)[i] = ds1[name].values[0]
        self._array("status")[i] = ds1["status"].values[0]


def record_failure(path: Path, index: int, reason: str) -> None:
    f = Path(path) / FAILURES
    d = json.loads(f.read_text()) if f.exists() else {}
    d[str(index)] = reason
    tmp = f.with_suffix(".tmp")
    tmp.write_text(json.dumps(d, indent=1))
    tmp.replace(f)


def failures(path: Path) -> dict[int, str]:
    f = Path(path) / FAILURES
    return {int(k): v for k, v in json.loads(f.read_text()).items()} if f.exists() else {}


def log_run(path: Path, entry: dict) -> None:
    with open(Path(path) / RUNS, "a") as fh:
        fh.write(json.dumps(entry) + "\n")


def runs(path: Path) -> list[dict]:
    f = Path(path) / RUNS
    return [json.loads(line) for line in f.read_text().splitlines()] if f.exists() else []
