"""Pictures of a stored ensemble (matplotlib, PNG, labelled with units)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from .stats import exceedance_probability, parameter_names, successful


def plot_all(ds: xr.Dataset, out: Path, threshold: float | None = None) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    made = []
    ok = successful(ds)
    if ok.sizes["member"] == 0:
        raise ValueError("the store holds no successful member yet; nothing to plot")
    names = parameter_names(ds)
    for var, key, what, png in (("thickness", "deposit_threshold_m", "deposit", "exceedance.png"),
                                ("max_depth", "peak_threshold_m", "flow (peak depth)", "affected_exceedance.png")):
        if var not in ds or (var == "max_depth" and "thalweg_x" not in ds.coords):
            continue            # the peak-depth map is drawn for DEM scenes, where it is the hazard map
        thr = threshold if threshold is not None else float(ds.attrs.get(key, 1e-3)) \
            if isinstance(ds.attrs.get(key), (int, float)) else 1e-3
        p = exceedance_probability(ds, thr, var).compute()
        fig, ax = plt.subplots(figsize=(9, 4) if "thalweg_x" not in ds.coords else (7, 7), layout="constrained")
        background = _background(ax, ds)
        m = ax.pcolormesh(ds.x, ds.y, np.where(p > 0, p, np.nan), cmap="viridis", vmin=0, vmax=1, shading="auto",
                          alpha=0.8 if "thalweg_x" in ds.coords else 1.0)
        if "thalweg_x" in ds.coords:
            ax.plot(ds.thalweg_x, ds.thalweg_y, "k--", lw=1, label="thalweg")
            ax.legend(fontsize=8, loc="lower right")
        fig.colorbar(m, ax=ax, label=f"P[{var} > {thr:g} m] (1)")
        ax.set_aspect("equal")
        crs = "" if "crs" not in ds.variables else " (map, " + _crs_name(ds) + ")"
        ax.set_xlabel("x (m)" + crs)
        ax.set_ylabel("y (m)")
        ax.set_title(f"{what} exceedance probability, {ok.sizes['member']} members\n({background})", fontsize=9)
        ax.tick_params(axis="x", labelrotation=30)
        made.append(out / png)
        fig.savefig(made[-1], dpi=110)
        plt.close(fig)
    r = ok["runout"].values
    r = r[np.isfinite(r)]
    if r.size == 0:
        print("no member left a deposit on the grid: no runout histogram or scatter")
    else:
        made += _runout_plots(plt, ds, ok, r, names, out)
    if "gauge_depth" in ds:
        g = ok["gauge_depth"].values
        tg = ds["gauge_time"].values
        fig, axes = plt.subplots(g.shape[1], 1, figsize=(8, 2.6 * g.shape[1]), squeeze=False, layout="constrained")
        for k, ax in enumerate(axes[:, 0]):
            with warnings.catch_warnings():          # times after every member stopped recording are all-NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                lo, med, hi = np.nanquantile(g[:, k], [0.05, 0.5, 0.95], axis=0)
            ax.fill_between(tg, lo, hi, alpha=0.3, label="5-95 % of members")
            ax.plot(tg, med, label="median")
            ax.set_ylabel("depth (m)")
            ax.set_title(f"gauge at x = {float(ds.gauge_x[k]):g} m, y = {float(ds.gauge_y[k]):g} m", fontsize=9)
            ax.legend(fontsize=8)
        axes[-1, 0].set_xlabel("time since release (s)")
        made.append(out / "gauge_envelopes.png")
        fig.savefig(made[-1], dpi=110)
        plt.close(fig)
    return made


def _runout_plots(plt, ds, ok, r, names, out):
    made = []
    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    ax.hist(r, bins=max(5, min(40, r.size // 3)), color="tab:blue", edgecolor="k")
    ax.set_xlabel("runout, distal limit of the deposit (m)")
    ax.set_ylabel("members")
    ax.set_title("runout distribution")
    made.append(out / "runout_histogram.png")
    fig.savefig(made[-1], dpi=110)
    plt.close(fig)
    if names:
        fig, axes = plt.subplots(1, len(names), figsize=(4 * len(names), 3.6), squeeze=False, layout="constrained")
        for ax, n in zip(axes[0], names):
            ax.scatter(ok[n].values, ok["runout"].values, s=12)
            ax.set_xlabel(f"{n} ({ds[n].attrs.get('units', '')})")
            ax.set_ylabel("runout (m)")
            ax.grid(alpha=0.3)
        made.append(out / "runout_vs_parameters.png")
        fig.savefig(made[-1], dpi=110)
        plt.close(fig)
    return made


def _background(ax, ds) -> str:
    """A hillshade of a DEM (NaN elevations: NODATA) or contours of a flume's bed; returns what was drawn."""
    if "elevation" not in ds.coords:
        return "no bed"
    z = ds.elevation.values.astype(float)
    if "thalweg_x" in ds.coords:
        dx = float(ds.x[1] - ds.x[0]) if ds.x.size > 1 else 1.0
        dy = float(ds.y[1] - ds.y[0]) if ds.y.size > 1 else dx
        ax.pcolormesh(ds.x, ds.y, hillshade(z, dx, dy), cmap="gray", shading="auto")
        return "over a hillshade of the DEM"
    ax.contour(ds.x, ds.y, z, levels=15, colors="0.6", linewidths=0.5)
    return "grey: bed contours"


def hillshade(z: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """Hillshade in [0, 1] of elevations ``z[j, i]`` (j northwards) lit from the north-west, NaN where z is NaN
    (NODATA)."""
    from matplotlib.colors import LightSource
    ok = np.isfinite(z)
    shade = LightSource(azdeg=315, altdeg=45).hillshade(np.where(ok, z, np.nanmin(z)), dx=dx, dy=dy)
    return np.where(ok, shade, np.nan)


def _crs_name(ds) -> str:
    wkt = str(ds["crs"].attrs.get("crs_wkt", ""))
    start = wkt.find('"')
    return wkt[start + 1:wkt.find('"', start + 1)] if start >= 0 else "CRS in the store"
