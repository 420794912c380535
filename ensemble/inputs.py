"""Member inputs: what the solver is called with for one member of a study (scene, material, pore pressure,
numerics), and the small version of it that compiles the kernels a study needs before any worker starts."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from solver import Scene, Terrain

from .study import Study

WARM_UP_CELLS = 4096       # about this many cells at most in the warm-up scene


def build_member_inputs(study: Study, values: dict[str, float], scene: bool = True):
    """(scene, material, pore_pressure, numerics dict) of one member; raises ValueError on invalid values."""
    material = study.member_material(values)
    pp = study.member_pore_pressure(values)
    num = study.member_numerics(values)
    sc = member_scene(study, values) if scene else None
    return sc, material, pp, num


def member_scene(study: Study, values: dict[str, float]) -> Scene:
    """The scene of one member: the registered experiment's at the member's cell size, or the DEM with its
    release; depths times ``volume_scale``.  Raises ValueError where the release puts no material on the grid
    (an ellipse off the DEM, a raster with no positive depth): every member would be 'done' with nothing moved."""
    sc = _scene(study, study.member_numerics(values)["dx"], values.get("volume_scale", 1.0),
                study.member_scene_values(values))
    if not sc.volume > 0.0:
        what = ("scene.release_ellipse " + str(study.scene.release_ellipse) if study.scene.release_ellipse
                else f"scene.release {study.scene.release}" if study.scene.release else "the scene")
        raise ValueError(f"{what} puts no material on the grid (x {sc.terrain.x[0]:g} .. {sc.terrain.x[-1]:g}, "
                         f"y {sc.terrain.y[0]:g} .. {sc.terrain.y[-1]:g} m): nothing would move")
    return sc


def _release(study: Study, terrain: Terrain) -> np.ndarray:
    spec = study.scene
    if spec.release is not None:
        try:
            raster = Terrain.from_file(spec.release, dx=spec.dem_dx)
        except ValueError as exc:
            raise ValueError(f"scene.release: {exc}") from None
        if raster.shape != terrain.shape:
            raise ValueError(f"scene.release: raster shape {raster.shape} differs from the DEM's {terrain.shape}")
        return np.where(raster.valid_mask, np.clip(raster.z, 0.0, None), 0.0)    # NODATA: nothing released
    if spec.release_polygons is not None:
        from .gis import release_from_polygons
        return release_from_polygons(spec.release_polygons, terrain, spec.release_thickness,
                                     spec.release_attribute)
    e = spec.release_ellipse
    X, Y = np.meshgrid(terrain.x, terrain.y)
    r2 = ((X - e["x"]) / e["rx"]) ** 2 + ((Y - e["y"]) / e["ry"]) ** 2
    return e["depth"] * np.clip(1.0 - r2, 0.0, None)


def _scene(study: Study, dx, volume_scale, built_with: dict) -> Scene:
    src = study.scene_source()
    if src is not None:
        sc = src.scene(dx, **built_with)
    else:
        spec = study.scene
        try:
            terrain = Terrain.from_file(spec.dem, dx=spec.dem_dx)
        except ValueError as exc:
            raise ValueError(f"scene.dem: {exc}") from None
        if spec.crs is not None:
            from .gis import declared_crs
            terrain = dataclasses.replace(terrain, crs=declared_crs(spec.crs, terrain.crs))
        if dx is not None and not math.isclose(dx, terrain.dx):
            raise ValueError(f"numerics.dx = {dx} differs from the DEM's cell size {terrain.dx}; resample the DEM")
        walls = None
        if spec.walls is not None:
            from .gis import walls_from_vector
            walls = walls_from_vector(spec.walls, terrain)
        depth = _release(study, terrain)
        if walls is not None:
            depth = np.where(walls, 0.0, depth)     # a dam drawn across the release holds back what is above it
        sc = Scene(terrain, depth, walls=walls, boundary=spec.boundary, outside=spec.outside)
    return _scaled(sc, volume_scale)


def member_path(study: Study, scene: Scene):
    """The path a DEM member's runout is measured along: scene.thalweg, or the steepest descent from the top of
    the release, cut where it stops descending (:func:`solver.thalweg.descent_path`); None on bed-fitted terrain
    (the x axis)."""
    t = scene.terrain
    if t.frame != "map":
        return None
    released = scene.depth > 0.0
    j, i = np.unravel_index(np.argmax(np.where(released, t.z, -np.inf)), t.shape)
    # every member of a study has the same path: read or walked once per process (the runner's checks, the store's
    # template and each member on a worker asked for it anew)
    key = (study.scene.dem, study.scene.thalweg, study.scene.walls, t.shape, float(t.x[0]), float(t.y[0]), t.crs,
           float(t.z.sum()), int(np.count_nonzero(scene.walls)), int(j), int(i))
    if key not in _PATHS:
        _PATHS.clear()
        _PATHS[key] = _path(study, scene, t, j, i)
    return _PATHS[key]


_PATHS: dict = {}


def _path(study: Study, scene: Scene, t: Terrain, j: int, i: int):
    if study.scene.thalweg is not None:
        from .gis import thalweg_from_vector
        return thalweg_from_vector(study.scene.thalweg, t)
    from solver.thalweg import descent_path
    try:
        return descent_path(t.z, t.x, t.y, (t.x[i], t.y[j]), valid=t.valid_mask & ~scene.walls)
    except ValueError as exc:
        raise ValueError(f"scene.thalweg: none given, and the steepest descent from the top of the release "
                         f"fails ({exc}); draw one") from None


def _scaled(sc: Scene, volume_scale: float) -> Scene:
    if volume_scale == 1.0:
        return sc
    return Scene(sc.terrain, sc.depth * volume_scale, walls=sc.walls, boundary=sc.edges, outside=sc.outside)


def warm_up_inputs(study: Study, values: dict[str, float]):
    """Inputs of a run that takes the code paths of the member with ``values`` (the same kind of terrain, walls,
    edges, material, pore-pressure model and outputs) on a coarse copy of its scene, of about
    :data:`WARM_UP_CELLS` cells at most: running it compiles (or loads from numba's cache) the kernels the
    members use, in a fraction of a member's time.

    Returns ``(scene, material, pore_pressure, numerics dict)``; the scene is the member's own where no coarse
    copy keeps some released mass.
    """
    scene, material, pp, num = build_member_inputs(study, values)
    t = scene.terrain
    k = max(1, math.ceil(math.sqrt(t.shape[0] * t.shape[1] / WARM_UP_CELLS)))
    coarse = None
    src = study.scene_source()
    while k > 1 and coarse is None:
        try:
            if src is not None:
                coarse = _scaled(src.scene(t.dx * k, **study.member_scene_values(values)),
                                 values.get("volume_scale", 1.0))
            else:
                z = np.where(t.valid_mask, t.z, np.nan)[::k, ::k]
                h = scene.depth[::k, ::k]
                if min(z.shape) == 1 and min(t.shape) > 1:
                    raise ValueError("a coarse copy of a 2-D grid must stay 2-D")
                ct = Terrain.from_dem(z, dx=t.dx * k, dy=t.dy * k, x0=float(t.x[0]) - 0.5 * t.dx,
                                      y0=float(t.y[0]) - 0.5 * t.dy, nodata=True)
                walls = scene.walls[::k, ::k] if scene.walls is not None else None
                coarse = Scene(ct, h, walls=walls, boundary=scene.edges, outside=scene.outside)
            if coarse.volume <= 0.0 or (min(coarse.terrain.shape) == 1) != (min(t.shape) == 1):
                coarse = None
        except ValueError:
            coarse = None
        k = k // 2 if coarse is None else k
    return (coarse if coarse is not None else scene), material, pp, num
