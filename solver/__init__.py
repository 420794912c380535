"""runout solver: the depth-averaged debris-flow equations of Iverson & Denlinger (2001) on a regular grid.

numpy arrays in and out, numba kernels inside; no dask, zarr or xarray here.

>>> import numpy as np
>>> from solver import Terrain, Scene, Material, simulate
>>> t = Terrain.plane(slope_deg=20.0, nx=50, dx=0.01)
>>> r = simulate(Scene(t, depth=np.where(t.x < 0.1, 0.01, 0.0)[None, :]), Material(phi_bed=29, phi_int=40), 1.0)
>>> r.stop_reason, float(r.depth.max()) == 0.01      # flatter than phi_bed and gentle enough: stays put
('at_rest', True)
"""

from .material import Material
from .scene import Scene
from .simulation import Result, simulate
from .terrain import Terrain, write_ascii_grid

__version__ = "0.1.0"
__all__ = ["Material", "Result", "Scene", "Terrain", "simulate", "write_ascii_grid", "__version__"]
