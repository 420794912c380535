"""Member inputs: what the solver is called with for one member of a study (scene, material, pore pressure,
numerics)."""

from __future__ import annotations

import math

import numpy as np

from solver import Scene, Terrain

from .study import Study


def build_member_inputs(study: Study, values: dict[str, float], scene: bool = True):
    """(scene, material, pore_pressure, numerics dict) of one member; raises ValueError on invalid values."""
    material = study.member_material(values)
    pp = study.member_pore_pressure(values)
    num = study.member_numerics(values)
    sc = member_scene(study, values) if scene else None
    return sc, material, pp, num


def member_scene(study: Study, values: dict[str, float]) -> Scene:
    """The scene of one member: the registered experiment's at the member's cell size, or the DEM with its
    release; depths times ``volume_scale``."""
    return _scene(study, study.member_numerics(values)["dx"], values.get("volume_scale", 1.0))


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
