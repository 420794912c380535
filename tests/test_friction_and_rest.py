"""Coulomb friction: exact stopping, no reversal, and deposits that stay bit-for-bit at rest."""

import math

import numpy as np
import pytest

from solver import Material, Scene, Terrain, simulate

G = 9.81


def decel(theta, phi, lam=0.0):
    th = math.radians(theta)
    return G * (math.sin(th) - (1 - lam) * math.tan(math.radians(phi)) * math.cos(th))


@pytest.mark.parametrize("lam", [0.0, 0.5])
def test_uniform_layer_decelerates_and_stops_at_elementary_time(lam):
    theta, phi, u0 = 20.0, 29.0, 2.0
    a = decel(theta, phi, lam)
    if a >= 0:
        theta = 10.0
        a = decel(theta, phi, lam)
    ts = u0 / -a
    t = Terrain.plane(theta, nx=500, dx=0.02)
    sc = Scene(t, np.full((1, 500), 0.01), boundary="open", velocity=(u0, 0.0))
    times = [0.25 * ts, 0.5 * ts, 0.9 * ts, 1.05 * ts, 2.0 * ts]
    r = simulate(sc, Material(phi_bed=phi, phi_int=35.0, lambda0=lam), t_end=3 * ts, save_times=times,
                 stop_at_rest=False)
    far = t.x > 6.0      # beyond anything the upslope edge can reach by 3 ts
    for tk in times[:3]:
        rk = simulate(sc, Material(phi_bed=phi, phi_int=35.0, lambda0=lam), t_end=tk, stop_at_rest=False)
        np.testing.assert_allclose(rk.u[0, far], u0 + a * tk, rtol=1e-10)
        assert np.all(rk.depth[0, far] == 0.01)
    rs = simulate(sc, Material(phi_bed=phi, phi_int=35.0, lambda0=lam), t_end=1.05 * ts, stop_at_rest=False)
    assert np.all(rs.u[0, far] == 0.0)                      # stopped within the step that crossed ts
    assert np.all(r.u[0, far] == 0.0) and np.all(r.depth[0, far] == 0.01)   # and never reversed


def test_sliding_mass_stops_at_elementary_distance():
    theta, phi, u0 = 20.0, 29.0, 2.0
    a = decel(theta, phi)
    t = Terrain.plane(theta, nx=1000, dx=0.005)
    h = np.where((t.x > 0.5) & (t.x < 1.5), 0.003, 0.0)[None, :]
    r = simulate(Scene(t, h, velocity=(u0, 0.0)), Material(phi_bed=phi, phi_int=35.0), t_end=5.0)
    assert r.stop_reason == "at_rest"
    moved = (r.depth[0] * t.x).sum() / r.depth[0].sum() - 1.0
    # a thin slab spreads a little under its own pressure; its centroid still obeys the block law closely
    assert moved == pytest.approx(u0 ** 2 / (2 * -a), rel=0.02)
    assert u0 / -a <= r.time <= 1.3 * u0 / -a


def trapezoid(x, x0, h0, front, rear, top):
    """Bed-normal thickness of a trapezoidal pile: rear taper, flat top of length ``top``, front taper."""
    up = h0 - rear * (x0 - x)
    down = h0 - front * (x - x0 - top)
    return np.clip(np.minimum(np.minimum(up, down), h0), 0.0, None)


@pytest.mark.parametrize("n", [100, 200, 400, 800])
@pytest.mark.parametrize("order, split", [(1, False), (2, False), (2, True)])
def test_pile_gentler_than_friction_stays_bit_for_bit(n, order, split):
    """20 deg slope, phi_bed = 29 deg, tapers inside the Coulomb limits for K = k_pass (the plain HLL creeps by
    O(dx) here, see the verification notes)."""
    t = Terrain.plane(20.0, nx=n, dx=5.0 / n)
    h0 = trapezoid(t.x, 2.0, 0.1, front=0.04, rear=0.2, top=0.5)[None, :]
    r = simulate(Scene(t, h0), Material(phi_bed=29.0, phi_int=40.0), t_end=4.0, order=order, split=split, stop_at_rest=False)
    assert np.array_equal(r.depth, h0) and np.all(r.u == 0.0)
    assert r.steps > 90     # a long run: many steps of a scheme that could creep


