"""The dimensionally split MUSCL-Hancock step (``simulate(order=2, split=True)``, solver.steppers.SecondOrder):
its exact-solution errors and orders against the unsplit step's, its steps on a 2-D dam break, the symmetries a
split step keeps and the one it keeps only to its splitting error, rest, and the arguments it refuses.
(Conservation, static piles, films beside held material, free fall and the dilatancy model's mass balance run
with it among the schemes of their own test files.)"""

import math

import numpy as np
import pytest

from solver import Material, Scene, Terrain, simulate
from studies.exact_solutions import (cell_average, observed_orders, parabolic_cap, radial_dam_break, rel_l1,
                                     ritter)

WATER = Material(phi_bed=0.0, phi_int=30.0, lambda0=1.0)


def ritter_error(n, split, cfl=0.8):
    t = Terrain.plane(0.0, nx=n, dx=10.0 / n)
    r = simulate(Scene(t, np.where(t.x < 5.0, 0.005, 0.0)[None, :]), WATER, t_end=6.0, order=2, split=split,
                 cfl=cfl, stop_at_rest=False)
    assert r.mass_error < 1e-13 and r.depth.min() >= 0.0
    return rel_l1(r.depth[0], cell_average(lambda x: ritter(x, 6.0, 5.0, 0.005, 9.81), t.x, t.dx))


def test_ritter_split_converges_at_second_order_rates_and_beats_the_unsplit_step():
    """The MC limiter of the Hancock states is sharper than the Heun step's minmod: 1.3x less error at N = 400
    (0.0018 against 0.0023 when measured), at the same rate of convergence."""
    res = (200, 400, 800)
    e = [ritter_error(n, True) for n in res]
    e_unsplit = [ritter_error(n, False) for n in res]
    assert all(a < b for a, b in zip(e, e_unsplit)), (e, e_unsplit)
    assert observed_orders(e).min() >= 0.9, e


def test_cap_split_converges():
    """The parabolic cap with friction (sources after the sweep, outside the Hancock predictor)."""
    errs = []
    for n in (200, 400, 800):
        t = Terrain.plane(40.0, nx=n, dx=11.0 / n, x_min=-3.0)
        h0 = cell_average(lambda x: parabolic_cap(x, 0.0, 0.1, 1.0, 40.0, 30.0, 1.0), t.x, t.dx)
        r = simulate(Scene(t, h0[None, :]), Material(phi_bed=30.0, phi_int=30.0, earth_pressure="isotropic"), 1.5,
                     order=2, split=True, stop_at_rest=False)
        errs.append(rel_l1(r.depth[0], cell_average(lambda x: parabolic_cap(x, 1.5, 0.1, 1.0, 40.0, 30.0, 1.0),
                                                    t.x, t.dx)))
    assert observed_orders(errs).min() >= 0.9, errs


@pytest.fixture(scope="module")
def radial_reference():
    return radial_dam_break(1.0, 0.3, 0.1, 0.15, 1.3 * math.sqrt(2.0) + 0.05, n=2000)


def _radial(n, **kw):
    t = Terrain.from_dem(np.zeros((n, n)), dx=2.6 / n, x0=-1.3, y0=-1.3)
    X, Y = np.meshgrid(t.x, t.y)
    h0 = np.where(np.hypot(X, Y) < 0.3, 1.0, 0.1)
    return t, simulate(Scene(t, h0, boundary="open"), WATER, 0.15, order=2, stop_at_rest=False, track_maxima=False,
                       **kw)


def test_circular_dam_break_takes_half_the_steps_to_a_smaller_error(radial_reference):
    """Each sweep needs only its own Courant number below 1, where the unsplit step's sums the two directions';
    and the MC-limited Hancock states are sharper than Heun's minmod ones (0.019 against 0.027 when measured)."""
    n = 100
    t, unsplit = _radial(n)
    _, split = _radial(n, split=True)
    r, h = radial_reference
    exact = np.interp(np.hypot(*np.meshgrid(t.x, t.y)), r, h)
    e_unsplit, e_split = (float(np.abs(v.depth - exact).sum() / exact.sum()) for v in (unsplit, split))
    assert split.steps <= 0.55 * unsplit.steps, (split.steps, unsplit.steps)
    assert e_split < 0.85 * e_unsplit, (e_split, e_unsplit)
    for res in (unsplit, split):
        assert res.mass_error < 1e-13 and res.depth.min() >= 0.0


