"""A sample of the stability stress study (``studies/stress.toml``; the whole study is the slow tier, its counts in
``docs/reliability.md``): every member ends done or invalid with its reason, none unstable or failed, and every
done member passed the checks a reader can redo from the store (volume balance, speed within the scene's bound)."""

from pathlib import Path

import numpy as np
import xarray as xr

from ensemble import store
from ensemble.cli import main
from ensemble.status import STATUS_DONE, STATUS_INVALID
from solver.health import MASS_TOLERANCE

STRESS = Path(__file__).resolve().parents[2] / "studies" / "stress.toml"
SAMPLE = 32


def test_a_sample_of_the_stress_study_has_no_unstable_member(tmp_path, capsys):
    out = tmp_path / "stress.zarr"
    rc = main(["run", str(STRESS), "--out", str(out), "--members", str(SAMPLE), "--workers", "2"])
    text = capsys.readouterr()
    ds = xr.open_zarr(out)
    status = ds["status"].values[:SAMPLE]
    reasons = store.failures(out)
    assert set(status) <= {STATUS_DONE, STATUS_INVALID}, {int(i): reasons.get(int(i)) for i in
                                                          np.flatnonzero(~np.isin(status, [1, 3]))}
    done = status == STATUS_DONE
    assert done.sum() >= SAMPLE // 2
    for i in np.flatnonzero(status == STATUS_INVALID):      # phi_bed above phi_int: the reason names both
        assert "phi_bed must not exceed phi_int" in reasons[int(i)]
    assert rc == (3 if (~done).any() else 0)
    if (~done).any():
        assert f"{int((~done).sum())} invalid" in text.err
    m = ds.isel(member=np.flatnonzero(done))
    assert np.all(m["mass_error"].values <= MASS_TOLERANCE)
    assert np.all(m["peak_speed"].values <= m["speed_bound"].values + 9.81 * m["stop_time"].values)
    # the material-point bound V is recorded, not enforced: a sliding sheet's smeared tail may pass it (solver.health;
    # 26 of the whole study's 1720 done members, by at most 11 %), a blow-up passes it by orders of magnitude
    ratio = m["peak_speed"].values / m["speed_bound"].values
    assert (ratio > 1.0).sum() <= 2 and ratio.max() < 1.25
    assert np.all(np.isfinite(m["volume"].values)) and np.all(m["steps"].values > 0)
    # the sample spans what the study is for: both orders, films and deep releases, small and large cells
    for name, lo, hi in (("order", 1, 2), ("release_depth", 1e-4, 1.0), ("dx", 1.0, 10.0), ("slope", 20, 55)):
        v = ds[name].values[:SAMPLE][done]
        assert v.min() <= lo and v.max() >= hi, (name, v.min(), v.max())
