"""Ensemble statistics over the successful members of a stored study (``xarray.open_zarr`` is all you need;
these are the usual questions, answered with labelled results), and a store as a pandas table (one row per
member) and point queries on its maps.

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

from .status import STATUS_DONE, STATUS_NAMES


def parameter_names(ds: xr.Dataset) -> list[str]:
    """The varied parameters of a stored ensemble in the study file's order, the order of the design's columns.

    A store records it in its ``varied_parameters`` attribute: zarr returns coordinates sorted by name, so their
    order is not the sample's.  A dataset without the attribute (built in memory, or a store of runout 0.1) falls
    back to its parameter coordinates in the order it holds them.
    """
    coords = [c for c in ds.coords if ds[c].dims == ("member",) and c != "member"]
    declared = ds.attrs.get("varied_parameters")
    if declared is None:
        return coords
    names = json.loads(declared) if isinstance(declared, str) else list(declared)
    if sorted(names) != sorted(coords):
        raise ValueError(f"the store's varied_parameters {names} do not match its parameter coordinates {coords}")
    return names


def successful(ds: xr.Dataset) -> xr.Dataset:
    """The members whose status is done."""
    return ds.isel(member=np.flatnonzero(ds["status"].values == STATUS_DONE))


def exceedance_probability(ds: xr.Dataset, threshold: float, var: str = "thickness") -> xr.DataArray:
    """P[var > threshold] per cell over successful members (a map in [0, 1])."""
    ok = successful(ds)
    p = (ok[var] > threshold).mean("member")
    p.attrs = dict(units="1", long_name=f"probability that {var} exceeds {threshold:g} "
                                        f"{ds[var].attrs.get('units', '')}".strip(),
                   members=int(ok.sizes["member"]))
    return p.rename(f"p_{var}_gt")


def quantile_map(ds: xr.Dataset, q, var: str = "thickness") -> xr.DataArray:
    """Quantile(s) q of var per cell over successful members."""
    ok = successful(ds)
    out = ok[var].chunk({"member": -1}).quantile(q, dim="member")
    out.attrs = dict(ds[var].attrs, long_name=f"quantile of {ds[var].attrs.get('long_name', var)}")
    return out


def runout_distribution(ds: xr.Dataset, var: str = "runout") -> dict:
    """Summary of a scalar over successful members: count, mean, sd and quantiles."""
    v = successful(ds)[var].values
    v = v[np.isfinite(v)]
    if v.size == 0:
        return dict(n=0)
    q = np.quantile(v, [0.05, 0.25, 0.5, 0.75, 0.95])
    return dict(n=int(v.size), mean=float(v.mean()), sd=float(v.std(ddof=1)) if v.size > 1 else 0.0,
                min=float(v.min()), q05=q[0], q25=q[1], median=q[2], q75=q[3], q95=q[4], max=float(v.max()),
                units=ds[var].attrs.get("units", ""))


def sobol_indices(ds: xr.Dataset, var: str = "runout") -> dict:
    """First-order and total Sobol indices of ``var`` (SALib) for a Saltelli design with every member done."""
    from SALib.analyze import sobol
    if ds.attrs.get("design") != "saltelli":
        raise ValueError(f"sobol_indices needs a saltelli design, this store holds design = {ds.attrs.get('design')!r}")
    names = _saltelli_order(ds)
    if not np.all(ds["status"].values == STATUS_DONE):
        raise ValueError("sobol_indices needs every member of the Saltelli design done; run the study to the end "
                         "(and --retry-failed)")
    y = ds[var].values.astype(float)
    if not np.all(np.isfinite(y)):
        raise ValueError(f"{var} is not finite for every member")
    problem = dict(num_vars=len(names), names=names, bounds=[[0.0, 1.0]] * len(names))
    res = sobol.analyze(problem, y, calc_second_order=False)
    return {n: dict(S1=float(res["S1"][k]), S1_conf=float(res["S1_conf"][k]), ST=float(res["ST"][k]),
                    ST_conf=float(res["ST_conf"][k])) for k, n in enumerate(names)}


def _saltelli_columns(ds: xr.Dataset, names: list[str]) -> list[str] | None:
    """The parameters in the order of a Saltelli sample's columns, read from the sample itself, or None where it
    cannot tell.  SALib's rows come in blocks of d + 2, (A, AB_1, ..., AB_d, B), and AB_i differs from A in
    column i alone."""
    d = len(names)
    x = np.column_stack([ds[n].values for n in names]) if d else np.zeros((ds.sizes["member"], 0))
    if d == 0 or x.shape[0] % (d + 2):
        return None
    blocks = x.reshape(-1, d + 2, d)
    order = []
    for i in range(d):
        cols = np.flatnonzero(np.any(blocks[:, 1 + i] != blocks[:, 0], axis=0))
        if cols.size != 1:
            return None
        order.append(names[cols[0]])
    return order if len(set(order)) == d else None


def _saltelli_order(ds: xr.Dataset) -> list[str]:
    """The design's column order: the store's declared order, checked against the sample where it can be."""
    names = parameter_names(ds)
    seen = _saltelli_columns(ds, names)
    if "varied_parameters" in ds.attrs:
        if seen is not None and seen != names:
            raise ValueError(f"the store declares its parameters as {names}, but its Saltelli sample varies them in "
                             f"the order {seen}")
        return names
    if seen is None and len(names) > 1:
        raise ValueError(f"cannot tell the order of the Saltelli design's columns ({names}): the store does not "
                         f"record it (varied_parameters) and the sample does not show it")
    return seen or names


def status_counts(status: np.ndarray) -> str:
    """``"12 done, 1 failed, 3 invalid, 0 unstable, 0 pending"`` (invalid and unstable only where the store has
    them, so the summary of an ordinary study reads as before)."""
    n = {name: int((status == code).sum()) for code, name in enumerate(STATUSES)}
    shown = ["done", "failed"] + [k for k in ("invalid", "unstable") if n[k]] + ["pending"]
    return ", ".join(f"{n[k]} {k}" for k in shown)


def summary(ds: xr.Dataset) -> str:
    st = ds["status"].values
    names = parameter_names(ds)
    lines = [ds.attrs.get("title", "runout ensemble"),
             f"  {st.size} members: {status_counts(st)}; design {ds.attrs.get('design')} "
             f"(seed {ds.attrs.get('seed')}), "
             f"created {ds.attrs.get('created')} by {ds.attrs.get('source')}"]
    for n in names:
        v = ds[n].values
        codes, labels = _flags(ds[n])
        if labels:                      # a categorical parameter: members and median runout per category
            runout = ds["runout"].values if "runout" in ds else np.full(v.shape, np.nan)
            parts = []
            for code, label in zip(codes, labels):
                sel = (v == code) & (st == 1)
                r = runout[sel][np.isfinite(runout[sel])]
                parts.append(f"{label} {int((v == code).sum())}" + (f" (runout median {np.median(r):.4g})"
                                                                    if r.size else ""))
            lines.append(f"  parameter {n} (categorical): " + ", ".join(parts))
            continue
        lines.append(f"  parameter {n} [{ds[n].attrs.get('units', '')}]: {v.min():.4g} .. {v.max():.4g}")
    fixed = json.loads(ds.attrs.get("fixed_parameters", "{}"))
    if fixed:
        lines.append("  fixed: " + ", ".join(f"{k} = {v:g}" for k, v in fixed.items()))
    for var in ("runout", "travel_angle", "runout_peak", "travel_angle_peak", "affected_area", "deposit_area",
                "max_thickness", "csi", "hss", "tpr", "fpr", "stop_time", "deposition_time", "rest_time",
                "moving_fraction", "snout_share"):
        if var not in ds:
            continue
        d = runout_distribution(ds, var)
        if d.get("n"):
            lines.append(f"  {var} [{d['units']}]: median {d['median']:.4g}, 5-95 % {d['q05']:.4g} .. {d['q95']:.4g}"
                         f", mean {d['mean']:.4g} +/- {d['sd']:.4g}")
    lines += _stopping(ds)
    if "gauge_surges" in ds:
        s = successful(ds)["gauge_surges"].values
        if s.size:
            xs = ds["gauge_x"].values
            lines.append("  surges per gauge (median / max over members): " + ", ".join(
                f"x = {x:g} m: {np.nanmedian(s[:, k]):g} / {np.nanmax(s[:, k]):g}" for k, x in enumerate(xs)))
    if ds.attrs.get("design") == "saltelli" and np.all(st == 1):
        try:
            for n, v in sobol_indices(ds).items():
                lines.append(f"  Sobol indices of runout for {n}: first order {v['S1']:.2f} +/- {v['S1_conf']:.2f}, "
                             f"total {v['ST']:.2f} +/- {v['ST_conf']:.2f}")
        except ValueError as exc:
            lines.append(f"  Sobol indices: {exc}")
        lines += _more_sobol(ds)
    lines += _auroc(ds)
    maps = [v for v in ds.data_vars if ds[v].dims == ("member", "y", "x")]
    lines.append("  maps: " + (", ".join(maps) if maps else "none") + "; variables: " +
                 ", ".join(sorted(v for v in ds.data_vars if ds[v].dims == ("member",))))
    return "\n".join(lines)


def _auroc(ds: xr.Dataset) -> list[str]:
    """AUROC of the ensemble's exceedance map (the fraction of done members whose peak depth exceeded the peak
    threshold) against the store's reference footprint, the score of an ensemble as a hazard map."""
    if "reference_footprint" not in ds.coords or "max_depth" not in ds:
        return []
    from solver.skill import auroc
    thr = ds.attrs.get("peak_threshold_m")
    if not isinstance(thr, (int, float)):
        return []
    done = ds["status"].values == 1
    if not done.any():
        return []
    exceed = (ds["max_depth"].isel(member=np.flatnonzero(done)) > thr).mean("member").values
    ref = ds["reference_footprint"].values == 1
    valid = np.isfinite(ds["elevation"].values) if "elevation" in ds.coords else None
    area = auroc(exceed, ref, valid=valid)
    return [f"  AUROC of the exceedance map (peak depth > {thr:g} m, {int(done.sum())} members) against the "
            f"reference footprint: {area:.3f}"]