def _release(ny, nx, seed):
    rng = np.random.default_rng(seed)
    h0 = np.zeros((ny, nx))
    h0[8:18, 5:14] = rng.uniform(0.02, 0.1, size=(10, 9))
    return h0


def test_mirror_in_y_gives_mirrored_flow():
    z = -np.tan(np.radians(25.0)) * (np.arange(36) * 0.05)[None, :] * np.ones((30, 1))
    h0 = _release(30, 36, 4)
    mat = Material(phi_bed=20.0, phi_int=30.0)
    r = simulate(Scene(Terrain.from_dem(z, 0.05), h0), mat, 0.6, order=2, split=True, stop_at_rest=False)
    m = simulate(Scene(Terrain.from_dem(z[::-1], 0.05), h0[::-1]), mat, 0.6, order=2, split=True,
                 stop_at_rest=False)
    assert r.steps == m.steps
    np.testing.assert_allclose(m.depth[::-1], r.depth, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.v[::-1], -r.v, rtol=0, atol=1e-10)


def test_rotation_by_90_degrees_agrees_to_the_splitting_error_which_falls_with_the_grid():
    """The rotated scene sweeps y first where the original sweeps x first: the two differ by the splitting error,
    which halves with the cell (1.7 % and 0.8 % of the volume moved when measured); the unsplit step agrees to
    round-off (test_conservation_symmetry).  With k switched by the sign of div v the difference does not fall
    (1.8 %, 2.8 %, 6.2 % on three grids, k decided once a step for both sweeps; 2.1 %, 2.4 %, 6.6 % when the second
    sweep took k from the divergence after the first): a switch between k_act and k_pass is a discrete choice that
    the splitting error tips, as round-off does for the unsplit step (test_planar_dem_equals_bed_fitted_plane)."""
    mat = Material(phi_bed=20.0, phi_int=30.0, earth_pressure="isotropic")
    diffs = []
    for k in (1, 2):
        ny, nx, dx = 30 * k, 36 * k, 0.05 / k
        z = -np.tan(np.radians(25.0)) * (np.arange(nx) * dx)[None, :] * np.ones((ny, 1))
        h0 = np.kron(_release(30, 36, 2), np.ones((k, k)))
        r = simulate(Scene(Terrain.from_dem(z, dx), h0), mat, 0.6, order=2, split=True, stop_at_rest=False)
        rot = simulate(Scene(Terrain.from_dem(z.T, dx), h0.T), mat, 0.6, order=2, split=True, stop_at_rest=False)
        moved = np.abs(r.depth - h0).sum()
        assert moved > 0.5 * h0.sum()
        diffs.append(np.abs(rot.depth.T - r.depth).sum() / moved)
    assert 0.0 < diffs[0] < 0.03 and diffs[1] < 0.6 * diffs[0], diffs


def test_a_pile_held_by_friction_in_2d_is_a_fixed_point_and_the_run_says_it_is_at_rest():
    """A mound on a 15 deg plane with phi_bed = 35 deg: both sweeps keep the faces held from the step's start, so
    not a bit moves, and the fixed-point rule (no depth changed against the step's start) ends the run."""
    t = Terrain.plane(15.0, nx=40, ny=30, dx=0.05)
    X, Y = np.meshgrid(t.x, t.y)
    h0 = np.clip(0.05 - 0.1 * np.hypot(X - 1.0, Y), 0.0, None)
    mat = Material(phi_bed=35.0, phi_int=40.0)
    r = simulate(Scene(t, h0), mat, 3.0, order=2, split=True, stop_at_rest=False)
    assert np.array_equal(r.depth, h0) and np.all(r.u == 0.0) and np.all(r.v == 0.0)
    assert r.steps > 20
    stopped = simulate(Scene(t, h0), mat, 3.0, order=2, split=True)
    assert stopped.stop_reason == "at_rest" and stopped.time < 0.1, (stopped.stop_reason, stopped.time)


def test_split_is_refused_where_it_has_no_meaning():
    t = Terrain.plane(10.0, nx=10, ny=4, dx=0.1)
    sc = Scene(t, np.full(t.shape, 0.01))
    with pytest.raises(ValueError, match="split = True needs order = 2"):
        simulate(sc, WATER, 0.1, order=1, split=True)
    with pytest.raises(ValueError, match="split must be True or False"):
        simulate(sc, WATER, 0.1, order=2, split="yes")
