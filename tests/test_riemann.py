"""Pointwise kernels: Table-1 coefficients, consistency, mirror symmetry, and numba == NumPy twin."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from studies.exact_solutions import G, shock_speeds
from solver import Material
from solver import reference as ref
from solver.riemann import hllc, hllc_select, hllc_wet


@pytest.mark.parametrize("phi_int, phi_bed, k_act, k_pass", [(40, 29, 0.7635, 4.0528), (42, 28, 0.6659, 4.5770)])
def test_earth_pressure_table1(phi_int, phi_bed, k_act, k_pass):
    ka, kp = Material(phi_bed=phi_bed, phi_int=phi_int).k_act_pass
    assert ka == pytest.approx(k_act, abs=5e-4) and kp == pytest.approx(k_pass, abs=5e-4)


def test_earth_pressure_rankine_limit():
    # with a frictionless bed the coefficients are Rankine's (1 -/+ sin phi) / (1 +/- sin phi)
    s = math.sin(math.radians(35))
    ka, kp = Material(phi_bed=0.0, phi_int=35).k_act_pass
    assert ka == pytest.approx((1 - s) / (1 + s), rel=1e-12) and kp == pytest.approx((1 + s) / (1 - s), rel=1e-12)


depth = st.one_of(st.just(0.0), st.floats(1e-4, 5.0))
vel = st.floats(-10.0, 10.0)
lam = st.floats(0.0, 1.0)
kg = st.floats(0.5, 50.0)


@settings(max_examples=300, deadline=None)
@given(depth, vel, vel, lam, kg, depth, vel, vel, lam, kg)
def test_numba_hllc_equals_numpy_twin(hL, uL, vL, lL, kL, hR, uR, vR, lR, kR):
    a = hllc(hL, uL, vL, lL, kL, hR, uR, vR, lR, kR, 1e-8)
    b = ref.hllc(hL, uL, vL, lL, kL, hR, uR, vR, lR, kR, 1e-8)
    np.testing.assert_allclose(a, [float(x) for x in b], rtol=1e-12, atol=1e-14)


@settings(max_examples=200, deadline=None)
@given(st.floats(1e-3, 5.0), vel, vel, lam, kg)
def test_consistency_equal_states_give_physical_flux(h, u, v, l, k):
    fh, fn, ft, fl, s = hllc(h, u, v, l, k, h, u, v, l, k, 1e-8)
    np.testing.assert_allclose([fh, fn, ft, fl], [h * u, h * u * u + 0.5 * k * h * h, h * u * v, h * u * l],
                               rtol=1e-12, atol=1e-13)
    assert s == pytest.approx(abs(u) + math.sqrt(k * h), rel=1e-12)


@settings(max_examples=200, deadline=None)
@given(depth, vel, vel, lam, kg, depth, vel, vel, lam, kg)
def test_mirror_symmetry(hL, uL, vL, lL, kL, hR, uR, vR, lR, kR):
    a = hllc(hL, uL, vL, lL, kL, hR, uR, vR, lR, kR, 1e-8)
    b = hllc(hR, -uR, vR, lR, kR, hL, -uL, vL, lL, kL, 1e-8)
    # reflecting x -> -x negates mass, tangential and tracer fluxes and keeps the normal momentum flux
    np.testing.assert_allclose([a[0], a[1], a[2], a[3], a[4]], [-b[0], b[1], -b[2], -b[3], b[4]],
                               rtol=1e-10, atol=1e-12)


def test_dry_front_moves_with_riemann_invariant():
    h, u, k = 0.5, 1.0, 9.81
    c = math.sqrt(k * h)
    *_, s = hllc(h, u, 0.0, 0.0, k, 0.0, 0.0, 0.0, 0.0, k, 1e-8)
    assert s == pytest.approx(u + 2 * c, rel=1e-14)
    *_, s = hllc(0.0, 0.0, 0.0, 0.0, k, h, -u, 0.0, 0.0, k, 1e-8)
    assert s == pytest.approx(u + 2 * c, rel=1e-14)
    assert hllc(0.0, 0.0, 0.0, 0.0, k, 0.0, 0.0, 0.0, 0.0, k, 1e-8) == (0.0, 0.0, 0.0, 0.0, 0.0)


@settings(max_examples=300, deadline=None)
@given(st.floats(1e-7, 1.0), st.floats(1e-7, 1.0), st.floats(-5.0, 5.0), st.floats(-10.0, 10.0))
def test_wave_speeds_bound_the_exact_waves_by_the_physical_speeds(hL, hR, uR, jump):
    """The fastest wave speed of a face between two wet states, thin films included, is never slower than the
    exact solution's (the time step it sets is stable) and never faster than the fluid's own speeds allow:
    ``max(|v_L| + 2 c_L, |v_R| + 2 c_R)``, the front of either state into a dry bed."""
    uL = uR + jump
    cL, cR = math.sqrt(G * hL), math.sqrt(G * hR)
    assume(2.0 * (cL + cR) > uR - uL)       # no vacuum between the states
    sL, sR = shock_speeds(hL, uL, hR, uR)
    *_, s = hllc(hL, uL, 0.0, 0.0, G, hR, uR, 0.0, 0.0, G, 1e-9)
    assert s >= max(abs(sL), abs(sR)) * (1.0 - 1e-9)
    assert s <= max(abs(uL) + 2.0 * cL, abs(uR) + 2.0 * cR) * (1.0 + 1e-12)


@pytest.mark.parametrize("hL, uL, hR, uR, fastest", [(4e-6, 2.6, 1e-6, 0.0, 2.62), (1.0, 0.0, 1e-7, 0.0, 6.27)])
def test_thin_film_waves_move_at_the_fluid_speeds(hL, uL, hR, uR, fastest):
    """Films colliding at 2.6 m/s (exact shocks at 1.7 m/s) and a dam break onto a film of 0.1 micrometre (exact
    front 6.1 m/s): the two-rarefaction speeds alone were 47 and 1770 m/s."""
    *_, s = hllc(hL, uL, 0.0, 0.0, G, hR, uR, 0.0, 0.0, G, 1e-9)
    assert max(abs(x) for x in shock_speeds(hL, uL, hR, uR)) <= s <= fastest


def test_select_form_equals_hllc_on_thin_films():
    rng = np.random.default_rng(0)
    for _ in range(500):
        hL, hR = 10.0 ** rng.uniform(-8, 0, 2) * (rng.uniform(size=2) > 0.1)
        uL, uR, vL, vR = rng.normal(0, 3, 4)
        lL, lR = rng.uniform(0, 1, 2)
        kL, kR = rng.uniform(0.5, 40, 2)
        a = hllc(hL, uL, vL, lL, kL, hR, uR, vR, lR, kR, 1e-9)
        def prim(h, k):
            w = h if h > 1e-9 else 0.0
            return math.sqrt(k * w), 0.5 * k * w * w, 1.0 / (h if h > 1e-9 else 1.0)
        b = hllc_select(hL, uL, vL, lL, kL, *prim(hL, kL), hR, uR, vR, lR, kR, *prim(hR, kR), 1e-9)
        np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-14 * max(1.0, abs(a[1])))


def test_wet_form_is_the_select_form_between_wet_sides_bit_for_bit():
    """The row sweep's moving faces take hllc_wet, the others hllc_select; a moving grid's results must not
    depend on which chunk a face fell in, so the two agree to the last bit wherever both sides are wet: random
    pairs from films of 1e-8 m to depths of 3 m, at rest or moving either way at up to about 10 m/s."""
    rng = np.random.default_rng(3)
    for _ in range(3000):
        hL, hR = 10.0 ** rng.uniform(-8, 0.5, 2)
        uL, uR, vL, vR = rng.normal(0, 3, 4) * (rng.uniform(size=4) > 0.1)
        lL, lR = rng.uniform(0, 1, 2)
        kL, kR = rng.uniform(0.5, 40, 2)
        sides = (hL, uL, vL, lL, kL, math.sqrt(kL * hL), 0.5 * kL * hL * hL, 1.0 / hL,
                 hR, uR, vR, lR, kR, math.sqrt(kR * hR), 0.5 * kR * hR * hR, 1.0 / hR)
        a = hllc_wet(*sides)
        b = hllc_select(*sides, 1e-9)
        assert np.array_equal(np.array(a).view(np.int64), np.array(b).view(np.int64)), (sides, a, b)
        np.testing.assert_allclose(a, hllc(hL, uL, vL, lL, kL, hR, uR, vR, lR, kR, 1e-9), rtol=1e-10,
                                   atol=1e-14 * max(1.0, abs(a[1])))


@settings(max_examples=300, deadline=None)
@given(st.floats(1e-6, 5.0), vel, vel, lam, kg, st.booleans())
def test_a_dry_neighbour_receives_material_moving_within_the_fan(h, u, v, l, k, left_dry):
    """Next to a dry cell, the momentum the flux carries per unit of mass is a velocity inside the wave fan,
    between the dry front ``u -/+ 2c`` and the wet side's other wave ``u +/- c``; tangential velocity and lambda
    are the wet side's."""
    c = math.sqrt(k * h)
    if left_dry:
        fh, fn, ft, fl, s = hllc(0.0, 0.0, 0.0, 0.0, k, h, u, v, l, k, 1e-8)
        lo, hi = u - 2.0 * c, u + c
    else:
        fh, fn, ft, fl, s = hllc(h, u, v, l, k, 0.0, 0.0, 0.0, 0.0, k, 1e-8)
        lo, hi = u - c, u + 2.0 * c
    if fh != 0.0 and (lo < 0.0 < hi):
        assert lo - 1e-9 <= fn / fh <= hi + 1e-9
        assert ft == pytest.approx(fh * v, rel=1e-12) and fl == pytest.approx(fh * l, rel=1e-12)
