"""Ensembles of runout simulations: parameter spaces, dask scheduling, zarr storage, statistics, command line."""
