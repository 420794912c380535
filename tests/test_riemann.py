"""Pointwise kernels: Table-1 coefficients, consistency, mirror symmetry, and numba == NumPy twin."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver import Material
from solver import reference as ref
from solver.riemann import hllc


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
