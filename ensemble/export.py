"""GIS maps out of a results store: per-member and ensemble rasters (GeoTIFF or ESRI ASCII) with the CRS.

``runout export RESULTS.zarr --to FOLDER [--format geotiff|asc]`` writes, for every map the store holds
(``thickness``, ``max_depth``, ``max_speed``, ``arrival_time``, ``lambda_at_rest``):

* ``{map}_member{i:05d}.{tif|asc}`` for every member that is done (``--members none`` skips them);
* ``{map}_q05``, ``_q50``, ``_q95`` (``--quantiles``): the quantiles across the done members, cell by cell, NaN
  where no member has a value;
* for the depth maps (``thickness``, ``max_depth``), ``{map}_exceedance.{ext}``: the fraction of done members whose
  value exceeds the threshold (the deposit threshold for ``thickness``, the peak threshold for ``max_depth``, or
  ``--threshold``), the hazard map of an ensemble.

Rows are written north-up (the store's y runs northwards); NODATA is NaN in GeoTIFF and -9999 in ASCII; the CRS
is the store's ``crs`` variable (``crs_wkt``), as a GeoTIFF's own CRS or an ASCII grid's ``.prj``.  GeoTIFF
needs rasterio (the ``geo`` extra); ESRI ASCII needs nothing and wants square cells.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from solver.terrain import write_ascii_grid

from .status import STATUS_DONE

FORMATS = {"geotiff": ".tif", "asc": ".asc"}
DEPTH_MAPS = ("thickness", "max_depth")
MAPS = ("thickness", "max_depth", "max_speed", "arrival_time", "lambda_at_rest")
BLOCK_BYTES = 256 * 2 ** 20      # member x rows blocks read at once for the quantiles


class RasterWriter:
    """Writes ``a[j, i]`` (j northwards) on the store's grid in one format, with the store's CRS."""

    def __init__(self, x: np.ndarray, y: np.ndarray, crs: str, fmt: str):
        if fmt not in FORMATS:
            raise ValueError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
        self.dx = float(x[1] - x[0]) if x.size > 1 else 1.0
        self.dy = float(y[1] - y[0]) if y.size > 1 else self.dx
        self.x0 = float(x[0]) - 0.5 * self.dx
        self.y0 = float(y[0]) - 0.5 * self.dy
        self.ny, self.nx = y.size, x.size
        self.crs, self.fmt = crs, fmt
        if fmt == "asc" and not math.isclose(self.dx, self.dy, rel_tol=1e-9):
            raise ValueError(f"--format asc: ESRI ASCII grids have square cells, this grid's are {self.dx:g} x "
                             f"{self.dy:g} m; write geotiff")
        if fmt == "geotiff":
            try:
                import rasterio  # noqa: F401
            except ImportError:
                raise ValueError("--format geotiff needs rasterio, the optional geo extra (pip install '.[geo]'); "
                                 "or write --format asc") from None

    def write(self, path: Path, a: np.ndarray, description: str = "") -> Path:
        path = path.with_suffix(FORMATS[self.fmt])
        if self.fmt == "asc":
            write_ascii_grid(path, a, self.dx, self.x0, self.y0, crs=self.crs)
            return path
        import rasterio
        from rasterio.transform import Affine
        transform = Affine(self.dx, 0.0, self.x0, 0.0, -self.dy, self.y0 + self.ny * self.dy)   # north-up
        with rasterio.open(path, "w", driver="GTiff", height=self.ny, width=self.nx, count=1, dtype="float32",
                           crs=self.crs or None, transform=transform, nodata=np.nan, compress="deflate") as dst:
            dst.write(np.asarray(a, np.float32)[::-1], 1)
            if description:
                dst.set_band_description(1, description)
        return path


def store_crs(ds) -> str:
    return str(ds["crs"].attrs.get("crs_wkt", "")) if "crs" in ds.variables else ""


def thresholds(ds) -> dict:
    """The thresholds the store's study used: deposit (thickness) and peak (max_depth), from its attributes."""
    dep = ds.attrs.get("deposit_threshold_m")
    peak = ds.attrs.get("peak_threshold_m", dep)
    as_float = (lambda v: float(v) if isinstance(v, (int, float)) else None)
    return dict(thickness=as_float(dep), max_depth=as_float(peak) if as_float(peak) is not None else as_float(dep))


