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
    runout, travel_angle = _distal_along_x(dep, terrain, origin_x)
    out.update(runout=runout, rear=float(terrain.x[cols[0]] - 0.5 * dx),
               length=float((cols[-1] - cols[0] + 1) * dx), width=float((rows[-1] - rows[0] + 1) * dy),
               area=float(area[dep].sum()), centroid_x=cx, centroid_y=cy, travel_angle=travel_angle)
    return out


def _distal_along_x(hit, terrain, origin_x: float | None) -> tuple[float, float]:
    """``(runout, travel_angle)`` of the cells ``hit`` along the grid's x axis: the distal edge of the farthest
    column, and the angle (degrees) of drop over horizontal run from the cell nearest ``origin_x`` (the release
    centroid) to the first hit cell of that column, in the same row.  NaN where nothing is hit; the angle NaN
    without an origin or where the run is not positive."""
    cols = np.flatnonzero(hit.any(axis=0))
    if not cols.size:
        return math.nan, math.nan
    i = cols[-1]
    runout = float(terrain.x[i] + 0.5 * terrain.dx)
    if origin_x is None or not math.isfinite(origin_x):
        return runout, math.nan
    j = int(np.flatnonzero(hit[:, i])[0])
    i0 = int(np.argmin(np.abs(terrain.x - origin_x)))
    drop = terrain.z[j, i0] - terrain.z[j, i]
    run = terrain.horizontal[j, i] - terrain.horizontal[j, i0]
    return runout, float(math.degrees(math.atan2(drop, run))) if run > 0 else math.nan


def front_position(depth, terrain, threshold: float) -> float:
    """Largest x of a cell deeper than ``threshold`` (NaN if none)."""
    cols = np.flatnonzero((depth > threshold).any(axis=0))
    return float(terrain.x[cols[-1]] + 0.5 * terrain.dx) if cols.size else math.nan


def path_summary(result, scene, threshold: float, peak_threshold: float, path=None,
                 corridor: float | None = None) -> dict:
    """Runout, travel angle and affected area measured along the flow path, on DEMs and flumes alike.

    On a DEM (map frame) lengths are horizontal distances ``s`` along ``path`` (a :class:`solver.thalweg.Path`,
    from its first vertex, AvaFrame's AIMEC convention: cells within ``corridor`` m of the path projected onto it,
    :func:`solver.thalweg.runout_along_path`), and travel angles run from the top of the release (its highest
    cell) to the runout point on the path.  On bed-fitted terrain the path is the x axis: ``s`` is x, and the
    travel angle runs from the release centroid, as :func:`deposit_summary` measures it.

    Returns ``runout`` / ``travel_angle`` of the final deposit (thicker than ``threshold``), ``runout_peak`` /
    ``travel_angle_peak`` of the cells the flow reached (peak depth above ``peak_threshold``, AIMEC's runout), and
    ``affected_area`` (m^2 of map, the cells whose peak depth exceeds ``peak_threshold``).  NaN where nothing
    exceeds; the peak values need ``result.max_depth`` (tracked maxima).
    """
    from .thalweg import release_top, runout_along_path, travel_angle

    t = scene.terrain
    peak = result.max_depth if result.max_depth is not None else np.full(t.shape, np.nan)
    valid = t.valid_mask
    if t.frame == "map":
        if path is None:
            raise ValueError("path: a DEM's runout is measured along a path; give one (solver.thalweg.Path)")
        z_top, s_top, _, _ = release_top(scene.depth, t.z, t.x, t.y, path)
        out = {}
        for key, field, thr in (("", result.depth, threshold), ("_peak", peak, peak_threshold)):
            r = runout_along_path(field, t.x, t.y, path, thr, corridor, valid)
            if math.isfinite(r["runout_s"]):
                j, i = t.cell_index(r["runout_x"], r["runout_y"])
                angle = travel_angle(z_top, s_top, float(t.z[j, i]), r["runout_s"])
            else:
                angle = math.nan
            out["runout" + key] = r["runout_s"]
            out["travel_angle" + key] = angle
            if key:
                out["affected_area"] = r["affected_area"]
        return out
    vol0 = scene.depth * t.cell_area
    x0 = float((vol0.sum(axis=0) * t.x).sum() / vol0.sum()) if vol0.sum() > 0 else math.nan
    out = {}
    for key, field, thr in (("", result.depth, threshold), ("_peak", peak, peak_threshold)):
        hit = (field > thr) & valid
        out["runout" + key], out["travel_angle" + key] = _distal_along_x(hit, t, x0)
    out["affected_area"] = float(np.count_nonzero(hit) * t.dx * t.dy)      # hit: the peak depth's, the last
    return out
