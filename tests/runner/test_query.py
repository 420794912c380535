"""``ensemble.table`` (a store's members as pandas), point queries on its maps, and ``runout open``'s --csv,
--parquet and --at, against the store's arrays read directly."""

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import ensemble
from ensemble import store
from ensemble.cli import main
from ensemble.stats import one_line, point


@pytest.fixture(scope="module")
def ds(sand_store):
    return xr.open_zarr(sand_store)


def test_table_has_a_row_per_member_with_every_parameter_and_result(sand_store, ds):
    t = ensemble.table(ds)
    n = ds.sizes["member"]
    assert list(t.index) == list(range(n)) and t.index.name == "member"
    np.testing.assert_array_equal(t["hash"].values, ds.member_hash.values)
    assert list(t.status) == [("pending", "done", "failed", "invalid", "unstable")[s] for s in ds.status.values]
    assert t.status.dtype == "category" and t["steps"].dtype == np.int64 and t["runout"].dtype == np.float64
    # every per-member variable of the store is a column, with its values
    for v in ds.data_vars:
        if ds[v].dims == ("member",) and v not in ("status", "member_hash", "stop_rule"):
            np.testing.assert_array_equal(t[v].values, ds[v].values, err_msg=v)
    assert set(t.stop_rule[t.status == "done"]) <= {"t_end", "at_rest", "kinetic_energy", "deposited"}
    # varied parameters from the coordinates, the others from the scene and the study file
    np.testing.assert_array_equal(t.phi_bed.values, ds.phi_bed.values)
    assert (t.dx == 0.01).all() and (t.rho > 1000).all() and (t.order == 1).all() and (t.volume_scale == 1).all()
    # the reasons from the store's record, "" for the members that are done
    reasons = store.failures(sand_store)
    assert sorted(reasons) == [4, 5]
    assert list(t.status[[4, 5]]) == ["invalid", "invalid"]                # phi_bed 45 > phi_int
    assert list(t.reason[t.status == "invalid"]) == [reasons[4], reasons[5]]
    assert set(t.reason[t.status == "done"]) == {""}
    u = t.attrs["units"]
    assert u == ensemble.units(ds)
    assert (u["runout"], u["phi_bed"], u["deposit_area"], u["rho"], u["stop_time"]) == ("m", "degree", "m2",
                                                                                        "kg m-3", "s")


def test_table_answers_query_and_groupby_directly(ds):
    t = ensemble.table(ds)
    done = ds.status.values == 1
    cut = float(np.median(ds.runout.values[done]))
    q = t.query(f"status == 'done' and runout > {cut}")
    assert list(q.index) == list(np.flatnonzero(done & (ds.runout.values > cut)))
    g = t.groupby(pd.cut(t.phi_int, [38.0, 40.0, 42.0]), observed=True).runout.count()
    phi_int = ds.phi_int.values
    assert list(g) == [np.isfinite(ds.runout.values[phi_int < 40]).sum(),
                       np.isfinite(ds.runout.values[phi_int > 40]).sum()]


def test_table_of_a_path_and_of_something_else(sand_store, tmp_path):
    assert len(ensemble.table(sand_store)) == 6
    with pytest.raises(ValueError, match="not a runout results store"):
        ensemble.table(tmp_path)


def test_point_equals_the_maps_read_whole(ds):
    full = ds.compute()
    done = full.status.values == 1
    x, y = 1.021, -0.031
    j, i = np.abs(full.y.values - y).argmin(), np.abs(full.x.values - x).argmin()
    r = point(ds, x, y)
    assert (r["x"], r["y"], r["members"]) == (full.x.values[i], full.y.values[j], done.sum())
    assert set(r["maps"]) == {"thickness", "max_depth", "max_speed", "arrival_time"}
    for name, m in r["maps"].items():
        v = full[name].values[done, j, i].astype(float)
        th = m["threshold"]
        p = np.isfinite(v).mean() if th is None else np.mean(np.nan_to_num(v, nan=-np.inf) > th)
        assert m["p"] == pytest.approx(p), name
        f = v[np.isfinite(v)]
        np.testing.assert_allclose(list(m["quantiles"].values()), np.quantile(f, [0.05, 0.5, 0.95]), err_msg=name)
    assert r["maps"]["thickness"]["threshold"] == 0.001
    assert 0 < r["maps"]["thickness"]["p"] <= 1


@pytest.mark.parametrize("x, y, words", [(2.0, 0.0, "x = 2 lies outside the grid: its cells cover x 0.5 .. 1.4"),
                                         (1.0, -0.5, "y = -0.5 lies outside the grid: its cells cover y -0.1 .. 0.1")])
