"""The stress scene: rough random terrain built from a member's own parameters, for the stability stress study
(``studies/stress.toml``, ``runout run studies/stress.toml --out stress.zarr``; ``docs/reliability.md``).

A 48 x 24 cell DEM of cell size ``dx`` (so a member's cost does not grow with its cell size: 4.8 m to 4.8 km
long) falls along +x at ``slope`` degrees.  On it, with ``relief`` the RMS height in cells (0: a bare plane):

* fractal relief: a Gaussian field with a k^-2 amplitude spectrum (fractional Brownian surface, Hurst 1), scaled
  to RMS ``relief * dx``;
* a cliff across the slope, a step down of ``3 relief dx`` (a fault scarp; on a gentle slope a wall of near-vertical
  faces);
* pits: five cells sunk by ``4 relief dx``;
* a flat plateau: a rectangle levelled to its mean height (flat whatever the slope);
* NODATA holes: two 2 x 2 patches of missing data (outflow cells).

The release is a paraboloid cap of ``release_depth`` (m, normal to the bed) centred a quarter of the way down the
scene and across its middle, with semi-axes of an eighth of the length and a quarter of the width.  Every edge is
open.  ``terrain_seed`` (its whole part) draws the relief.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from solver import Material, Scene, Terrain

NX, NY = 48, 24


def stress_terrain(dx: float, slope: float, relief: float, seed: int) -> Terrain:
    """The DEM of the module docstring (NaN on its NODATA holes)."""
    rng = np.random.default_rng(int(seed))
    x = (np.arange(NX) + 0.5) * dx
    z = np.broadcast_to(-math.tan(math.radians(slope)) * x, (NY, NX)).copy()
    if relief > 0.0:
        ky = np.fft.fftfreq(NY)[:, None]
        kx = np.fft.fftfreq(NX)[None, :]
        k = np.hypot(kx, ky)
        amp = np.where(k > 0, 1.0 / np.where(k > 0, k, 1.0) ** 2, 0.0)
        noise = np.fft.ifft2(amp * np.exp(2j * np.pi * rng.random((NY, NX)))).real
        z += relief * dx * noise / max(noise.std(), 1e-300)
        cliff = int(rng.integers(NX // 3, 2 * NX // 3))
        z[:, cliff:] -= 3.0 * relief * dx
        for _ in range(5):
            z[rng.integers(0, NY), rng.integers(0, NX)] -= 4.0 * relief * dx
        j0, i0 = int(rng.integers(0, NY - 6)), int(rng.integers(NX // 2, NX - 8))
        z[j0:j0 + 6, i0:i0 + 8] = z[j0:j0 + 6, i0:i0 + 8].mean()
        for _ in range(2):
            j, i = int(rng.integers(0, NY - 2)), int(rng.integers(NX // 2, NX - 2))
            z[j:j + 2, i:i + 2] = np.nan
    return Terrain.from_dem(z, dx=dx, nodata=True)


def stress_scene(dx: float, slope: float = 30.0, release_depth: float = 1.0, relief: float = 1.0,
                 terrain_seed: float = 0.0) -> Scene:
    t = stress_terrain(dx, slope, relief, int(terrain_seed))
    X, Y = np.meshgrid(t.x, t.y)
    r2 = ((X - 0.25 * NX * dx) / (NX * dx / 8)) ** 2 + ((Y - 0.5 * NY * dx) / (NY * dx / 4)) ** 2
    depth = np.where(t.valid_mask, release_depth * np.clip(1.0 - r2, 0.0, None), 0.0)
    return Scene(t, depth, boundary="open")


@dataclass(frozen=True)
class StressScene:
    """The registry's source of the stress scene (:mod:`ensemble.scenes`)."""

    description: str = "stress scene: a 48 x 24 cell rough random DEM built from slope, release_depth, relief, " \
                       "terrain_seed and dx"
    scene_parameters: tuple = ("slope", "release_depth", "relief", "terrain_seed")
    dx: float = 1.0
    t_end: float = 20.0
    threshold: float = 1e-3
    material: Material = Material(phi_bed=30.0, phi_int=35.0)
    pore_pressure: object = None

    def scene(self, dx: float | None = None, **built_with) -> Scene:
        return stress_scene(self.dx if dx is None else dx, **built_with)
