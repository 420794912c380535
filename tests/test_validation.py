"""Bad input raises ValueError naming the argument and its allowed range."""

import numpy as np
import pytest

from solver import Material, Scene, Terrain, simulate


@pytest.mark.parametrize("kwargs, words", [
    (dict(phi_bed=35.0, phi_int=30.0), ["phi_bed", "phi_int"]),
    (dict(phi_bed=-1.0), ["phi_bed", "[0, 89]"]),
    (dict(lambda0=1.5), ["lambda0", "[0, 1]"]),
    (dict(earth_pressure="sideways"), ["earth_pressure"]),
    (dict(phi_bed="28"), ["phi_bed must be a number", "'28'"]),
    (dict(lambda0=True), ["lambda0 must be a number", "True"]),
    (dict(rho=2000.0, rho_f=2500.0), ["rho_f"]),
])
def test_material_errors(kwargs, words):
    with pytest.raises(ValueError) as e:
        Material(**kwargs)
    for w in words:
        assert w in str(e.value)


def test_scene_and_terrain_errors():
    t = Terrain.plane(10.0, nx=10, ny=3, dx=0.1)
    with pytest.raises(ValueError, match="depth must be >= 0"):
        Scene(t, -np.ones((3, 10)))
    with pytest.raises(ValueError, match=r"depth must have the terrain's shape \(ny, nx\) = \(3, 10\)"):
        Scene(t, np.ones((3, 9)))
    with pytest.raises(ValueError, match="finite"):
        Scene(t, np.full((3, 10), np.nan))
    with pytest.raises(ValueError, match="boundary"):
        Scene(t, np.ones((3, 10)), boundary="sticky")
    with pytest.raises(ValueError, match="walls"):
        Scene(t, np.ones((3, 10)), walls=np.ones((3, 10), bool))
    z = np.zeros((4, 4))
    z[1, 2] = np.nan
    with pytest.raises(ValueError, match="z holds 1 NaN"):
        Terrain.from_dem(z, dx=1.0)
    with pytest.raises(ValueError, match="dx must be a finite number > 0"):
        Terrain.plane(10.0, nx=10, dx=0.0)


@pytest.mark.parametrize("kwargs, words", [(dict(cfl=0.0), "cfl must lie in (0, 1]"),
                                           (dict(cfl=1.2), "cfl must lie in (0, 1]"),
                                           (dict(order=3), "order must be 1 or 2"),
                                           (dict(t_end=-1.0), "t_end must lie in (0, inf)")])
def test_simulate_errors(kwargs, words):
    t = Terrain.plane(10.0, nx=10, dx=0.1)
    args = dict(t_end=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError) as e:
        simulate(Scene(t, np.ones((1, 10))), Material(), **args)
    assert words in str(e.value)


def test_ascii_grid_round_trip(tmp_path):
    from solver import write_ascii_grid
    z = np.add.outer(np.arange(5) * 0.3, np.arange(7) * -0.2)
    write_ascii_grid(tmp_path / "dem.asc", z, dx=2.0, x0=100.0, y0=50.0)
    t = Terrain.from_file(tmp_path / "dem.asc")
    np.testing.assert_allclose(t.z, z)
    assert t.dx == 2.0 and t.x[0] == 101.0 and t.y[0] == 51.0
    z[2, 3] = np.nan
    write_ascii_grid(tmp_path / "bad.asc", z, dx=2.0)
    with pytest.raises(ValueError, match="NaN"):
        Terrain.from_file(tmp_path / "bad.asc")