def test_a_point_off_the_grid_exits_2_naming_the_coordinate_and_range(sand_store, capsys, x, y, words):
    assert main(["open", str(sand_store), "--at", str(x), str(y)]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err


def test_open_at_prints_each_map(sand_store, ds, capsys):
    assert main(["open", str(sand_store), "--at", "1.0", "0.0"]) == 0
    out = capsys.readouterr().out
    r = point(ds, 1.0, 0.0)
    for name, m in r["maps"].items():
        line = next(s for s in out.splitlines() if s.strip().startswith(name + ":"))
        assert f"= {m['p']:.3f}" in line and f"50 % {m['quantiles'][0.5]:.4g}" in line


def test_open_csv_writes_the_table(sand_store, tmp_path, capsys):
    f = tmp_path / "members.csv"
    assert main(["open", str(sand_store), "--csv", str(f)]) == 0
    back = pd.read_csv(f, index_col="member", keep_default_na=False, na_values=[""])
    t = ensemble.table(sand_store)
    assert list(back.columns) == list(t.columns) and len(back) == 6
    np.testing.assert_allclose(back.runout.values, t.runout.values)
    assert list(back.status) == list(t.status.astype(str))
    assert "6 members" in capsys.readouterr().out


def test_open_parquet_without_pyarrow_exits_2_saying_what_to_install(sand_store, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)           # import pyarrow raises ImportError
    f = tmp_path / "members.parquet"
    assert main(["open", str(sand_store), "--parquet", str(f)]) == 2
    assert "pip install pyarrow" in capsys.readouterr().err and not f.exists()


@pytest.mark.parametrize("flag", ["--csv", "--parquet"])
def test_open_to_a_bad_path_exits_2(sand_store, tmp_path, capsys, flag):
    assert main(["open", str(sand_store), flag, str(tmp_path / "no" / "such" / "t.csv")]) == 2
    err = capsys.readouterr().err
    assert f"{flag} " in err and "does not exist" in err and "Traceback" not in err
    assert main(["open", str(sand_store), flag, str(tmp_path)]) == 2
    assert "must name a file" in capsys.readouterr().err
    assert main(["open", str(tmp_path / "none.zarr"), "--csv", str(tmp_path / "t.csv")]) == 2
    assert "not a runout results store" in capsys.readouterr().err


def test_open_reports_how_the_members_stopped(sand_store, ds, capsys):
    assert main(["open", str(sand_store)]) == 0
    out = capsys.readouterr().out
    t = ensemble.table(ds)
    done = t[t.status == "done"]
    formed, rested = int(done.deposition_time.notna().sum()), int(done.rest_time.notna().sum())
    assert f"deposit formed in {formed} of {len(done)} members; all motion ceased in {rested} of {len(done)}" in out
    counts = done.stop_rule.value_counts()
    line = next(s for s in out.splitlines() if s.startswith("  stopped by: "))
    assert sorted(line[len("  stopped by: "):].split(", ")) == sorted(f"{k} {v}" for k, v in counts.items() if v)
    for var in ("deposition_time", "moving_fraction"):
        if done[var].notna().any():
            assert f"  {var} [{ds[var].attrs['units']}]: median {done[var].median():.4g}" in out


def test_open_lists_failed_members_with_one_line_reasons(sand_store, capsys, tmp_path):
    assert main(["open", str(sand_store)]) == 0
    lines = [s for s in capsys.readouterr().out.splitlines() if "invalid member" in s]
    assert [s.split(":")[0].strip() for s in lines] == ["invalid member 4", "invalid member 5"]
    assert all("phi_bed must not exceed phi_int" in s for s in lines)
    # a long reason with a traceback (a member whose worker died) is listed on one short line
    copy = tmp_path / "copy.zarr"
    shutil.copytree(sand_store, copy)
    store.record_failure(copy, 5, "KilledWorker: the worker died\n  twice | Traceback (most recent call last): "
                         + "frame " * 100)
    assert main(["open", str(copy)]) == 0
    out = capsys.readouterr().out
    assert "  invalid member 5: KilledWorker: the worker died twice\n" in out and "Traceback" not in out
    long = "RuntimeError: boom\n  in the kernel | Traceback (most recent call last): " + "x" * 500
    assert one_line(long) == "RuntimeError: boom in the kernel"
    assert "\n" not in one_line("a\nb" * 200) and len(one_line("y" * 500)) == 160


def test_the_store_records_the_parameters_every_member_shares(sand_store):
    const = json.loads(store.root_attrs(sand_store)["constant_parameters"])
    assert "phi_bed" not in const and "phi_int" not in const
    assert const["dx"] == 0.01 and const["cfl"] == 0.8 and const["lambda0"] == 0.0


def test_open_into_a_closed_pipe_ends_quietly(sand_store):
    """``runout open STORE | head`` printed a BrokenPipeError traceback once head had what it wanted.  Here the pipe's
    reading end is closed before the command starts, so its first write fails every time."""
    import os
    import subprocess
    root = Path(__file__).resolve().parents[2]
    r, w = os.pipe()
    os.close(r)
    env = dict(os.environ, PYTHONPATH=str(root) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    try:
        p = subprocess.run([sys.executable, "-m", "ensemble.cli", "open", str(sand_store)], stdout=w,
                           stderr=subprocess.PIPE, text=True, env=env, timeout=120)
    finally:
        os.close(w)
    assert p.returncode == 0 and "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr, p.stderr
