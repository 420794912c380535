"""Contract tests over the registry of experiments: valid scenes with the measured volumes and materials, and an
analysis that runs on stored results; the work-precision study and its radial reference."""

import math
import pickle

import numpy as np
import pytest

from studies.experiments import EXPERIMENTS
from studies.report import analyze, run


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_experiment_declares_a_valid_scene(name):
    e = EXPERIMENTS[name]
    scene = e.scene()
    expected = 290e-6 if e.kind == "sand" else 9.9
    assert scene.volume == pytest.approx(expected, rel=0.01)
    assert e.citation and e.description and e.map_times
    m = e.material
    # Table 1, or D-Claw's table for the dilatancy model (phi_bed 40.7, m0 0.61 of 2700 / 1100 kg/m^3 at hydrostatic)
    table = {"sand": (29.0, 40.0, 0.0, 1600.0), "debris": (28.0, 42.0, 0.9, 2000.0),
             "dilatancy": (40.7, 40.7, 1100.0 / 2076.0, 2076.0)}[e.kind]
    assert (m.phi_bed, m.phi_int, m.lambda0, m.rho) == pytest.approx(table, rel=1e-12)
    pickle.loads(pickle.dumps(scene))
    # walls: the narrow gate leaves a 4 cm slot; the USGS walls end at 82.5 or 89.9 m
    t = scene.terrain
    if e.narrow:
        col = scene.walls.any(axis=0)
        assert col.sum() == 1
        open_width = (~scene.walls[:, col]).sum() * t.dy
        assert open_width == pytest.approx(0.04, abs=t.dy)
    if e.kind != "sand":
        end = 82.5 if e.confined_to is None else e.confined_to
        last = t.x[scene.walls.any(axis=0)].max()
        assert end - t.dx <= last < end


def test_analysis_reruns_on_stored_results(tmp_path):
    e = EXPERIMENTS["sand_flume_wide"]
    run(e, tmp_path, dx=0.01)
    rep = analyze(tmp_path)
    for f in ("isopachs.png", "report.txt", "result.npz"):
        assert (tmp_path / f).exists()
    again = analyze(tmp_path)
    assert again["text"] == rep["text"]
    assert "runout" in rep["text"] and rep["meta"]["summary"]["mass_error"] < 1e-12
    # the sand comes to rest around the break in slope at the 100 cm mark, as the paper reports
    assert 0.9 < rep["meta"]["summary"]["centroid_x"] < 1.1


def test_the_records_study_sets_each_reading_beside_the_records(tmp_path):
    """Coarse grid, two readings.  The records' own summary is checked where the shared data are present; without
    them the study says so and reports the runs.  Drained snouts must carry less pore pressure at the front of
    the 66 m gauge than the hydrostatic target (they relax towards 0, the others towards 0.6)."""
    import json
    import subprocess
    import sys

    import numpy as np

    from studies import usgs_flume_records as rec
    rec.run(tmp_path, 1.0, ["drained", "hydrostatic"])
    have = rec.DEFAULT_RECORDS.exists()
    text = rec.analyze(tmp_path, rec.DEFAULT_RECORDS if have else tmp_path / "absent.csv")
    assert (tmp_path / "records.png").exists() and (tmp_path / "report.txt").read_text() == text
    assert ("| records | 6.02 |" in text) == have and ("records not found" in text) != have
    meta = json.loads(str(np.load(tmp_path / "runs.npz")["meta"]))["readings"]
    g = {k: m["gauges"]["66"] for k, m in meta.items()}
    assert g["drained"]["lambda_front"] < 0.3 < 0.55 < g["hydrostatic"]["lambda_front"]
    assert all(0.0 < m["snout_share_mean"] < 1.0 for m in meta.values())
    bad = subprocess.run([sys.executable, "-m", "studies.usgs_flume_records", "--readings", "wet", "--out",
                          str(tmp_path / "x")], capture_output=True, text=True)
    assert bad.returncode == 2 and "unknown wet" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "x").exists()


