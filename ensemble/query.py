"""A results store as a pandas table, one row per member, and point queries on its maps.

:func:`table` answers the questions asked of the members themselves (which ran furthest, how runout depends on a
parameter, which failed and why)::

    t = ensemble.table(xr.open_zarr("sand.zarr"))
    t.query("status == 'done' and runout > 1.2")
    t.groupby(pd.cut(t.phi_bed, 3), observed=True).runout.median()
    t.attrs["units"]["runout"]                     # 'm' (also ensemble.units(ds))

:func:`point` answers the questions asked of one cell of the maps, reading only that cell of each member's map
(the same as ``ds.thickness.sel(x=X, y=Y, method="nearest").where(ds.status == 1).quantile([0.05, 0.5, 0.95])``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from .status import STATUS_DONE, STATUS_MEANINGS

STATUSES = STATUS_MEANINGS.split()             # code 0, 1, 2 -> pending, done, failed
MAP_DIMS = ("member", "y", "x")
QUANTILES = (0.05, 0.5, 0.95)


def _dataset(ds) -> xr.Dataset:
    if isinstance(ds, xr.Dataset):
        return ds
    from .store import is_store
    if not is_store(ds):
        raise ValueError(f"{ds!s} is not a runout results store; make one with runout run")
    return xr.open_zarr(ds)


def _failures(ds: xr.Dataset) -> dict[int, str]:
    """The failure reasons recorded beside the store's arrays (``runout_failures.json``), or none for a dataset
    that was not opened from a store."""
    from .store import failures
    src = ds.encoding.get("source")
    return failures(Path(src)) if src and Path(src).is_dir() else {}


def _parameters(ds: xr.Dataset) -> tuple[list[str], dict[str, float]]:
    from .stats import parameter_names
    varied = parameter_names(ds)
    const = json.loads(ds.attrs.get("constant_parameters") or ds.attrs.get("fixed_parameters") or "{}")
    return varied, {k: v for k, v in const.items() if k not in varied}


# the results first, then the run's own figures; anything else a store holds after them, by name
ORDER = ("runout", "travel_angle", "deposit_area", "volume", "max_thickness", "length", "width", "centroid_x",
         "centroid_y", "stop_time", "stop_rule", "mass_error", "volume_outflow", "wall_time", "steps",
         "cell_updates")


def _scalars(ds: xr.Dataset) -> list[str]:
    skip = {"status", "member_hash"}
    names = [v for v in ds.data_vars if ds[v].dims == ("member",) and v not in skip]
    return sorted(names, key=lambda v: (ORDER.index(v) if v in ORDER else len(ORDER), v))


def units(ds) -> dict[str, str]:
    """CF units of every column of :func:`table` that has them (``'m'``, ``'degree'``, ``'1'``, ...): the units
    attribute of each parameter coordinate and result variable, and the declared units of each constant
    parameter.  The same mapping is ``table(ds).attrs["units"]``."""
    from .schema import PARAMETERS
    ds = _dataset(ds)
    varied, const = _parameters(ds)
    out = {"hash": "1"}
    for k in varied:
        out[k] = ds[k].attrs.get("units", PARAMETERS[k].units if k in PARAMETERS else "")
    for k in const:
        out[k] = PARAMETERS[k].units if k in PARAMETERS else ""
    for k in _scalars(ds):
        if k != "stop_rule":
            out[k] = ds[k].attrs.get("units", "")
    return out


def table(ds) -> pd.DataFrame:
    """One row per member of a store (a Dataset from ``xarray.open_zarr``, or the store's path), indexed by
    member: ``hash``; ``status`` (a category: pending, done, failed) and ``reason`` (why a member failed, "" for
    the others); every parameter, varied or shared by all members; every scalar result (``runout``,
    ``travel_angle``, ``deposit_area``, ``volume``, ``max_thickness``, ``stop_time``, ``stop_rule`` (a category
    named by the rule), ``mass_error``, ``wall_time``, ``steps``, ...).  Results of members that are not done are
    NaN (-1 for the integer counts).  Units: ``df.attrs["units"]`` (see :func:`units`).

    Only the per-member variables are read, never the maps.
    """
    ds = _dataset(ds)
    varied, const = _parameters(ds)
    scalars = _scalars(ds)
    small = ds.reset_coords()[["status", "member_hash", *scalars, *varied]].compute()
    n = small.sizes["member"]
    index = pd.Index(small["member"].values.astype(np.int64), name="member")
    code = small["status"].values.astype(np.int64)
    cols = {"hash": small["member_hash"].values.astype(np.int64),
            "status": pd.Categorical.from_codes(code, categories=STATUSES)}
    reasons = _failures(ds)
    cols["reason"] = np.array([reasons.get(int(i), "(no reason recorded)") if c == 2 else ""
                               for i, c in zip(index, code)], dtype=object)
    for k in varied:
        cols[k] = small[k].values.astype(np.float64)
    for k, v in const.items():
        cols[k] = np.full(n, float(v))
    for k in scalars:
        v = small[k].values
        if k == "stop_rule":
            names = ds[k].attrs.get("flag_meanings", "").split()
            values = list(ds[k].attrs.get("flag_values", range(len(names))))
            codes = np.array([values.index(c) if c in values else -1 for c in v.tolist()])
            cols[k] = pd.Categorical.from_codes(codes, categories=names) if names else v
        else:
            cols[k] = v.astype(np.float64 if v.dtype.kind == "f" else np.int64)
    df = pd.DataFrame(cols, index=index)
    df["reason"] = df["reason"].astype(str)
    df.attrs["units"] = units(ds)
    return df


def _nearest(ds: xr.Dataset, name: str, value: float) -> None:
    c = ds[name].values
    half = abs(float(c[1] - c[0])) / 2 if c.size > 1 else 0.0
    lo, hi = float(c.min()) - half, float(c.max()) + half
    if not (lo <= value <= hi):
        raise ValueError(f"{name} = {value:g} lies outside the grid: its cells cover {name} {lo:g} .. {hi:g} "
                         f"{ds[name].attrs.get('units', 'm')}")


def thresholds(ds: xr.Dataset) -> dict[str, float | None]:
    """The threshold of each map variable for :func:`point`: the study's deposit threshold for the depths and the
    thickness, 0 for the maximum speed (the flow moved over the cell); None for arrival time and pore-pressure
    ratio at rest, where the probability is that of a value at all (the flow reached the cell)."""
    try:
        depth = float(ds.attrs.get("deposit_threshold_m", 1e-3))
    except (TypeError, ValueError):           # "1e-3 of the deepest release": a per-member value, not stored
        depth = 1e-3
    return dict(thickness=depth, max_depth=depth, max_speed=0.0, arrival_time=None, lambda_at_rest=None)


def point(ds, x: float, y: float, q=QUANTILES) -> dict:
    """For the cell nearest ``(x, y)`` (the store's coordinates): for each map variable, over the done members,
    the probability of exceeding its threshold (:func:`thresholds`) and the quantiles ``q`` of its finite values.

    Returns ``dict(x=, y=, members=, maps={name: dict(threshold=, p=, n=, quantiles={q: value}, units=)})``.  The
    point is selected lazily, so only that cell of each member's map is computed.
    """
    ds = _dataset(ds)
    maps = [v for v in ds.data_vars if ds[v].dims == MAP_DIMS]
    if not maps:
        raise ValueError("this store holds no maps (the study's outputs.maps is empty)")
    _nearest(ds, "x", float(x))
    _nearest(ds, "y", float(y))
    done = np.flatnonzero(ds["status"].values == STATUS_DONE)
    cell = ds[maps].sel(x=float(x), y=float(y), method="nearest").isel(member=done).compute()
    limits = thresholds(ds)
    out = dict(x=float(cell.x), y=float(cell.y), members=int(done.size), maps={})
    for name in maps:
        v = cell[name].values.astype(np.float64)
        finite = v[np.isfinite(v)]
        th = limits.get(name)
        if done.size == 0:
            p = float("nan")
        elif th is None:
            p = finite.size / done.size
        else:
            p = float(np.mean(np.nan_to_num(v, nan=-np.inf) > th))
        qs = {float(k): float(np.quantile(finite, k)) if finite.size else float("nan") for k in q}
        out["maps"][name] = dict(threshold=th, p=p, n=int(finite.size), quantiles=qs,
                                 units=ds[name].attrs.get("units", ""))
    return out


def format_point(res: dict) -> str:
    lines = [f"cell nearest the point: x = {res['x']:.6g}, y = {res['y']:.6g}; {res['members']} done members"]
    for name, r in res["maps"].items():
        u = f" {r['units']}" if r["units"] not in ("", "1") else ""
        what = "reached" if r["threshold"] is None else f"> {r['threshold']:g}{u}"
        qs = ", ".join(f"{100 * k:g} % {v:.4g}" for k, v in r["quantiles"].items())
        lines.append(f"  {name}: P({what}) = {r['p']:.3f}; quantiles over {r['n']} members with a value: {qs}{u}")
    return "\n".join(lines)


def one_line(reason: str, width: int = 160) -> str:
    """A failure reason on one line: its first line, whitespace collapsed, cut to ``width`` characters."""
    first = " ".join((reason or "").strip().split(" | ")[0].split())
    return first if len(first) <= width else first[:width - 3] + "..."
