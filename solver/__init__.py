"""runout solver: the depth-averaged debris-flow equations of Iverson & Denlinger (2001) on a regular grid.

numpy arrays in and out, numba kernels inside; no dask, zarr or xarray here.

>>> import numpy as np
>>> from solver import Terrain, Scene, Material, simulate
>>> t = Terrain.plane(slope_deg=20.0, nx=50, dx=0.01)
>>> h0 = np.full((1, 50), 0.01)                       # a uniform layer on a slope gentler than phi_bed
>>> r = simulate(Scene(t, depth=h0), Material(phi_bed=29, phi_int=40), t_end=1.0)
>>> r.stop_reason, bool(np.array_equal(r.depth, h0))
('at_rest', True)
"""

from . import _vectorize  # noqa: F401  (before any kernel is compiled)
from . import _jit_cache  # noqa: F401  (clears stale cache entries before any kernel is loaded)
from ._provenance import source_digest
from .dilatancy import Dilatancy
from .health import InstabilityError
from .material import Material
from .pore_pressure import PorePressure
from .scene import Scene
from .simulation import Result, simulate
from .terrain import Terrain, write_ascii_grid

__version__ = "0.2.0"
__all__ = ["Dilatancy", "InstabilityError", "Material", "PorePressure", "Result", "Scene", "Terrain", "simulate",
           "write_ascii_grid", "source_digest", "__version__"]
