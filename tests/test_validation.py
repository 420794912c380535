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


def _plane():
    return Terrain.plane(30.0, nx=40, ny=10, dx=0.1)


def _pile(t):
    h0 = np.zeros(t.shape)
    h0[3:7, 5:10] = 0.1
    return h0


# bad calls that used to be accepted and then returned NaN depths, hung, or ran with unphysical values
@pytest.mark.parametrize("make, words", [
    (lambda: Terrain.plane(10.0, nx=10, dx=0.1, g=-9.81), ["g must be", "(0, 1000]", "-9.81"]),
    (lambda: Terrain.plane(10.0, nx=10, dx=0.1, g=0.0), ["g must be", "(0, 1000]"]),
    (lambda: Terrain.from_dem(np.zeros((5, 5)), dx=1.0, x0=np.nan), ["x coordinates must be finite", "x0"]),
    (lambda: Terrain.from_dem(np.zeros((5, 5)), dx=1.0, y0=np.inf), ["y coordinates must be finite", "y0"]),
    (lambda: Terrain.from_dem(np.arange(40)[None, :] * 1e200 * np.ones((10, 1)), dx=0.1),
     ["z: the bed's slopes", "overflow"]),
    (lambda: Scene(_plane(), np.where(_pile(_plane()) > 0, 1e-250, 0.0)), ["deepest release", "1e-09 m", "1e-250"]),
    (lambda: Scene(_plane(), _pile(_plane()) * 1e13), ["depth must be at most 10000 m", "1e+12"]),
    (lambda: Scene(_plane(), _pile(_plane()), velocity=(1e300, 0.0)), ["velocity[0]", "at most 1000 m/s"]),
    (lambda: simulate(Scene(_plane(), _pile(_plane())), Material(), 1.0, gauges=[(1e6, 0.0)]),
     ["gauges[0] = (1e+06, 0) must lie on the grid", "x in [0, 4]"]),
    (lambda: simulate(Scene(_plane(), _pile(_plane())), Material(), 1.0, gauges=[(1.0, 0.0), (np.nan, 0.0)]),
     ["gauges[1] = (nan, 0)"]),
    (lambda: simulate(Scene(_plane(), _pile(_plane())), Material(), 1.0, gauges=[(1.0,)]),
     ["gauges[0] must be a point (x, y)"]),
    (lambda: simulate(Scene(_plane(), _pile(_plane())), Material(), "1"), ["t_end must be a number", "'1'"]),
    (lambda: simulate(Scene(_plane(), _pile(_plane())), Material(), None), ["t_end must be a number", "None"]),
    (lambda: simulate(Scene(_plane(), _pile(_plane())), None, 1.0), ["material must be a solver.Material"]),
    (lambda: simulate(None, Material(), 1.0), ["scene must be a solver.Scene", "NoneType"]),
    (lambda: simulate(Scene(_plane(), _pile(_plane())), Material(), 1.0, pore_pressure=3),
     ["pore_pressure must be a solver.PorePressure", "int"]),
    (lambda: simulate(Scene(_plane(), _pile(_plane())), Material(), 1.0, gauges=5),
     ["gauges must be a list of points"]),
    (lambda: simulate(Scene(_plane(), _pile(_plane())), Material(), 1.0, max_steps=0),
     ["max_steps must be an integer >= 1", "0"]),
    (lambda: simulate(Scene(_plane(), _pile(_plane())), Material(), 1.0, arrival_depth=-1.0),
     ["arrival_depth must lie in (0, inf)", "-1"]),
    (lambda: simulate(Scene(_plane(), _pile(_plane())), Material(), 1.0, save_times="a"),
     ["save_times must be times in seconds", "'a'"]),
    (lambda: simulate(Scene(_plane(), _pile(_plane())), Material(), 1.0, cfl="0.5"), ["cfl must be a number"]),
], ids=["g<0", "g=0", "x0 NaN", "y0 inf", "1e200 ramp", "1e-250 film", "1e12 m release", "1e300 m/s",
        "gauge off the grid", "gauge NaN", "gauge not a point", "t_end string", "t_end None", "material None",
        "scene None", "pore_pressure int", "gauges int", "max_steps 0", "arrival_depth < 0", "save_times string",
        "cfl string"])
