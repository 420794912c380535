"""Deposit and runout statistics of a result: plain numpy on the final fields."""

from __future__ import annotations

import math

import numpy as np


def deposit_summary(result, terrain, threshold: float, origin_x: float | None = None) -> dict:
    """Scalars that describe where the mass stopped.

    ``threshold`` (m) is the thickness that counts as deposit (a 1 mm isopach for the sand flume, 4 cm for the
    USGS debris flow).  Lengths are along the grid axes: along the bed (profile) or on the map (DEM).

    Returns runout (distal x of the deposit), rear (proximal x), length, width, area (m^2, true bed area of cells
    above threshold), volume (m^3, all mass left on the grid), max_thickness (m), centroid_x/y (m, volume
    weighted), travel_angle (degrees, arctan of drop over horizontal run from the release centroid to the distal
    limit), and the volume balance.
    """
    h = result.depth
    area = terrain.cell_area
    dep = h > threshold
    out = dict(threshold=float(threshold), volume=float(np.sum(h * area)), max_thickness=float(h.max()),
               mass_initial=result.mass_initial, mass_outflow=result.mass_outflow, mass_error=result.mass_error,
               stop_time=result.time, stop_reason=result.stop_reason)
    if not dep.any():
        out.update(runout=math.nan, rear=math.nan, length=0.0, width=0.0, area=0.0, centroid_x=math.nan,
                   centroid_y=math.nan, travel_angle=math.nan)
        return out
    cols = np.flatnonzero(dep.any(axis=0))
    rows = np.flatnonzero(dep.any(axis=1))
    dx, dy = terrain.dx, terrain.dy
    vol = h * area
    total = vol.sum()
    cx = float((vol.sum(axis=0) * terrain.x).sum() / total)
    cy = float((vol.sum(axis=1) * terrain.y).sum() / total)
    runout = float(terrain.x[cols[-1]] + 0.5 * dx)
    out.update(runout=runout, rear=float(terrain.x[cols[0]] - 0.5 * dx),
               length=float((cols[-1] - cols[0] + 1) * dx), width=float((rows[-1] - rows[0] + 1) * dy),
               area=float(area[dep].sum()), centroid_x=cx, centroid_y=cy)
    jd, idist = np.argwhere(dep)[np.argmax(np.argwhere(dep)[:, 1])]
    if origin_x is not None:
        i0 = int(np.argmin(np.abs(terrain.x - origin_x)))
        drop = terrain.z[jd, i0] - terrain.z[jd, idist]
        run = terrain.horizontal[jd, idist] - terrain.horizontal[jd, i0]
        out["travel_angle"] = float(math.degrees(math.atan2(drop, run))) if run > 0 else math.nan
    else:
        out["travel_angle"] = math.nan
    return out


def front_position(depth, terrain, threshold: float) -> float:
    """Largest x of a cell deeper than ``threshold`` (NaN if none)."""
    cols = np.flatnonzero((depth > threshold).any(axis=0))
    return float(terrain.x[cols[-1]] + 0.5 * terrain.dx) if cols.size else math.nan
