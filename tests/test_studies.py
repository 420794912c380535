"""Contract tests over the registry of experiments: valid scenes with the measured volumes and materials, and an
analysis that runs on stored results."""

import pickle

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
    table1 = {"sand": (29.0, 40.0, 0.0, 1600.0), "debris": (28.0, 42.0, 0.9, 2000.0)}[e.kind]
    assert (m.phi_bed, m.phi_int, m.lambda0, m.rho) == table1
    pickle.loads(pickle.dumps(scene))
    # walls: the narrow gate leaves a 4 cm slot; the USGS walls end at 82.5 or 89.9 m
    t = scene.terrain
    if e.narrow:
        col = scene.walls.any(axis=0)
        assert col.sum() == 1
        open_width = (~scene.walls[:, col]).sum() * t.dy
        assert open_width == pytest.approx(0.04, abs=t.dy)
    if e.kind == "debris":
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