def test_bad_calls_that_used_to_pass_are_refused_by_name(make, words):
    with pytest.raises(ValueError) as e:
        make()
    for w in words:
        assert w in str(e.value), str(e.value)


def test_the_physical_limits_of_a_release_are_still_accepted():
    t = _plane()
    assert Scene(t, np.where(_pile(t) > 0, 1e-6, 0.0)).volume > 0.0        # a 1 um film
    assert Scene(t, _pile(t) * 500.0).volume > 0.0                          # 50 m deep
    assert Scene(t, np.zeros(t.shape)).volume == 0.0                        # nothing released
    assert Scene(t, _pile(t), velocity=(100.0, 0.0)).velocity[0].max() == 100.0


@pytest.mark.parametrize("text, words", [
    ("SECRET_TOKEN=abc123\nHOME=/root\n", ["ESRI ASCII header lacks 'ncols'", "is this a DEM?"]),
    ("root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1::/usr/sbin\n", ["ESRI ASCII header lacks 'ncols'"]),
    ("HOME /root/secret\n", ["header line 1 is not an ESRI ASCII header line"]),
    ("ncols 2\nnrows 2\ncellsize 1\n1 2\nsecret words\n", ["must hold numbers only, 2 rows of 2"]),
    ("ncols secret\n", ["header line 1 (ncols) must hold a number"]),
    ("ncols 2\nnrows 2\ncellsize 1\n" + "1" * 100_000, ["bytes is more than a 2 x 2 grid can hold"]),
    ("ncols 1e9\nnrows 1e9\ncellsize 1\n", ["at most 4e+08 cells"]),
], ids=["environment", "passwd", "key and value", "words in the grid", "word for a number", "no newlines",
        "huge header"])
def test_a_file_that_is_not_a_dem_is_refused_without_quoting_it(tmp_path, text, words):
    p = tmp_path / "dem.asc"
    p.write_text(text)
    with pytest.raises(ValueError) as e:
        Terrain.from_file(p)
    msg = str(e.value)
    for w in words:
        assert w in msg, msg
    for secret in ("SECRET", "abc123", "root:x", "/root", "secret", "daemon", "11111"):
        assert secret not in msg, msg


def test_a_device_or_folder_is_not_read_as_a_dem(tmp_path):
    for path in ("/dev/zero", str(tmp_path)):
        with pytest.raises(ValueError, match="is not a regular file"):
            Terrain.from_file(path)
    bad = tmp_path / "z.npy"
    bad.write_text("not an array")
    with pytest.raises(ValueError, match="not a NumPy .npy array"):
        Terrain.from_file(bad, dx=1.0)


def test_ascii_grid_round_trip(tmp_path):
    from solver import write_ascii_grid
    z = np.add.outer(np.arange(5) * 0.3, np.arange(7) * -0.2)
    write_ascii_grid(tmp_path / "dem.asc", z, dx=2.0, x0=100.0, y0=50.0)
    t = Terrain.from_file(tmp_path / "dem.asc")
    np.testing.assert_allclose(t.z, z)
    assert t.dx == 2.0 and t.x[0] == 101.0 and t.y[0] == 51.0
    z[2, 3] = np.nan                   # NODATA is a cell outside the valid area, not an error
    write_ascii_grid(tmp_path / "holes.asc", z, dx=2.0)
    assert np.argwhere(~Terrain.from_file(tmp_path / "holes.asc").valid_mask).tolist() == [[2, 3]]
    with pytest.raises(ValueError, match="NaN marks NODATA only with nodata=True"):
        Terrain.from_dem(z, dx=2.0)