def _more_sobol(ds: xr.Dataset) -> list[str]:
    """One line of first-order / total Sobol indices for the deepest deposit, the volume that left the grid and the
    arrival at each gauge (where every member has a finite value: a member whose mass all left has no runout, one
    that never reached a gauge no arrival)."""
    cases = [("max_thickness", "max_thickness", ds), ("volume_outflow", "volume_outflow", ds)]
    if "gauge_arrival" in ds:
        cases += [("gauge_arrival", f"gauge_arrival at x = {x:g} m", ds.isel(gauge=k))
                  for k, x in enumerate(ds["gauge_x"].values)]
    lines = []
    for var, label, part in cases:
        try:
            idx = sobol_indices(part, var)
        except ValueError as exc:
            lines.append(f"  Sobol indices of {label}: {exc}")
            continue
        lines.append(f"  Sobol indices of {label} (first order / total): " + ", ".join(
            f"{n} {v['S1']:.2f} / {v['ST']:.2f}" for n, v in idx.items()))
    return lines


def _flags(da: xr.DataArray) -> tuple[list, list[str]]:
    """The CF ``flag_values`` of a coded variable and their ``flag_meanings``."""
    names = str(da.attrs.get("flag_meanings", "")).split()
    return list(da.attrs.get("flag_values", range(len(names)))), names


