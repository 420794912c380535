"""Ensemble statistics and designs against independent truths."""

import numpy as np
import pytest
import xarray as xr

from ensemble.params import members, unit_sample
from ensemble.stats import exceedance_probability, quantile_map, runout_distribution, sobol_indices
from ensemble.study import Study


def _study(parameters, design):
    return Study.model_validate(dict(name="s", scene=dict(experiment="sand_flume_wide"), parameters=parameters,
                                     design=design))


def _dataset(h, status, coords=None, design="lhs"):
    n = h.shape[0]
    ds = xr.Dataset({"thickness": (("member", "y", "x"), h, {"units": "m"}),
                     "runout": ("member", h.reshape(n, -1).max(axis=1), {"units": "m"}),
                     "status": ("member", np.asarray(status, "i1"))},
                    coords={"member": np.arange(n), **(coords or {})})
    ds.attrs["design"] = design
    return ds


def test_exceedance_and_quantiles_count_successful_members_only():
    rng = np.random.default_rng(0)
    h = rng.uniform(0, 1, size=(50, 3, 4))
    status = np.ones(50, int)
    status[:5] = 2
    h[:5] = 10.0                       # failed members must not count
    ds = _dataset(h, status)
    p = exceedance_probability(ds, 0.5).values
    np.testing.assert_allclose(p, (h[5:] > 0.5).mean(axis=0))
    q = quantile_map(ds, 0.9).compute().values
    np.testing.assert_allclose(q, np.quantile(h[5:], 0.9, axis=0))
    d = runout_distribution(ds)
    assert d["n"] == 45 and d["median"] == pytest.approx(np.median(h[5:].reshape(45, -1).max(axis=1)))


def test_designs_sample_the_declared_distributions():
    s = _study({"phi_bed": {"dist": "normal", "mean": 28.0, "sd": 0.7},
                "d_snout": {"dist": "loguniform", "low": 1e-3, "high": 1e-1},
                "lambda0": {"dist": "truncnormal", "mean": 0.8, "sd": 0.2, "low": 0.6, "high": 0.95}},
               {"kind": "lhs", "n": 4000, "seed": 1})
    m = members(s)
    assert m["_n"] == 4000
    assert np.mean(m["phi_bed"]) == pytest.approx(28.0, abs=0.01) and np.std(m["phi_bed"]) == pytest.approx(0.7, rel=0.02)
    logd = np.log10(m["d_snout"])
    assert logd.min() >= -3 and logd.max() <= -1 and np.histogram(logd, bins=4)[0].std() < 30   # uniform in log
    assert m["lambda0"].min() >= 0.6 and m["lambda0"].max() <= 0.95
    # a Latin hypercube puts exactly one point in each of n equal-probability strata per coordinate
    u = unit_sample(s)
    for k in range(u.shape[1]):
        np.testing.assert_array_equal(np.sort(np.floor(u[:, k] * 4000)), np.arange(4000))
    grid = _study({"phi_bed": {"values": [26.0, 28.0]}, "lambda0": {"values": [0.7, 0.8, 0.9]}}, {"kind": "grid"})
    g = members(grid)
    assert g["_n"] == 6 and sorted(zip(g["phi_bed"], g["lambda0"])) == sorted(
        (a, b) for a in (26.0, 28.0) for b in (0.7, 0.8, 0.9))


def test_sobol_indices_of_a_linear_model():
    # y = 3 x1 + x2 with independent uniform inputs of unit width: S1 = ST = (9/10, 1/10) exactly
    s = _study({"phi_bed": {"dist": "uniform", "low": 0.0, "high": 1.0},
                "phi_int": {"dist": "uniform", "low": 1.0, "high": 2.0}},
               {"kind": "saltelli", "n": 1024, "seed": 3})
    m = members(s)
    y = 3 * m["phi_bed"] + m["phi_int"]
    n = m["_n"]
    ds = xr.Dataset({"runout": ("member", y), "status": ("member", np.ones(n, "i1"))},
                    coords={"member": np.arange(n), "phi_bed": ("member", m["phi_bed"]),
                            "phi_int": ("member", m["phi_int"])}, attrs={"design": "saltelli"})
    idx = sobol_indices(ds)
    assert idx["phi_bed"]["S1"] == pytest.approx(0.9, abs=0.05) and idx["phi_int"]["S1"] == pytest.approx(0.1, abs=0.05)
    assert idx["phi_bed"]["ST"] == pytest.approx(0.9, abs=0.05)
    with pytest.raises(ValueError, match="saltelli"):
        sobol_indices(ds.assign_attrs(design="lhs"))


def test_sobol_indices_from_a_reopened_store_follow_the_declared_order(tmp_path):
    """Declared as (phi_int, phi_bed), the sample's first column is phi_int; zarr lists the coordinates sorted
    (phi_bed first), and the indices must still come back for the right parameters."""
    import zarr

    from ensemble import store
    from solver import Scene, Terrain
    s = Study.model_validate(dict(name="s", scene=dict(experiment="sand_flume_wide"), outputs=dict(maps=[]),
                                  parameters={"phi_int": {"dist": "uniform", "low": 41.0, "high": 45.0},
                                              "phi_bed": {"dist": "uniform", "low": 20.0, "high": 30.0}},
                                  design=dict(kind="saltelli", n=1024, seed=3)))
    m = members(s)
    n = m["_n"]
    t = Terrain.plane(20.0, nx=4, ny=2, dx=0.1)
    out = tmp_path / "s.zarr"
    store.create(out, s, m, np.zeros(n, np.int64), Scene(t, np.zeros(t.shape)))
    g = zarr.open_group(str(out), mode="r+")
    g["runout"][:] = 3 * (m["phi_int"] - 41.0) / 4.0 + (m["phi_bed"] - 20.0) / 10.0   # S1 = (0.9, 0.1)
    g["status"][:] = np.ones(n, "i1")
    ds = xr.open_zarr(out)
    assert [c for c in ds.coords if c.startswith("phi")] == ["phi_bed", "phi_int"]     # sorted by zarr
    idx = sobol_indices(ds)
    assert idx["phi_int"]["S1"] == pytest.approx(0.9, abs=0.05) and idx["phi_bed"]["S1"] == pytest.approx(0.1, abs=0.05)
    # a dataset that does not record the order (a store of runout 0.1): read from the Saltelli sample itself
    legacy = ds.copy()
    del legacy.attrs["varied_parameters"]
    assert sobol_indices(legacy)["phi_int"]["S1"] == pytest.approx(0.9, abs=0.05)
    swapped = ds.assign_attrs(varied_parameters='["phi_bed", "phi_int"]')
    with pytest.raises(ValueError, match="varies them in the order"):
        sobol_indices(swapped)


def test_summary_names_the_categories_of_a_categorical_parameter():
    from ensemble.stats import summary
    from ensemble.task import parameter_attrs
    h = np.zeros((6, 2, 2))
    h[:, 0, 0] = [1.0, 2.0, 3.0, 10.0, 20.0, 30.0]
    codes = np.array([0.0, 0.0, 0.0, 2.0, 2.0, 2.0])
    ds = _dataset(h, [1, 1, 1, 1, 1, 2],
                  coords={"snout_criterion": ("member", codes, parameter_attrs("snout_criterion"))}, design="grid")
    line = next(ln for ln in summary(ds).splitlines() if "snout_criterion" in ln)
    # the failed member (runout 30) counts among the members but not in the median
    assert line.strip() == "parameter snout_criterion (categorical): gradient 3 (runout median 2), step 0, none 3 " \
                           "(runout median 15)"