def export(store, folder, fmt: str = "geotiff", members: bool = True, threshold: float | None = None,
           quantiles=(0.05, 0.5, 0.95)) -> list[Path]:
    """Write the maps of ``store`` into ``folder`` (created); returns the files written."""
    import xarray as xr

    ds = xr.open_zarr(store)
    maps = [m for m in MAPS if m in ds.data_vars]
    if not maps:
        raise ValueError(f"{store}: the store holds no maps (the study's outputs.maps was empty)")
    for q in quantiles:
        if not 0.0 <= q <= 1.0:
            raise ValueError(f"--quantiles must lie in [0, 1], got {q}")
    if threshold is not None and not (math.isfinite(threshold) and threshold > 0.0):
        raise ValueError(f"--threshold must be a depth > 0 m, got {threshold}")
    writer = RasterWriter(ds.x.values, ds.y.values, store_crs(ds), fmt)
    done = np.flatnonzero(ds.status.values == STATUS_DONE)
    if not done.size:
        raise ValueError(f"{store}: no member is done yet; nothing to export")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name in maps:
        var = ds[name]
        if members:
            for i in done:
                written.append(writer.write(folder / f"{name}_member{int(ds.member[i]):05d}",
                                            var.isel(member=int(i)).values, f"{name} of member {int(i)}"))
        qs, exceed = _ensemble(var, done, quantiles, _threshold(name, threshold, ds))
        for q, a in zip(quantiles, qs):
            written.append(writer.write(folder / f"{name}_q{round(100 * q):02d}", a,
                                        f"{name}: quantile {q:g} across {done.size} members"))
        if exceed is not None:
            written.append(writer.write(folder / f"{name}_exceedance", exceed[0],
                                        f"fraction of {done.size} members with {name} > {exceed[1]:g} m"))
    (folder / "export.json").write_text(json.dumps(dict(
        store=str(store), format=fmt, members_done=int(done.size), maps=maps, quantiles=list(quantiles),
        thresholds={m: _threshold(m, threshold, ds) for m in maps if m in DEPTH_MAPS}, crs=store_crs(ds)), indent=1))
    return written


def _threshold(name: str, given: float | None, ds) -> float | None:
    if name not in DEPTH_MAPS:
        return None
    return given if given is not None else thresholds(ds)[name]


def _ensemble(var, done: np.ndarray, quantiles, threshold: float | None):
    """Quantiles across the done members and the exceedance fraction, read in blocks of rows."""
    n, ny, nx = done.size, var.shape[1], var.shape[2]
    rows = max(1, int(BLOCK_BYTES // max(1, n * nx * 4)))
    qs = [np.full((ny, nx), np.nan, np.float32) for _ in quantiles]
    frac = np.zeros((ny, nx), np.float32) if threshold is not None else None
    for j0 in range(0, ny, rows):
        block = np.asarray(var.isel(member=done, y=slice(j0, j0 + rows)).values, dtype=np.float64)
        if quantiles:
            have = np.isfinite(block).any(axis=0)
            filled = np.where(have[None], block, 0.0)         # all-NaN cells: NaN out, without numpy's warning
            vals = np.nanquantile(filled, list(quantiles), axis=0)
            for k in range(len(quantiles)):
                qs[k][j0:j0 + rows] = np.where(have, vals[k], np.nan)
        if frac is not None:
            frac[j0:j0 + rows] = np.mean(np.nan_to_num(block, nan=0.0) > threshold, axis=0)
    return qs, ((frac, threshold) if frac is not None else None)