def _stopping(ds: xr.Dataset) -> list[str]:
    """How the successful members ended: how many formed their deposit, how many came wholly to rest, and the
    stop rules that ended them."""
    done = successful(ds)
    n = done.sizes["member"]
    if n == 0:
        return []
    out = []
    if "deposition_time" in done and "rest_time" in done:
        formed = int(np.isfinite(done["deposition_time"].values).sum())
        rested = int(np.isfinite(done["rest_time"].values).sum())
        out.append(f"  deposit formed in {formed} of {n} members; all motion ceased in {rested} of {n}")
    if "deposit_found" in done:
        none = int((done["deposit_found"].values == 0).sum())
        if none:
            out.append(f"  {none} of {n} members left no deposit thicker than the threshold (everything left the "
                       f"grid or spread thinner): their runout is NaN and the statistics above leave them out")
    if "stop_rule" in done:
        values, names = _flags(done["stop_rule"])
        name = dict(zip(values, names))
        codes, counts = np.unique(done["stop_rule"].values, return_counts=True)
        out.append("  stopped by: " + ", ".join(f"{name.get(int(c), c)} {k}" for c, k in zip(codes, counts)))
    return out


# ---- the members as a pandas table, and one cell of the maps

STATUSES = STATUS_NAMES                        # code 0, 1, ... -> pending, done, failed, invalid, unstable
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
    varied = parameter_names(ds)
    const = json.loads(ds.attrs.get("constant_parameters") or ds.attrs.get("fixed_parameters") or "{}")
    return varied, {k: v for k, v in const.items() if k not in varied}


# the results first, then the run's own figures; anything else a store holds after them, by name
ORDER = ("runout", "travel_angle", "deposit_area", "volume", "max_thickness", "length", "width", "centroid_x",
         "centroid_y", "stop_time", "stop_rule", "deposit_found", "deposition_time", "rest_time", "moving_fraction",
         "mass_error", "volume_outflow", "wall_time", "steps", "cell_updates")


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
    member: ``hash``; ``status`` (a category: pending, done, failed, invalid, unstable; :mod:`ensemble.status`) and
    ``reason`` (why a member is not done, "" for the others); every parameter, varied or shared by all members;
    every scalar result (``runout``, ``travel_angle``, ``deposit_area``, ``volume``, ``max_thickness``,
    ``stop_time``, ``stop_rule`` (a category named by the rule), ``mass_error``, ``peak_speed``, ``speed_bound``,
    ``wall_time``, ``steps``, ...).  Results of members that are not done are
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
    cols["reason"] = np.array([reasons.get(int(i), "(no reason recorded)") if c >= 2 else ""
                               for i, c in zip(index, code)], dtype=object)
    for k in varied:
        cols[k] = small[k].values.astype(np.float64)
    for k, v in const.items():
        cols[k] = np.full(n, float(v))
    for k in scalars:
        v = small[k].values
        if k == "stop_rule":
            values, names = _flags(ds[k])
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
