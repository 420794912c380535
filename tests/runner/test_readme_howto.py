"""Every line of the README's "How do I ..." section runs on a store of the sand study and gives the answer it
claims (checked against the store's arrays read directly)."""

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from ensemble.stats import exceedance_probability

README = Path(__file__).resolve().parents[2] / "README.md"


def howto_blocks(text: str) -> list[str]:
    """The python code blocks of the section, in order: the set-up first, then one block per answer."""
    m = re.search(r"^## How do I \.\.\.\n(.*?)(?=^## )", text, re.S | re.M)
    assert m, "README.md has no '## How do I ...' section"
    return re.findall(r"```python\n(.*?)```", m.group(1), re.S)


def _done(ds):
    return ds.status.values == 1


def _furthest(r, ds):
    assert isinstance(r, pd.DataFrame) and len(r) == 3
    runout = ds.runout.values[_done(ds)]
    np.testing.assert_array_equal(r.runout.values, np.sort(runout)[::-1][:3])
    assert {"phi_bed", "phi_int"} <= set(r.columns)


def _by_bins(r, ds):
    assert isinstance(r, pd.DataFrame) and r.index.name == "phi_int" and r.columns.name == "phi_bed"
    assert r.notna().to_numpy().sum() >= 1 and np.nanmax(r.to_numpy()) <= np.nanmax(ds.runout.values)


def _cell_count(r, ds):
    assert isinstance(r, int)
    h = ds.thickness.values[:, np.abs(ds.y.values - 0.0).argmin(), np.abs(ds.x.values - 1.0).argmin()]
    assert r == int(np.sum(h[_done(ds)] > 0.005)) and r > 0


def _failed(r, ds):
    assert isinstance(r, pd.DataFrame)
    assert list(r.index) == list(np.flatnonzero(ds.status.values != 1)) and len(r) == 2
    assert set(r.status) == {"invalid"}
    assert all("phi_bed must not exceed phi_int" in s for s in r.reason)


def _exceedance(r, ds):
    assert isinstance(r, xr.DataArray) and r.dims == ("y", "x")
    np.testing.assert_allclose(r.values, exceedance_probability(ds, 0.005).values)
    assert 0 < r.values.max() <= 1


def _runout_quantiles(r, ds):
    assert isinstance(r, pd.Series) and len(r) == 3
    np.testing.assert_allclose(r.values, np.quantile(ds.runout.values[_done(ds)], [0.05, 0.5, 0.95]))


def _cell_quantiles(r, ds):
    assert isinstance(r, xr.DataArray) and r.dims == ("quantile",)
    h = ds.thickness.values[:, np.abs(ds.y.values).argmin(), np.abs(ds.x.values - 1.0).argmin()]
    np.testing.assert_allclose(r.values, np.quantile(h[_done(ds)], [0.05, 0.5, 0.95]), rtol=1e-6)


CHECKS = [_furthest, _by_bins, _cell_count, _failed, _exceedance, _runout_quantiles, _cell_quantiles]


def test_every_howto_line_runs_and_answers(sand_store, monkeypatch):
    blocks = howto_blocks(README.read_text())
    setup, answers = blocks[0], blocks[1:]
    assert len(answers) == len(CHECKS), f"the section has {len(answers)} answers, this test checks {len(CHECKS)}"
    monkeypatch.chdir(sand_store.parent)             # the README opens "sand.zarr"
    env = {}
    exec(setup, env)
    ds = xr.open_zarr(sand_store).compute()
    for line, check in zip(answers, CHECKS):
        assert line.count("\n") == 1, f"not one line: {line!r}"
        check(eval(line, env), ds)


def test_the_section_parser():
    text = "## How do I ...\n```python\nx = 1\n```\ntext\n```python\nx + 1\n```\n## Next\n```python\ny\n```\n"
    assert howto_blocks(text) == ["x = 1\n", "x + 1\n"]
    with pytest.raises(AssertionError):
        howto_blocks("## How to\n")
