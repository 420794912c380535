"""Ensemble statistics over the successful members of a stored study (``xarray.open_zarr`` is all you need;
these are the usual questions, answered with labelled results)."""

from __future__ import annotations

import json

import numpy as np
import xarray as xr

from .status import STATUS_DONE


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


def summary(ds: xr.Dataset) -> str:
    st = ds["status"].values
    names = parameter_names(ds)
    lines = [ds.attrs.get("title", "runout ensemble"),
             f"  {st.size} members: {int((st == 1).sum())} done, {int((st == 2).sum())} failed, "
             f"{int((st == 0).sum())} pending; design {ds.attrs.get('design')} (seed {ds.attrs.get('seed')}), "
             f"created {ds.attrs.get('created')} by {ds.attrs.get('source')}"]
    for n in names:
        v = ds[n].values
        lines.append(f"  parameter {n} [{ds[n].attrs.get('units', '')}]: {v.min():.4g} .. {v.max():.4g}")
    fixed = json.loads(ds.attrs.get("fixed_parameters", "{}"))
    if fixed:
        lines.append("  fixed: " + ", ".join(f"{k} = {v:g}" for k, v in fixed.items()))
    for var in ("runout", "travel_angle", "deposit_area", "max_thickness", "stop_time"):
        d = runout_distribution(ds, var)
        if d.get("n"):
            lines.append(f"  {var} [{d['units']}]: median {d['median']:.4g}, 5-95 % {d['q05']:.4g} .. {d['q95']:.4g}"
                         f", mean {d['mean']:.4g} +/- {d['sd']:.4g}")
    if ds.attrs.get("design") == "saltelli" and np.all(st == 1):
        try:
            for n, v in sobol_indices(ds).items():
                lines.append(f"  Sobol indices of runout for {n}: first order {v['S1']:.2f} +/- {v['S1_conf']:.2f}, "
                             f"total {v['ST']:.2f} +/- {v['ST_conf']:.2f}")
        except ValueError as exc:
            lines.append(f"  Sobol indices: {exc}")
    maps = [v for v in ds.data_vars if ds[v].dims == ("member", "y", "x")]
    lines.append("  maps: " + (", ".join(maps) if maps else "none") + "; variables: " +
                 ", ".join(sorted(v for v in ds.data_vars if ds[v].dims == ("member",))))
    return "\n".join(lines)
