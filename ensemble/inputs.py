"""Member inputs: what the solver is called with for one member of a study (scene, material, pore pressure,
numerics), and the small version of it that compiles the kernels a study needs before any worker starts."""

from __future__ import annotations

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
    sc = _scene(study, study.member_numerics(values)["dx"], values.get("volume_scale", 1.0))
    if not sc.volume > 0.0:
        what = ("scene.release_ellipse " + str(study.scene.release_ellipse) if study.scene.release_ellipse
                else f"scene.release {study.scene.release}" if study.scene.release else "the scene")
        raise ValueError(f"{what} puts no material on the grid (x {sc.terrain.x[0]:g} .. {sc.terrain.x[-1]:g}, "
                         f"y {sc.terrain.y[0]:g} .. {sc.terrain.y[-1]:g} m): nothing would move")
    return sc


def _release(study: Study, terrain: Terrain) -> np.ndarray:
    if study.scene.release is not None:
        depth = Terrain.from_file(study.scene.release, dx=study.scene.dem_dx).z
        if depth.shape != terrain.shape:
            raise ValueError(f"release raster shape {depth.shape} differs from the DEM's {terrain.shape}")
        return np.clip(depth, 0.0, None)
    e = study.scene.release_ellipse
    X, Y = np.meshgrid(terrain.x, terrain.y)
    r2 = ((X - e["x"]) / e["rx"]) ** 2 + ((Y - e["y"]) / e["ry"]) ** 2
    return e["depth"] * np.clip(1.0 - r2, 0.0, None)


def _scene(study: Study, dx, volume_scale) -> Scene:
    src = study.scene_source()
    if src is not None:
        sc = src.scene(dx)
    else:
        terrain = Terrain.from_file(study.scene.dem, dx=study.scene.dem_dx)
        if dx is not None and not math.isclose(dx, terrain.dx):
            raise ValueError(f"numerics.dx = {dx} differs from the DEM's cell size {terrain.dx}; resample the DEM")
        sc = Scene(terrain, _release(study, terrain), boundary=study.scene.boundary)
    return _scaled(sc, volume_scale)


def _scaled(sc: Scene, volume_scale: float) -> Scene:
    if volume_scale == 1.0:
        return sc
    return Scene(sc.terrain, sc.depth * volume_scale, walls=sc.walls, boundary=sc.edges)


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
                coarse = _scaled(src.scene(t.dx * k), values.get("volume_scale", 1.0))
            else:
                z, h = t.z[::k, ::k], scene.depth[::k, ::k]
                if min(z.shape) == 1 and min(t.shape) > 1:
                    raise ValueError("a coarse copy of a 2-D grid must stay 2-D")
                ct = Terrain.from_dem(z, dx=t.dx * k, dy=t.dy * k, x0=float(t.x[0]) - 0.5 * t.dx,
                                      y0=float(t.y[0]) - 0.5 * t.dy)
                walls = scene.walls[::k, ::k] if scene.walls is not None else None
                coarse = Scene(ct, h, walls=walls, boundary=scene.edges)
            if coarse.volume <= 0.0 or (min(coarse.terrain.shape) == 1) != (min(t.shape) == 1):
                coarse = None
        except ValueError:
            coarse = None
        k = k // 2 if coarse is None else k
    return (coarse if coarse is not None else scene), material, pp, num
