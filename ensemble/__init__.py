"""Ensembles of runout simulations: parameter spaces, dask scheduling, zarr storage, statistics, command line.

``ensemble.table(ds)`` is a store's members as a pandas DataFrame (units: ``ensemble.units(ds)``) and
``ensemble.point(ds, x, y)`` the statistics of one cell of its maps (:mod:`ensemble.stats`; imported when first
used, so that ``import ensemble`` and the command line stay light)."""

__all__ = ["point", "table", "units"]


def __getattr__(name):
    if name in __all__:
        from . import stats
        return getattr(stats, name)
    raise AttributeError(f"module 'ensemble' has no attribute {name!r}")
