"""Ensembles of runout simulations: parameter spaces, dask scheduling, zarr storage, statistics, command line.

``ensemble.table(ds)`` is a store's members as a pandas DataFrame (units: ``ensemble.units(ds)``) and
``ensemble.point(ds, x, y)`` the statistics of one cell of its maps (:mod:`ensemble.query`)."""

from .query import point, table, units

__all__ = ["point", "table", "units"]
