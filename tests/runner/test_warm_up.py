"""The first run says that it compiles the kernels, once, and compiles them in the driver on a coarse copy of the
study's scene that takes the members' code paths."""

import numpy as np
import pytest

from ensemble import runner
from ensemble.inputs import WARM_UP_CELLS, build_member_inputs, warm_up_inputs
from ensemble.study import Study, load_study


@pytest.mark.parametrize("experiment", ["sand_flume_narrow", "usgs_flume_unconfined"])
def test_the_warm_up_scene_is_a_coarse_copy_of_the_experiment(experiment):
    s = Study.model_validate(dict(name="w", scene=dict(experiment=experiment)))
    v = s.nominal_values()
    full, mat, pp, _ = build_member_inputs(s, v)
    sc, wmat, wpp, _ = warm_up_inputs(s, v)
    ny, nx = sc.terrain.shape
    assert ny * nx <= 1.25 * WARM_UP_CELLS and sc.volume > 0 and ny > 1
    assert sc.terrain.curved == full.terrain.curved and sc.walls.any() == full.walls.any()
    assert sc.edges == full.edges and (wmat, wpp) == (mat, pp)


def test_the_warm_up_scene_of_a_dem(tmp_path):
    from solver import write_ascii_grid
    x = np.arange(150) * 0.02
    write_ascii_grid(tmp_path / "dem.asc", -0.4 * x[None, :] + 0.1 * np.sin(np.arange(90) / 9.0)[:, None], dx=0.02)
    p = tmp_path / "d.toml"
    p.write_text(f'name = "d"\n[scene]\ndem = "{tmp_path / "dem.asc"}"\n'
                 'release_ellipse = { x = 0.6, y = 0.9, rx = 0.2, ry = 0.2, depth = 0.05 }\n')
    s = load_study(p)
    full = build_member_inputs(s, {})[0]
    sc = warm_up_inputs(s, {})[0]
    assert full.terrain.shape == (90, 150) and sc.terrain.shape == (45, 75)
    assert sc.volume > 0 and sc.terrain.frame == "map" and sc.terrain.curved
    np.testing.assert_allclose([sc.terrain.x[0], sc.terrain.y[0]], [0.02, 0.02])     # same corner, cells of 4 cm


def test_the_driver_says_once_that_it_compiles(mini_study, monkeypatch):
    s = load_study(mini_study())
    said = []
    monkeypatch.setattr(runner, "COLD_AFTER", 0.0)            # as if the cache were cold
    took = runner.warm_up_here(s, s.nominal_values(), (1,), say=lambda text, end="\n": said.append(text + end))
    line = "".join(said)
    assert line.startswith(runner.COMPILING) and line.endswith(" s\n") and line.count("\n") == 1
    assert took > 0
    said.clear()
    monkeypatch.setattr(runner, "COLD_AFTER", 600.0)          # a warm cache loads in well under that
    runner.warm_up_here(s, s.nominal_values(), (1, 2), say=lambda text, end="\n": said.append(text))
    assert said == []


def test_a_failing_warm_up_is_said_and_not_fatal(mini_study, monkeypatch):
    s = load_study(mini_study())
    said = []

    def boom(*a, **k):
        raise FloatingPointError("overflow")

    monkeypatch.setattr(runner, "warm_up", boom)
    runner.warm_up_here(s, s.nominal_values(), say=lambda text, end="\n": said.append(text))
    assert said == ["(the warm-up run failed: FloatingPointError: overflow)"]
