"""GIS inputs of a DEM scene: release areas, walls and a thalweg from vector files, and a reference footprint.

Vector files (ESRI shapefile, GeoPackage, GeoJSON, whatever GDAL/OGR reads) are read with pyogrio and shapely, the
optional ``geo`` extra (``pip install '.[geo]'``); a study that names one without them gets one line saying so.
Rasters go through :meth:`solver.Terrain.from_file` (ESRI ASCII here, GeoTIFF with rasterio).

Rasterising follows the cell centres: a cell belongs to a polygon when its centre lies inside it (AvaFrame's
com1DFA does the same), and to a wall line when the line passes within half a cell diagonal of its centre, so that
a wall drawn as a line is at least one cell thick and has no diagonal gaps a flow could leak through.

Where the DEM and a vector file both carry a CRS and they differ, the file is refused: nothing is reprojected.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from solver import Terrain
from solver.thalweg import Path as Thalweg

GEO_EXTRA = "pip install '.[geo]'"


def _geo(field: str):
    try:
        import pyogrio
        import shapely
    except ImportError:
        raise ValueError(f"{field}: reading vector files needs the optional geo extra ({GEO_EXTRA})") from None
    return pyogrio, shapely


def read_vector(path, field: str, terrain: Terrain | None = None):
    """``(geometries, attributes)`` of a vector file: shapely geometries and a dict of attribute arrays.

    ``field`` names the study field in errors.  With ``terrain``, a CRS of the file that differs from the DEM's
    is refused."""
    pyogrio, shapely = _geo(field)
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{field}: no such file {str(path)!r}")
    try:
        meta, _, wkb, values = pyogrio.raw.read(path)
    except Exception as exc:        # GDAL's own errors name no field
        raise ValueError(f"{field}: {str(path)!r} is not a vector file GDAL can read ({type(exc).__name__})") \
            from None
    geoms = [g for g in shapely.from_wkb(wkb) if g is not None and not g.is_empty]
    if not geoms:
        raise ValueError(f"{field}: {str(path)!r} holds no geometry")
    if terrain is not None and terrain.crs and meta.get("crs"):
        if not same_crs(terrain.crs, meta["crs"]):
            raise ValueError(f"{field}: {str(path)!r} is in another CRS than the DEM ({meta['crs']}); reproject "
                             f"it to the DEM's")
    return geoms, dict(zip(meta["fields"], values))


def same_crs(a: str, b: str) -> bool:
    """Whether two CRS definitions (WKT, ``EPSG:n``, ...) name the same system (rasterio's comparison where it is
    installed, which ignores how the WKT was written; else the texts)."""
    try:
        from rasterio.crs import CRS
    except ImportError:
        return a.strip() == b.strip()
    try:
        ca, cb = CRS.from_user_input(a), CRS.from_user_input(b)
    except Exception:
        return a.strip() == b.strip()
    if ca == cb:
        return True
    ea, eb = ca.to_epsg(confidence_threshold=70), cb.to_epsg(confidence_threshold=70)
    return ea is not None and ea == eb


def declared_crs(given: str, found: str, field: str = "scene.crs") -> str:
    """The CRS a study declares for its DEM, as WKT where rasterio can parse it: refused where the DEM's own file
    names another one."""
    try:
        from rasterio.crs import CRS
        wkt = CRS.from_user_input(given).to_wkt()
    except ImportError:
        wkt = given
    except Exception:
        raise ValueError(f"{field}: {given!r} is not a coordinate reference system (give 'EPSG:n' or WKT)") from None
    if found and not same_crs(found, wkt):
        raise ValueError(f"{field}: {given!r} differs from the CRS the DEM's own file names; remove scene.crs")
    return found or wkt


def _centres(terrain: Terrain):
    return np.meshgrid(terrain.x, terrain.y)


def release_from_polygons(path, terrain: Terrain, thickness: float | None = None,
                          attribute: str = "thickness", field: str = "scene.release_polygons") -> np.ndarray:
    """Bed-normal release depth (m) from polygons: each cell whose centre lies inside a polygon takes the
    polygon's ``attribute`` (or the constant ``thickness``), as AvaFrame's release thickness, measured normal to
    the slope.  Where polygons overlap the larger thickness wins."""
    _, shapely = _geo(field)
    geoms, attrs = read_vector(path, field, terrain)
    if thickness is None:
        if attribute not in attrs:
            raise ValueError(f"{field}: {str(path)!r} has no attribute {attribute!r} (it has {sorted(attrs)}); name "
                             f"one with scene.release_attribute or give scene.release_thickness")
        values = np.asarray(attrs[attribute], dtype=float)
    else:
        values = np.full(len(geoms), float(thickness))
    X, Y = _centres(terrain)
    depth = np.zeros(terrain.shape)
    for k, geom in enumerate(geoms):
        if geom.geom_type not in ("Polygon", "MultiPolygon"):
            raise ValueError(f"{field}: {str(path)!r} holds a {geom.geom_type}; a release area is a polygon")
        v = values[k]
        if not (math.isfinite(v) and 0.0 < v <= 1e4):
            raise ValueError(f"{field}: release thickness of feature {k} must lie in (0, 1e4] m, got {v!r}")
        inside = shapely.contains_xy(geom, X, Y)
        depth = np.where(inside, np.maximum(depth, v), depth)
    return depth


def walls_from_vector(path, terrain: Terrain, field: str = "scene.walls") -> np.ndarray:
    """Wall cells from polygons (cells whose centre is inside) and lines (cells within half a cell diagonal of the
    line), e.g. dams and deflecting barriers."""
    _, shapely = _geo(field)
    geoms, _ = read_vector(path, field, terrain)
    X, Y = _centres(terrain)
    reach = 0.5 * math.hypot(terrain.dx, terrain.dy)
    walls = np.zeros(terrain.shape, dtype=bool)
    for geom in geoms:
        if geom.geom_type in ("Polygon", "MultiPolygon"):
            walls |= shapely.contains_xy(geom, X, Y)
        elif geom.geom_type in ("LineString", "MultiLineString", "LinearRing"):
            walls |= shapely.dwithin(geom, shapely.points(X, Y), reach)
        else:
            raise ValueError(f"{field}: {str(path)!r} holds a {geom.geom_type}; walls are polygons or lines")
    return walls


def thalweg_from_vector(path, terrain: Terrain | None = None, field: str = "scene.thalweg") -> Thalweg:
    """The path along which runout is measured: the first line of the file, from its first vertex (draw it
    downhill: the runout is the largest distance along it)."""
    geoms, _ = read_vector(path, field, terrain)
    line = geoms[0]
    if line.geom_type == "MultiLineString":
        line = max(line.geoms, key=lambda g: g.length)
    if line.geom_type not in ("LineString", "LinearRing"):
        raise ValueError(f"{field}: {str(path)!r} holds a {line.geom_type}; a thalweg is a line")
    xy = np.asarray(line.coords, dtype=float)[:, :2]
    if terrain is not None and terrain.frame == "map":
        z0, z1 = (_elevation_at(terrain, *p) for p in (xy[0], xy[-1]))
        if z0 < z1:     # drawn uphill: runout is measured downhill
            xy = xy[::-1]
    return Thalweg(xy)


def _elevation_at(terrain: Terrain, x: float, y: float) -> float:
    j, i = terrain.cell_index(x, y)
    return float(terrain.z[j, i])


def reference_footprint(path, terrain: Terrain, threshold: float, field: str = "score.reference") -> np.ndarray:
    """Cells where a reference map (e.g. an observed or a peer model's peak thickness, on the DEM's grid) exceeds
    ``threshold``; NODATA counts as not affected."""
    ref = Terrain.from_file(path)
    if ref.shape != terrain.shape or not (np.allclose(ref.x, terrain.x) and np.allclose(ref.y, terrain.y)):
        raise ValueError(f"{field}: {str(path)!r} is on another grid ({ref.shape[0]} x {ref.shape[1]} cells from "
                         f"({ref.x[0]:g}, {ref.y[0]:g})) than the DEM ({terrain.shape[0]} x {terrain.shape[1]} "
                         f"from ({terrain.x[0]:g}, {terrain.y[0]:g})); resample it")
    return (ref.z > threshold) & ref.valid_mask
