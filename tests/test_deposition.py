"""Deposits that stop: the deposition rule against the block law, and resting margins that the flux cannot move.

Independent truths: a slab sliding on a plane gentler than phi_bed stops at ``t = u0 / |a|`` with
``a = g (sin theta - cos theta tan phi_bed)`` (its footprint cannot change after that); a wedge resting on a slope
steeper than phi_bed against a wall, whose surface gradient balances the excess of gravity over friction, is a
static Coulomb state and must stay bit for bit; films thinner than a grain do not hold a run open.
"""

import math

import numpy as np

from solver import Material, Scene, Terrain, simulate


def _slab(theta=20.0, phi=29.0, u0=2.0):
    t = Terrain.plane(theta, nx=1000, dx=0.005)
    h = np.where((t.x > 0.5) & (t.x < 1.5), 0.003, 0.0)[None, :]
    a = 9.81 * (math.sin(math.radians(theta)) - math.cos(math.radians(theta)) * math.tan(math.radians(phi)))
    return Scene(t, h, velocity=(u0, 0.0)), Material(phi_bed=phi, phi_int=35.0), u0 / -a


def test_deposition_time_of_a_sliding_slab_is_its_block_stopping_time():
    scene, mat, t_stop = _slab()
    r = simulate(scene, mat, 5.0, stop_at_rest=False, deposit_threshold=1e-3)
    assert r.stop_reason == "t_end" and r.time == 5.0            # asked to run on, it runs on...
    # ...and still says when the deposit took its final footprint: when the slab stopped, to a few steps
    assert t_stop - 0.05 < r.deposition_time < t_stop + 0.25
    assert r.rest_time < t_stop + 0.3 and r.moving_fraction == 0.0
    assert r.history_time.size == r.steps and abs(r.history_moving[0] - 1.0) < 1e-12 and r.history_moving[-1] == 0.0
    stopped = simulate(scene, mat, 5.0, deposit_threshold=1e-3)
    assert stopped.stop_reason in ("at_rest", "deposited") and stopped.time < t_stop + 1.0
    assert stopped.mass_error < 1e-13


def test_films_thinner_than_a_grain_do_not_hold_a_run_open():
    """A film that slides for ever on a slope steeper than phi_bed beside a slab that stops on a gentle one: with
    the grain diameter above the film's thickness the run ends when the slab has stopped."""
    t = Terrain.profile((20.0, 35.0), breaks=(2.0,), radii=(0.05,), nx=600, ny=1, dx=0.005, x_min=0.0)
    h = np.where((t.x > 0.3) & (t.x < 1.0), 0.003, 0.0) + np.where(t.x > 2.2, 2e-4, 0.0)
    sc = Scene(t, h[None, :], velocity=(np.where(t.x < 1.5, 1.5, 0.0)[None, :], 0.0), boundary={"x_hi": "open"})
    film_free = simulate(sc, Material(phi_bed=29.0, phi_int=35.0, grain_diameter=5e-4), 3.0, deposit_threshold=1e-3)
    counted = simulate(sc, Material(phi_bed=29.0, phi_int=35.0), 3.0, deposit_threshold=1e-3)
    assert film_free.stop_reason in ("at_rest", "deposited") and film_free.time < 2.0
    assert counted.time > film_free.time


def _wedge_against_wall():
    """1-D wedge on a 31.4 deg slope (phi_bed 29 deg) against a wall at its foot, its surface rising 0.15 per unit
    length towards the wall (the static balance needs 0.056 inside and twice that in the cell against the wall,
    which feels the wall's mirror pressure on one side)."""
    dx, nx = 0.01, 60
    t = Terrain.plane(31.4, nx=nx, dx=dx)
    x = t.x
    foot = 0.50
    h = np.clip(0.15 * (x - (foot - 0.1)), 0.0, None) * (x < foot)
    walls = (x > foot) & (x < foot + dx)
    return Scene(t, h[None, :], walls=walls[None, :]), Material(phi_bed=29.0, phi_int=40.0)


def test_a_wedge_resting_on_a_slope_steeper_than_phi_bed_stays_bit_for_bit():
    """Before the static hold transmitted the pressure between resting cells, each cell had to hold itself on
    the slope by basal friction alone, which it cannot where the slope is steeper than phi_bed."""
    sc, mat = _wedge_against_wall()
    r = simulate(sc, mat, 2.0, stop_at_rest=False)
    np.testing.assert_array_equal(r.depth, sc.depth)
    assert np.all(r.u == 0.0)
    assert simulate(sc, mat, 2.0).stop_reason == "at_rest"


def test_a_resting_wedge_beside_a_passing_flow_does_not_creep_upslope():
    """The wedge of the test above, in one half of a 20 cm flume; a 3 mm layer released upslope in the other half,
    behind a divider that ends at the wedge's rear margin, flows past its side and out.  Every velocity points
    down or across the slope, so no sand may appear upslope of the rear margin in the wedge's half (before the
    hold covered faces between moving and resting cells, the flux carried it there), and mass is conserved to
    round-off."""
    dx, nx, ny = 0.01, 60, 20
    t = Terrain.plane(31.4, nx=nx, dx=dx, ny=ny)
    X = np.broadcast_to(t.x, t.shape)
    lane_a = np.arange(ny)[:, None] < ny // 2
    foot, rear = 0.50, 0.40
    wedge = np.clip(0.15 * (X - rear), 0.0, None) * (X < foot) * lane_a
    walls = lane_a & (X > foot) & (X < foot + dx)
    walls |= (np.arange(ny)[:, None] == ny // 2) & (X < rear)                  # the divider
    layer = np.where(~lane_a & ~walls & (X > 0.05) & (X < 0.25), 0.003, 0.0)
    sc = Scene(t, wedge + layer, walls=walls, boundary={"x_hi": "open"})
    times = tuple(np.arange(0.1, 2.0, 0.1))
    r = simulate(sc, Material(phi_bed=29.0, phi_int=40.0), 2.0, stop_at_rest=False, save_times=times)
    upslope = lane_a & (X < rear)
    assert r.snapshots.shape[0] == len(times)
    for snap in r.snapshots:
        assert np.all(snap[upslope] == 0.0)
    assert np.all(r.depth[upslope] == 0.0)
    assert r.mass_outflow > 0.5 * r.mass_initial * layer.sum() / (wedge + layer).sum()   # the layer did pass
    assert r.mass_error < 1e-12