def test_the_work_precision_study_runs_its_smallest_sizes(tmp_path):
    """CI keeps the study working (``--quick``: the smallest resolution of each problem, once); the sweep is for the
    docs.  What it measures is checked against the truth it measures with: on the 1-D problems second order is the
    more accurate, and the NumPy twin takes the same scheme to the same error."""
    from studies import work_precision
    res = work_precision.main(["--quick", "--out", str(tmp_path)])
    assert set(res) == set(work_precision.PROBLEMS) | {"usgs_flume"}
    for dx, runout, thickness, arrival, wall, steps in res["usgs_flume"]:     # the deposit lies on the runout pad
        assert 82.5 < runout < 150.0 and 0.0 < thickness < 1.0 and 0.0 < arrival < 20.0
    for name in ("ritter", "mangeney", "cap"):
        (_, e1, _, _), = res[name]["order 1"]
        (_, e2, _, _), = res[name]["order 2"]
        (_, et, _, _), = res[name]["NumPy twin, order 1"]
        (_, es, _, _), = res[name]["order 2, split"]
        assert e2 < e1 < 0.1 and abs(et - e1) < 0.05 * e1 and es < e1
    assert "PyClaw" in (tmp_path / "work_precision.txt").read_text()


def test_equal_error_times_interpolate_a_power_law_exactly():
    """The study's equal-error comparison: on curves error = a N^-p, time = b N^3 the log-log interpolation is
    exact, so a curve twice as fast at every N is reported at 0.5x, outside its range as missing."""
    from studies.work_precision import equal_error_lines, time_at_error
    ns = (50, 100, 200, 400)
    mine = [(n, 2.0 / n, 1e-6 * n ** 3, 0) for n in ns]
    theirs = [(n, 2.0 / n, 2e-6 * n ** 3, 0) for n in ns[1:3]] + [(800, 2.0 / 800, 1.0, 0), (50, math.nan, 1.0, 0)]
    assert time_at_error(mine, 2.0 / 150) == pytest.approx(1e-6 * 150 ** 3, rel=1e-12)
    assert math.isnan(time_at_error(mine, 2.0 / 800))
    lines = equal_error_lines({"order 2, split": mine, "PyClaw Roe": theirs}, ours=("order 2, split",))
    assert len(lines) == 3 and all("order 2, split 0.50x" in ln for ln in lines[:2]) and lines[2].endswith("-")


def test_the_radial_reference_conserves_volume_and_keeps_a_lake_at_rest():
    from studies.exact_solutions import radial_dam_break
    r, h = radial_dam_break(0.5, 0.3, 0.5, 0.05, 1.0, n=400)
    assert np.max(np.abs(h - 0.5)) < 1e-12                      # the pressure source balances the face areas
    r, h = radial_dam_break(1.0, 0.3, 0.0, 0.1, 1.5, n=1000)
    dr = r[1] - r[0]
    v0 = np.sum(2 * np.pi * r * np.where(r < 0.3, 1.0, 0.0) * dr)
    assert abs(np.sum(2 * np.pi * r * h * dr) - v0) < 1e-12 * v0
    # the dry front moves at 2 c0 (Ritter; c = 0 there, so the radial source does not slow it): the scheme's front
    # lies behind it and closes in as the grid refines, slowly (the depth goes to zero quadratically at the front)
    exact = 0.3 + 2 * np.sqrt(9.81) * 0.1
    fronts = [r[h > 1e-6].max() for r, h in (radial_dam_break(1.0, 0.3, 0.0, 0.1, 1.5, n=n) for n in (500, 2000))]
    assert fronts[0] < fronts[1] < exact and exact - fronts[1] < 0.07


def test_the_throughput_study_counts_the_operations_of_numpy_code():
    """``studies.throughput._Counted`` tallies every element of a ufunc on floats, through ``np.where`` and
    reductions, and nothing of index or boolean arithmetic: a computation with a known count gives it exactly."""
    from studies.throughput import _Counted

    x = np.linspace(0.0, 1.0, 50).view(_Counted)
    _Counted.tally.update(flops=0, other=0)
    y = np.where(x > 0.5, x * 2.0, x)           # 50 compares, 50 multiplies
    z = np.sqrt(y * y + 1.0).max()              # 150 operations, a reduction of 50
    idx = np.arange(50) * 2                     # integers: not counted
    assert idx[-1] == 98 and z == pytest.approx(math.sqrt(5.0))
    assert _Counted.tally == {"flops": 200, "other": 100}