def test_pile_steeper_than_friction_moves():
    t = Terrain.plane(20.0, nx=200, dx=0.025)
    h0 = trapezoid(t.x, 2.0, 0.1, front=0.5, rear=0.2, top=0.5)[None, :]   # front taper beyond the limit
    r = simulate(Scene(t, h0), Material(phi_bed=29.0, phi_int=40.0), t_end=0.5, stop_at_rest=False)
    assert not np.array_equal(r.depth, h0)


def test_slope_steeper_than_friction_accelerates_uniformly():
    t = Terrain.plane(35.0, nx=300, dx=0.02)
    h0 = np.full((1, 300), 0.01)
    r = simulate(Scene(t, h0, boundary="open"), Material(phi_bed=29.0, phi_int=40.0), t_end=0.5,
                 stop_at_rest=False)
    np.testing.assert_allclose(r.u[0, 200:], decel(35.0, 29.0) * 0.5, rtol=1e-10)


def test_collapse_stops_and_stays():
    """A granular column on a flat rough bed stops ('at_rest' rule) and its deposit is a fixed point."""
    t = Terrain.plane(0.0, nx=300, dx=0.005)
    h0 = np.where(np.abs(t.x - 0.75) < 0.05, 0.05, 0.0)[None, :]
    mat = Material(phi_bed=30.0, phi_int=35.0)
    r = simulate(Scene(t, h0), mat, t_end=5.0)
    assert r.stop_reason == "at_rest" and r.time < 2.0
    r2 = simulate(Scene(t, h0), mat, t_end=r.time + 1.0, stop_at_rest=False)
    assert np.array_equal(r.depth, r2.depth)
    # symmetric release, symmetric deposit; runout wider than the column
    np.testing.assert_allclose(r.depth[0], r.depth[0, ::-1], atol=1e-15)
    assert np.count_nonzero(r.depth > 1e-4) > np.count_nonzero(h0)


def test_sand_column_collapse_stops_with_either_k_and_keeps_its_symmetry():
    """A sand column collapses and stops within a second with the paper's instantaneous k switch and with the
    default mobilisation strain (the static hold of every face that touches resting material removes the creep
    that the switch used to drive); the deposit is symmetric, and a huge mobilisation strain keeps k at its value
    at rest, 1."""
    n, dx = 60, 0.005
    t = Terrain.from_dem(np.zeros((n, n)), dx=dx, x0=-0.15, y0=-0.15)
    X, Y = np.meshgrid(t.x, t.y)
    h0 = np.where((np.abs(X) < 0.03) & (np.abs(Y) < 0.03), 0.03, 0.0)
    sand = dict(phi_bed=29.0, phi_int=40.0)
    for k_strain in (0.0, Material().k_strain):
        r = simulate(Scene(t, h0), Material(**sand, k_strain=k_strain), 4.0)
        assert r.stop_reason in ("at_rest", "deposited") and r.deposition_time < 1.0
        if r.stop_reason == "at_rest":            # a deposit at rest has formed, no later than motion ceased
            assert r.deposition_time <= r.rest_time
        np.testing.assert_allclose(r.depth, r.depth[::-1], atol=1e-12)
        np.testing.assert_allclose(r.depth, r.depth.T, atol=1e-12)
        assert r.mass_error < 1e-12
    iso = simulate(Scene(t, h0), Material(**sand, earth_pressure="isotropic"), 0.1, stop_at_rest=False)
    stiff = simulate(Scene(t, h0), Material(**sand, k_strain=1e5), 0.1, stop_at_rest=False)
    np.testing.assert_allclose(stiff.depth, iso.depth, atol=1e-4 * h0.max())
