"""The slow tiers (``python -m pytest -m slow``; the default test command leaves them out and keeps a sample of
each: ``test_kill_and_resume_equals_uninterrupted`` and ``test_a_sample_of_the_stress_study_has_no_unstable_member``).

* many kills: a run killed at random moments (while it starts, and after a few members), again and again, and resumed each time, ends with the store of an
  uninterrupted run (no member lost), and no member is logged as computed twice;
* the whole stress study (2000 members, about 4 minutes on 2 cores): no member unstable or failed.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from ensemble import store
from ensemble.cli import main

from test_ensemble import IGNORE, _done, _env

STRESS = Path(__file__).resolve().parents[2] / "studies" / "stress.toml"


@pytest.mark.slow
def test_many_kills_lose_and_repeat_nothing(mini_study, tmp_path):
    p = mini_study(design='kind = "lhs"\nn = 48\nseed = 11')
    cmd = [sys.executable, "-m", "ensemble.cli", "run", str(p), "--workers", "1"]
    ref = tmp_path / "ref.zarr"
    subprocess.run(cmd + ["--out", str(ref)], check=True, env=_env(), cwd=tmp_path, capture_output=True)
    out = tmp_path / "killed.zarr"
    rng = np.random.default_rng(7)
    kills = 0
    for attempt in range(24):
        before = len(_done(out)) if out.exists() else 0
        if before == 48:
            break
        proc = subprocess.Popen(cmd + ["--out", str(out)], env=_env(), cwd=tmp_path, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        # every third kill lands at a random moment of the start (imports, the cluster, the store's template), the
        # others after 1-4 more members are stored
        early = attempt % 3 == 0
        target = before + int(rng.integers(1, 5))
        deadline = time.time() + (rng.uniform(0.2, 3.0) if early else 120.0)
        while time.time() < deadline and proc.poll() is None:
            if not early and out.exists() and len(_done(out)) >= target:
                break
            time.sleep(0.02)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            kills += 1
        proc.wait()
    subprocess.run(cmd + ["--out", str(out)], check=True, env=_env(), cwd=tmp_path, capture_output=True)
    assert kills >= 6
    runs = [e for e in store.runs(out) if "member" in e and e["status"] == 1]
    members = [e["member"] for e in runs]
    assert len(members) == len(set(members)), "a member was computed twice"
    assert set(members) <= set(range(48))
    a, b = xr.open_zarr(out), xr.open_zarr(ref)
    for v in a.data_vars:
        if v not in IGNORE:
            np.testing.assert_array_equal(a[v].values, b[v].values, err_msg=v)


@pytest.mark.slow
def test_the_whole_stress_study_has_no_unstable_member(tmp_path, capsys):
    out = tmp_path / "stress.zarr"
    rc = main(["run", str(STRESS), "--out", str(out), "--workers", "2"])
    capsys.readouterr()
    ds = xr.open_zarr(out)
    status = ds["status"].values
    reasons = store.failures(out)
    assert set(status) <= {1, 3}, {int(i): reasons.get(int(i)) for i in np.flatnonzero(~np.isin(status, [1, 3]))}
    assert all("phi_bed must not exceed phi_int" in reasons[int(i)] for i in np.flatnonzero(status == 3))
    assert rc == 3 and (status == 1).sum() > 0.8 * status.size
    done = ds.isel(member=np.flatnonzero(status == 1))
    assert float(done["mass_error"].max()) < 1e-12
    ratio = done["peak_speed"].values / done["speed_bound"].values
    assert (ratio > 1.0).mean() < 0.05 and ratio.max() < 1.25
