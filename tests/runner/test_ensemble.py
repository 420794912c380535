"""The ensemble runner on real dask clusters, its zarr store, resume after a real kill, and bad study files."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from ensemble import store
from ensemble.runner import run_study
from ensemble.study import load_study
from ensemble.inputs import build_member_inputs
from solver import simulate

ROOT = Path(__file__).resolve().parents[2]
IGNORE = {"wall_time"}          # the only member variable that depends on the machine's load


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_local_cluster_store_matches_direct_simulation(mini_study, tmp_path):
    study = load_study(mini_study())
    out = tmp_path / "r.zarr"
    rep = run_study(study, out, workers=2, progress=False)
    assert rep.done == 6 and rep.failed == 0 and sorted(rep.computed) == list(range(6))
    ds = xr.open_zarr(out)
    sizes = dict(ds.sizes)
    assert sizes.pop("thalweg_vertex") >= 2          # a DEM scene: the path its runout is measured along
    assert sizes == {"member": 6, "y": 24, "x": 40, "gauge": 1, "gauge_time": 11}
    assert ds["thickness"].dims == ("member", "y", "x") and ds["thickness"].dtype == np.float32
    assert ds["phi_bed"].dims == ("member",) and ds["phi_bed"].attrs["units"] == "degree"
    for v in ("runout", "thickness", "max_depth", "deposit_area", "stop_time", "gauge_depth"):
        assert ds[v].attrs["units"] and ds[v].attrs["long_name"]
    assert ds.attrs["source"].startswith("runout") and "mini" in ds.attrs["study_file"]
    assert np.all(ds["status"].values == 1)
    # every stored member equals a direct simulate call with the same parameters
    for i in range(6):
        values = {"phi_bed": float(ds.phi_bed[i]), "volume_scale": float(ds.volume_scale[i])}
        scene, mat, pp, num = build_member_inputs(study, values)
        r = simulate(scene, mat, num["t_end"], order=num["order"], cfl=num["cfl"], pore_pressure=pp,
                     gauges=study.outputs.gauges)
        np.testing.assert_array_equal(ds["thickness"].values[i], r.depth.astype(np.float32))
        np.testing.assert_array_equal(ds["max_depth"].values[i], r.max_depth.astype(np.float32))
        assert ds["stop_time"].values[i] == r.time and ds["steps"].values[i] == r.steps
        from solver.hydrograph import run_summary
        assert ds["gauge_surges"].values[i, 0] == run_summary(r.gauge_times, r.gauge_depth[:, 0],
                                                              r.gauge_lambda[:, 0]).surges
        lam = ds["gauge_lambda"].values[i]          # NaN after the run ended, λ0 = 0 before: dry sand
        assert np.isfinite(lam).any() and np.all(lam[np.isfinite(lam)] == 0.0) and np.isnan(ds["snout_share"][i])
    # a second run finds everything stored and computes nothing
    again = run_study(study, out, workers=1, progress=False)
    assert again.computed == [] and again.skipped == 6


def test_failed_member_is_data_and_the_others_go_on(mini_study, tmp_path):
    # phi_bed above phi_int = 40 is an invalid pair: that member is stored as invalid (3) with its reason, the rest
    # run
    p = mini_study(params='phi_bed = { values = [25.0, 45.0] }', design='kind = "grid"')
    out = tmp_path / "f.zarr"
    rep = run_study(load_study(p), out, workers=1, progress=False)
    ds = xr.open_zarr(out)
    assert list(ds["status"].values) == [1, 3] and rep.failed == 1 and rep.counts["invalid"] == 1
    assert np.isfinite(ds["runout"].values[0]) and np.isnan(ds["runout"].values[1])
    reason = store.failures(out)[1]
    assert "phi_bed must not exceed phi_int" in reason


def _done(out):
    return {e["member"] for e in store.runs(out) if "member" in e and e["status"] == 1}


def test_kill_and_resume_equals_uninterrupted(mini_study, tmp_path):
    p = mini_study(design='kind = "lhs"\nn = 12\nseed = 5')
    ref = tmp_path / "ref.zarr"
    cmd = [sys.executable, "-m", "ensemble.cli", "run", str(p), "--workers", "1"]
    subprocess.run(cmd + ["--out", str(ref)], check=True, env=_env(), cwd=tmp_path, capture_output=True)
    out = tmp_path / "killed.zarr"
    proc = subprocess.Popen(cmd + ["--out", str(out)], env=_env(), cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(_done(out) if out.exists() else ()) < 3:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)           # the driver and its local workers, no clean-up
    proc.wait()
    first = _done(out)
    assert 3 <= len(first) < 12, "the kill must land part-way"
    status = xr.open_zarr(out)["status"].values
    assert set(np.flatnonzero(status == 1)) == first
    subprocess.run(cmd + ["--out", str(out)], check=True, env=_env(), cwd=tmp_path, capture_output=True)
    runs = [e for e in store.runs(out) if "member" in e]
    killed_run = runs[0]["run"]
    assert {e["member"] for e in runs if e["run"] == killed_run} == first
    resumed = {e["member"] for e in runs if e["run"] != killed_run}
    assert resumed.isdisjoint(first), "a member stored before the kill was computed again"
    assert resumed | first == set(range(12))
    a, b = xr.open_zarr(out), xr.open_zarr(ref)
    for v in a.data_vars:
        if v not in IGNORE:
            np.testing.assert_array_equal(a[v].values, b[v].values, err_msg=v)
    for c in ("phi_bed", "volume_scale", "member_hash"):
        np.testing.assert_array_equal(a[c].values, b[c].values)


def _free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_separately_started_scheduler_and_workers(mini_study, tmp_path):
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    sched = subprocess.Popen(["dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--dashboard-address", ":0"], env=_env(), cwd=tmp_path,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers = subprocess.Popen(["dask", "worker", addr, "--nworkers", "2", "--nthreads", "1",
                                "--local-directory", str(tmp_path / "dw")], env=_env(), cwd=tmp_path,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        from distributed import Client
        with Client(addr, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        rep = run_study(load_study(mini_study()), tmp_path / "s.zarr", scheduler=addr, progress=False)
        assert rep.done == 6 and rep.workers == 2
        assert np.all(xr.open_zarr(tmp_path / "s.zarr")["status"].values == 1)
    finally:
        workers.terminate()
        sched.terminate()
        workers.wait(30)
        sched.wait(30)


@pytest.mark.parametrize("edit, words", [
    (("n = 6", "n = 0"), ["design.n", "greater than or equal to 1"]),
    (("low = 20.0", "low = -5.0"), ["parameters.phi_bed", "-5.0", "[0, 89]"]),
    (("[numerics]", "[numerics]\ncfl = 1.5"), ["numerics.cfl", "1.5"]),
    (("phi_bed =", "friction ="), ["unknown parameter 'friction'"]),
    (("phi_int = 40.0", "phi_int = 20.0"), ["phi_bed must not exceed phi_int"]),
])
def test_bad_study_files_fail_before_running_with_exit_2(mini_study, tmp_path, edit, words):
    p = mini_study()
    p.write_text(p.read_text().replace(*edit))
    out = tmp_path / "never.zarr"
    r = subprocess.run([sys.executable, "-m", "ensemble.cli", "run", str(p), "--out", str(out)], env=_env(),
                       cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    for w in words:
        assert w in r.stderr, r.stderr
    assert not out.exists()


def test_a_store_of_another_study_is_left_untouched(mini_study, tmp_path):
    out = tmp_path / "r.zarr"
    run_study(load_study(mini_study()), out, workers=1, progress=False)
    before = xr.open_zarr(out)["thickness"].values.copy()
    other = mini_study(design='kind = "lhs"\nn = 4\nseed = 9')
    r = subprocess.run([sys.executable, "-m", "ensemble.cli", "run", str(other), "--out", str(out)], env=_env(),
                       cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 2 and "different study" in r.stderr
    np.testing.assert_array_equal(xr.open_zarr(out)["thickness"].values, before)


def test_a_worker_that_dies_is_recorded_and_the_run_goes_on(mini_study, tmp_path, monkeypatch):
    """A member that kills its worker process every time (as an out-of-memory kill would) ends as failed with the
    reason, after the runner's retries; every other member, including any that shared the dying worker, is
    computed and stored."""
    import dask
    import distributed  # noqa: F401  (loads the distributed config section)
    from ensemble import runner

    real = runner.run_members

    def deadly(study, batch, threads=1):
        if batch[0][0] == 2:
            os.kill(os.getpid(), signal.SIGKILL)
        return real(study, batch, threads)

    monkeypatch.setattr(runner, "run_members", deadly)
    out = tmp_path / "k.zarr"
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        rep = run_study(load_study(mini_study()), out, workers=2, progress=False)
    status = xr.open_zarr(out)["status"].values
    reasons = store.failures(out)
    assert status[2] == 2 and "KilledWorker" in reasons[2] and "3 times" in reasons[2]
    assert np.flatnonzero(status != 1).tolist() == [2] and rep.failed == 1 and rep.done == 5
    # failed members are kept until asked for again; with the cause gone they complete
    monkeypatch.setattr(runner, "run_members", real)
    again = run_study(load_study(mini_study()), out, workers=2, progress=False)
    assert again.computed == []
    retry = run_study(load_study(mini_study()), out, workers=2, progress=False, retry_failed=True)
    assert retry.computed == [2]
    assert np.all(xr.open_zarr(out)["status"].values == 1)


def test_saltelli_design_end_to_end(mini_study, tmp_path):
    """A Saltelli design runs N (d + 2) members and yields Sobol indices of the stored runouts; the volume scale
    moves the runout more than the friction angle does over these ranges."""
    from ensemble.stats import sobol_indices, summary
    p = mini_study(params='phi_bed = { dist = "uniform", low = 24.0, high = 26.0 }\n'
                          'volume_scale = { dist = "uniform", low = 0.3, high = 1.0 }',
                   design='kind = "saltelli"\nn = 4\nseed = 1')
    rep = run_study(load_study(p), tmp_path / "s.zarr", workers=2, progress=False)
    assert rep.done == 4 * (2 + 2)
    ds = xr.open_zarr(tmp_path / "s.zarr")
    idx = sobol_indices(ds)
    assert set(idx) == {"phi_bed", "volume_scale"}
    assert all(np.isfinite(v["ST"]) for v in idx.values())
    # the runouts are quantised to the 2.5 cm cells and N is 4, so the estimates are coarse: only their order holds
    assert idx["volume_scale"]["ST"] > 2 * idx["phi_bed"]["ST"]
    assert "Sobol indices of runout" in summary(ds)
