"""Convergence to exact solutions: Ritter, Mangeney et al. (2000), the Savage-Hutter parabolic cap."""

import numpy as np
import pytest

from studies.exact_solutions import (cell_average, mangeney, mangeney_front, observed_orders, parabolic_cap, rel_l1,
                                     ritter)
from solver import Material, Scene, Terrain, simulate

RES = (200, 400, 800)


def ritter_error(n, order):
    """SWASHES Ritter case: L = 10 m, dam at 5 m, h_l = 5 mm, T = 6 s; lambda = 1 (shallow water)."""
    t = Terrain.plane(0.0, nx=n, dx=10.0 / n)
    r = simulate(Scene(t, np.where(t.x < 5.0, 0.005, 0.0)[None, :]), Material(phi_bed=0.0, phi_int=30.0, lambda0=1.0),
                 t_end=6.0, order=order, stop_at_rest=False)
    assert r.mass_error < 1e-13 and r.depth.min() >= 0.0
    return rel_l1(r.depth[0], cell_average(lambda x: ritter(x, 6.0, 5.0, 0.005, 9.81), t.x, t.dx))


def test_ritter_first_order_error_and_order():
    e = [ritter_error(n, 1) for n in RES]
    p = observed_orders(e)
    assert 1e-3 < e[1] < 1.5e-2, e          # verification notes: about 7e-3 at N = 400
    assert np.all((p >= 0.6) & (p <= 1.1)), p


def test_ritter_second_order_more_accurate_and_faster_converging():
    e1 = [ritter_error(n, 1) for n in RES]
    e2 = [ritter_error(n, 2) for n in RES]
    assert all(b < 0.6 * a for a, b in zip(e1, e2)), (e1, e2)
    assert observed_orders(e2).min() > observed_orders(e1).max()


def mangeney_error(n, order, mode):
    """theta = 30 deg, delta = 20 deg, h0 = 1 m, t = 2 s.  The reservoir is finite (its upslope end empties), so
    the comparison window starts at x = -15 m, beyond the reach of the upslope wall by t = 2 s."""
    t = Terrain.plane(30.0, nx=n, dx=60.0 / n, x_min=-30.0)
    mat = Material(phi_bed=20.0, phi_int=30.0, earth_pressure=mode)
    K = {"active": mat.k_act_pass[0], "isotropic": 1.0}[mode]
    r = simulate(Scene(t, np.where(t.x < 0.0, 1.0, 0.0)[None, :], boundary="open"), mat, t_end=2.0, order=order,
                 stop_at_rest=False)
    ex = cell_average(lambda x: mangeney(x, 2.0, 0.0, 1.0, 30.0, 20.0, K), t.x, t.dx)
    w = t.x > -15.0
    return rel_l1(r.depth[0][w], ex[w])


@pytest.mark.parametrize("mode", ["active", "isotropic"])
def test_mangeney_rough_incline(mode):
    e = [mangeney_error(n, 1, mode) for n in RES]
    p = observed_orders(e)
    assert e[1] < 1.5e-2 and np.all((p >= 0.6) & (p <= 1.1)), (e, p)
    assert mangeney_error(400, 2, mode) < 0.6 * e[1]


def test_mangeney_with_switching_k_lies_between_the_fixed_k_fronts():
    """With the paper's instantaneous k switch, the reservoir (div v = 0) keeps k = 1 and the fan is active, so the
    front must lie between the exact fronts for K = k_act and K = 1 (both exact solutions of the same equations
    with fixed K)."""
    n = 800
    t = Terrain.plane(30.0, nx=n, dx=60.0 / n, x_min=-30.0)
    mat = Material(phi_bed=20.0, phi_int=30.0, k_strain=0.0)
    r = simulate(Scene(t, np.where(t.x < 0.0, 1.0, 0.0)[None, :], boundary="open"), mat, 2.0, stop_at_rest=False)
    front = t.x[np.flatnonzero(r.depth[0] > 1e-6)[-1]]
    lo = mangeney_front(2.0, 1.0, 30.0, 20.0, mat.k_act_pass[0])
    hi = mangeney_front(2.0, 1.0, 30.0, 20.0, 1.0)
    assert lo < front < hi, (lo, front, hi)


def cap_error(n, order):
    """H = 0.1 m, L = 1 m on a 40 deg plane, delta = 30 deg, K = 1, t = 1.5 s, domain [-3, 8] m."""
    t = Terrain.plane(40.0, nx=n, dx=11.0 / n, x_min=-3.0)
    mat = Material(phi_bed=30.0, phi_int=30.0, earth_pressure="isotropic")
    h0 = cell_average(lambda x: parabolic_cap(x, 0.0, 0.1, 1.0, 40.0, 30.0, 1.0), t.x, t.dx)
    r = simulate(Scene(t, h0[None, :]), mat, t_end=1.5, order=order, stop_at_rest=False)
    return rel_l1(r.depth[0], cell_average(lambda x: parabolic_cap(x, 1.5, 0.1, 1.0, 40.0, 30.0, 1.0), t.x, t.dx))


def test_parabolic_cap():
    e = [cap_error(n, 1) for n in RES]
    p = observed_orders(e)
    assert e[-1] < 2e-2 and np.all((p >= 0.7) & (p <= 1.2)), (e, p)
    e2 = [cap_error(n, 2) for n in RES]
    assert all(b < a for a, b in zip(e, e2)) and observed_orders(e2).min() >= 0.9, e2
