"""Built-in scenes that run in seconds: what ``runout scene NAME`` runs (besides the paper's experiments), and
what a study file may name as ``experiment = "collapse"``, ``"slope"`` or ``"stress"`` (:mod:`studies.stress`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from solver import Material, PorePressure, Scene, Terrain

from .experiments import SAND, sand_wedge
from .stress import StressScene


def collapse_scene(dx: float) -> Scene:
    """A 10 cm wide, 5 cm tall square column of dry sand released on a flat Formica-like bed (2-D)."""
    n = int(round(0.6 / dx))
    t = Terrain.from_dem(np.zeros((n, n)), dx=dx, x0=-0.3, y0=-0.3)
    X, Y = np.meshgrid(t.x, t.y)
    h0 = np.where((np.abs(X) < 0.05) & (np.abs(Y) < 0.05), 0.05, 0.0)
    return Scene(t, h0)


def slope_scene(dx: float) -> Scene:
    """Sand wedge behind a gate on a 31.4 deg plane that bends into a horizontal runout (1-D flume section)."""
    nx = int(round(1.6 / dx))
    t = Terrain.profile((31.4, 0.0), breaks=(1.0,), radii=(0.1,), nx=nx, dx=dx)
    return Scene(t, sand_wedge(t.x)[None, :])      # the flume's release (studies.experiments.sand_wedge)


@dataclass(frozen=True)
class QuickScene:
    """A scene source for the registry (:mod:`ensemble.scenes`): a builder at a cell size and its defaults."""

    description: str
    build: Callable[[float], Scene]
    dx: float                       # default cell size (m)
    t_end: float                    # s; runs stop earlier when the mass is at rest
    threshold: float                # thickness that counts as deposit (m)
    material: Material = SAND
    pore_pressure: PorePressure | None = None

    def scene(self, dx: float | None = None) -> Scene:
        return self.build(self.dx if dx is None else dx)


SCENES = {
    "collapse": QuickScene("granular collapse: 10 x 10 x 5 cm sand column on a flat bed", collapse_scene, 0.005,
                           10.0, 1e-3),
    "slope": QuickScene("sand wedge released on a 31.4 deg plane into a horizontal runout", slope_scene, 0.005, 5.0,
                        1e-3),
    "stress": StressScene(),
}


def register_scenes(register) -> None:
    """Entry point ``runout.scenes``: make these scenes available to ``runout scene`` and study files."""
    for name, source in SCENES.items():
        register(name, source)
