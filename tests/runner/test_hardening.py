"""Faults of the runner that once lost work or did it twice: a kill while the store is created, two runners on
one store, --fresh on a store in use, and a run whose members failed exiting as if all was well."""

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from ensemble import store
from ensemble.runner import run_study
from ensemble.study import load_study

ROOT = Path(__file__).resolve().parents[2]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "ensemble.cli", *map(str, args)], env=_env(), cwd=cwd,
                          capture_output=True, text=True)


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_kill_while_the_store_is_created_leaves_no_store_and_the_next_run_completes(mini_study, tmp_path):
    """The template is written under a hidden name and renamed: a kill -9 in the middle of writing it (here,
    after the arrays' metadata and before the consolidated metadata) leaves nothing at --out."""
    p = mini_study()
    out = tmp_path / "r.zarr"
    killer = textwrap.dedent(f"""
        import os, signal, zarr
        real = zarr.consolidate_metadata
        def die(*a, **k):
            os.kill(os.getpid(), signal.SIGKILL)
        zarr.consolidate_metadata = die
        import xarray.backends.zarr as xz
        if hasattr(xz, "zarr"):
            xz.zarr.consolidate_metadata = die
        from ensemble.cli import main
        main(["run", {str(p)!r}, "--out", {str(out)!r}, "--workers", "1"])
    """)
    r = subprocess.run([sys.executable, "-c", killer], env=_env(), cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == -signal.SIGKILL, r.stderr
    partial = list(tmp_path.glob(".r.zarr.partial-*"))
    assert not out.exists() and len(partial) == 1 and (partial[0] / "zarr.json").exists()
    rep = run_study(load_study(p), out, workers=1, progress=False)
    assert rep.done == 6 and np.all(xr.open_zarr(out)["status"].values == 1)
    assert not list(tmp_path.glob(".r.zarr.partial-*")), "the dead run's partial template is removed"


def test_a_second_runner_on_a_store_in_use_is_refused_and_a_stale_lock_is_taken_over(mini_study, tmp_path):
    p = mini_study()
    out = tmp_path / "r.zarr"
    run_study(load_study(p), out, workers=1, progress=False, limit=2)
    before = xr.open_zarr(out)["status"].values.copy()
    with store.StoreLock(out):                  # a live runner (this process) holds the store
        r = _cli("run", p, "--out", out, "--workers", "1", cwd=tmp_path)
        assert r.returncode == 2 and "Traceback" not in r.stderr
        assert f"being written by another run (pid {os.getpid()} on {socket.gethostname()}" in r.stderr
        r = _cli("run", p, "--out", out, "--fresh", cwd=tmp_path)
        assert r.returncode == 2 and "being written by another run" in r.stderr
        np.testing.assert_array_equal(xr.open_zarr(out)["status"].values, before)
    # a lock left by a runner that was killed on this host is stale: the next run takes it over
    (out / store.LOCK).write_text(json.dumps(dict(host=socket.gethostname(), pid=_dead_pid(), started="then")))
    rep = run_study(load_study(p), out, workers=1, progress=False)
    assert rep.computed == [2, 3, 4, 5] and not (out / store.LOCK).exists()
    # a lock from another host cannot be checked: refused, naming the file to remove
    (out / store.LOCK).write_text(json.dumps(dict(host="elsewhere.example", pid=1, started="now")))
    with pytest.raises(ValueError, match=r"pid 1 on elsewhere.example.*remove .*runout_run.lock"):
        run_study(load_study(p), out, workers=1, progress=False)


def test_a_run_with_failed_members_exits_3_with_a_summary_line(mini_study, tmp_path):
    p = mini_study()
    p.write_text(p.read_text().replace("phi_int = 40.0", "phi_int = 25.0"))   # phi_bed 20-30: some invalid
    out = tmp_path / "r.zarr"
    r = _cli("run", p, "--out", out, "--workers", "1", cwd=tmp_path)
    status = xr.open_zarr(out)["status"].values
    n_invalid = int((status == 3).sum())
    assert 0 < n_invalid < status.size and set(status) == {1, 3}
    assert r.returncode == 3 and "Traceback" not in r.stderr
    assert f"{n_invalid} of {status.size} members are not done ({n_invalid} invalid;" in r.stderr
    assert "--retry-failed" in r.stderr and f"{n_invalid} invalid" in r.stdout
    # resuming does nothing new, and still says so
    r = _cli("run", p, "--out", out, "--workers", "1", cwd=tmp_path)
    assert r.returncode == 3 and "computed 0 members" in r.stdout


@pytest.mark.parametrize("edit, words", [
    (("dx = 0.005", "dx = 1e-5"), ["cells", "the limit is", "--accept-cost"]),
    (("[numerics]", "[numerics]\ncfl = 1e-6"), ["time steps", "cell updates", "the limit is"]),
])
def test_a_study_too_costly_to_run_is_refused_before_anything_is_written(tmp_path, edit, words):
    """The sand-flume study at the smallest legal cell, 1e-5 m (1.8e9 cells; it used to die with a MemoryError),
    or at a Courant number of 1e-6 (some 1e7 steps a member) is refused with exit 2, naming the estimate and the
    limit; nothing is written."""
    src = (ROOT / "studies" / "sand_flume_uncertainty.toml").read_text()
    assert edit[0] in src
    p = tmp_path / "s.toml"
    p.write_text(src.replace(*edit, 1))
    out = tmp_path / "never.zarr"
    r = _cli("run", p, "--out", out, cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    for w in words:
        assert w in r.stderr, r.stderr
    assert not out.exists() and not list(tmp_path.glob(".never.zarr*"))


def test_the_cost_estimate_bounds_what_a_member_does(mini_study, tmp_path):
    """The estimate is an upper bound: the mini study's members take fewer steps than it allows and have the
    grid it names."""
    from ensemble.cost import estimate
    from ensemble.runner import plan
    study = load_study(mini_study())
    table, rows, hashes, n = plan(study, None)
    c = estimate(study, n, rows)
    rep_out = tmp_path / "r.zarr"
    run_study(study, rep_out, workers=1, progress=False)
    ds = xr.open_zarr(rep_out)
    assert c.cells == 40 * 24 and c.members == 6
    assert np.all(ds["steps"].values <= c.steps)


def test_a_member_over_its_wall_time_limit_is_stored_as_failed_with_the_reason(mini_study, tmp_path):
    p = mini_study()
    p.write_text(p.read_text().replace("[numerics]", "[numerics]\nwall_time_limit = 1e-9"))
    out = tmp_path / "r.zarr"
    rep = run_study(load_study(p), out, workers=1, progress=False)
    assert rep.failed == 6
    reasons = store.failures(out)
    assert all("TimeoutError: numerics.wall_time_limit = 1e-09 s reached" in reasons[i] for i in range(6))


def test_an_unreachable_scheduler_is_refused_and_nothing_is_written(mini_study, tmp_path):
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()                                   # a port nothing listens on
    out = tmp_path / "r.zarr"
    r = _cli("run", mini_study(), "--out", out, "--scheduler", f"tcp://127.0.0.1:{port}", cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "cannot reach a dask scheduler" in r.stderr
    assert not out.exists() and not list(tmp_path.glob(".r.zarr*"))


def test_a_gauge_off_the_grid_is_refused_before_anything_is_written(mini_study, tmp_path):
    """Once accepted and recorded at the nearest edge cell as if it were there; now exit 2, one line."""
    p = mini_study()
    p.write_text(p.read_text().replace("gauges = [[0.7, 0.3]]", "gauges = [[0.7, 0.3], [70.0, 0.3]]"))
    out = tmp_path / "r.zarr"
    r = _cli("run", p, "--out", out, "--workers", "1", cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "outputs.gauges[1] = (70, 0.3) must lie on the grid" in r.stderr, r.stderr
    assert not out.exists()


@pytest.mark.parametrize("ellipse, words", [
    ("x = 5.0, y = 0.3, rx = 0.12, ry = 0.1, depth = 0.05", ["release_ellipse", "puts no material on the grid"]),
    ("x = 0.5, y = 0.3, rx = 0.0, ry = 0.1, depth = 0.05", ["release_ellipse.rx must be > 0", "0.0"]),
    ("x = 0.5, y = 0.3, rx = 0.12, ry = 0.1, depth = -0.05", ["release_ellipse.depth must be > 0"]),
])
def test_a_release_that_puts_nothing_on_the_dem_is_refused(mini_study, tmp_path, ellipse, words):
    """Once stored as 'done' with runout NaN for every member; now exit 2, one line, nothing written."""
    p = mini_study()
    p.write_text(p.read_text().replace("x = 0.5, y = 0.3, rx = 0.12, ry = 0.1, depth = 0.05", ellipse))
    out = tmp_path / "r.zarr"
    r = _cli("run", p, "--out", out, "--workers", "1", cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    for w in words:
        assert w in r.stderr, r.stderr
    assert not out.exists()


def test_members_that_leave_no_deposit_say_so(mini_study, tmp_path, capsys):
    """A release 1000 times thinner (5e-5 m) than the 1 mm deposit threshold leaves no deposit: runout NaN, and
    the store says why (deposit_found = 0) and the summary counts them."""
    from ensemble.cli import main
    p = mini_study(params='phi_bed = 25.0\nvolume_scale = { values = [0.001, 1.0] }',
                   design='kind = "grid"')
    out = tmp_path / "r.zarr"
    run_study(load_study(p), out, workers=1, progress=False)
    ds = xr.open_zarr(out)
    thin = ds.volume_scale.values == 0.001
    np.testing.assert_array_equal(ds["deposit_found"].values, np.where(thin, 0, 1))
    assert np.all(np.isnan(ds["runout"].values[thin])) and np.all(np.isfinite(ds["runout"].values[~thin]))
    assert main(["open", str(out)]) == 0
    assert "1 of 2 members left no deposit thicker than the threshold" in capsys.readouterr().out


@pytest.mark.parametrize("spec, words", [
    ('{ dist = "normal", mean = 29.0, sd = -1 }', ["parameters.phi_bed.sd: Input should be greater than 0", "-1"]),
    ('{ dist = "normal", mean = 29.0 }', ["parameters.phi_bed.sd: Field required"]),
    ('{ dist = "gauss", mean = 29.0, sd = 1.0 }', ["parameters.phi_bed:", "'gauss'", "'normal'"]),
    ('{ value = "x" }', ["parameters.phi_bed: value must be a number, not the string 'x'"]),
    ('{ mean = 29.0 }', ["parameters.phi_bed: give a number", "{'mean': 29.0}"]),
])
def test_a_bad_parameter_spec_is_one_line_naming_the_field(tmp_path, spec, words):
    """pydantic reports every branch of the spec's union (5-14 lines, the reason buried); the message keeps the
    branch the entry meant."""
    src = (ROOT / "studies" / "sand_flume_uncertainty.toml").read_text()
    old = 'phi_bed = { dist = "normal", mean = 29.0, sd = 1.4 }'
    assert old in src
    p = tmp_path / "s.toml"
    p.write_text(src.replace(old, f"phi_bed = {spec}"))
    _refused_in_one_line(p, words)


def _refused_in_one_line(study_file, words):
    """Loading the study file raises one line that holds every one of ``words``."""
    with pytest.raises(ValueError) as info:
        load_study(study_file)
    msg = str(info.value)
    assert len(msg.splitlines()) == 1, msg
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize("experiment, body, words", [
    ("sand_flume_wide", '[numerics]\ndx = "0.02"', ["numerics: dx must be a number, not the string '0.02'"]),
    ("sand_flume_wide", '[outputs]\nthreshold = "1e-3"', ["threshold must be a number, not the string '1e-3'"]),
    ("sand_flume_wide", '[design]\nn = "8"', ["n must be a number, not the string '8'"]),
    ("sand_flume_wide", '[material]\nphi_bed = "28"', ["phi_bed must be a number in [0, 89], got '28'"]),
    ("usgs_flume_unconfined", '[pore_pressure]\nd_snout = "0.01"', ["d_snout must be a number", "'0.01'"]),
    ("usgs_flume_unconfined", '[pore_pressure]\ndrained_snouts = "yes"',
     ["drained_snouts must be true or false, got 'yes'"]),
    ("usgs_flume_unconfined", '[pore_pressure]\nsnout_criterion = "steep"',
     ["snout_criterion must be one of 'gradient' (0), 'step' (1), 'none' (2), got 'steep'"]),
    ("sand_flume_wide", '[parameters]\nphi_bed = { value = "28" }', ["value must be a number, not the string '28'"]),
])
def test_a_quoted_number_is_refused_not_read_as_a_number(tmp_path, experiment, body, words):
    """"0.02" is a typo or a unit that slipped ("0.02 m"): reading it as 0.02 would hide either."""
    p = tmp_path / "s.toml"
    p.write_text(f'name = "s"\n[scene]\nexperiment = "{experiment}"\n{body}\n')
    _refused_in_one_line(p, words)
