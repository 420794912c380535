"""The first-order row sweep equals the passes of solver.sweep (and so the NumPy twin) on random states.

Two independent implementations of the same step: the passes store every flux, the row sweep keeps rings of rows
in flat scratch blocks over strips of columns.  They must agree to rounding on every cell, for every kind of face
(walls, open edges, faces held at rest, dry fronts), with pore-pressure transport, with k relaxing by strain,
across strip boundaries and across the row blocks of several threads.
"""

import dataclasses

import numba
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from test_twin import _random_case

from solver.plan import make_plan
from solver.row_sweep import TW
from solver.simulation import _advance, _fluxes, _step_rows
from solver.state import HL
from solver.sweep import NSTAT, ST_CHANGED, ST_CLIPPED, ST_HMIN, ST_IHI, ST_ILO, ST_MOVING


def _both(sc, mat, tracer=False, dt_prev=0.0, threads=1):
    """One first-order step by the passes and by the row sweep from the same state; returns both plans, dt and
    the two rates."""
    ny, nx = sc.depth.shape
    box = (0, ny, 0, nx)
    plans = []
    for _ in range(2):
        p = make_plan(sc, mat, 1, None)
        p.tracer = tracer
        p.dt_prev = dt_prev
        if tracer:
            p.lam[:] = np.random.default_rng(1).uniform(0.0, 0.9, size=p.lam.shape)
            p.q[HL] = p.q[0] * p.lam
        plans.append(p)
    a, b = plans
    rate_a = _fluxes(a, a.q, box, 1)
    dt = 0.8 / rate_a if rate_a > 0.0 else 0.0
    _advance(a, box, 1, dt, True)
    old = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        _, _, rate_b = _step_rows(b, box, dt)
    finally:
        numba.set_num_threads(old)
    return a, b, dt, rate_a, rate_b


def _assert_same(a, b, rate_a, rate_b, fields=3):
    assert rate_b == pytest.approx(rate_a, rel=1e-12)
    scale = max(1e-12, np.abs(a.qn[:fields]).max())
    np.testing.assert_allclose(b.qn[:fields], a.qn[:fields], rtol=0, atol=1e-12 * scale)
    sa, sb = a.stats[:, :NSTAT], b.stats[:, :NSTAT]
    np.testing.assert_array_equal(sb[:, ST_HMIN] >= 0.0, sa[:, ST_HMIN] >= 0.0)   # walls count in b's minimum
    for col in (ST_MOVING, ST_CHANGED, ST_IHI):
        np.testing.assert_array_equal(sb[:, col], sa[:, col])
    rows = sa[:, ST_IHI] >= 0
    np.testing.assert_array_equal(sb[rows, ST_ILO], sa[rows, ST_ILO])
    np.testing.assert_allclose(sb[:, ST_CLIPPED], sa[:, ST_CLIPPED], rtol=1e-12, atol=1e-300)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 9), st.integers(2, 11),
       st.sampled_from(["switching", "active", "passive", "isotropic"]), st.booleans())
def test_row_sweep_equals_passes(seed, ny, nx, mode, tracer):
    sc, mat = _random_case(seed, ny, nx, mode)
    a, b, dt, rate_a, rate_b = _both(sc, mat, tracer=tracer)
    assume(rate_a > 0.0)
    _assert_same(a, b, rate_a, rate_b, fields=4 if tracer else 3)


@pytest.mark.parametrize("threads", [1, 2])
def test_row_sweep_across_strips_and_threads(threads):
    """A grid three strips wide and 13 rows deep, split into row blocks when two threads run."""
    sc, mat = _random_case(7, 13, 2 * TW + 37, "switching")
    a, b, dt, rate_a, rate_b = _both(sc, mat, threads=threads)
    _assert_same(a, b, rate_a, rate_b)


def test_row_sweep_k_strain():
    """k relaxing with strain reads the previous step's k and the previous dt, as the passes do."""
    sc, mat0 = _random_case(3, 6, 40, "switching")
    mat = dataclasses.replace(mat0, k_strain=0.05)
    a, b, dt, rate_a, rate_b = _both(sc, mat, dt_prev=2e-3)
    _assert_same(a, b, rate_a, rate_b)
    np.testing.assert_allclose(b.kap_next, a.kap, rtol=1e-12)
    assert np.any((a.kap != 1.0) & (a.kap != a.k_act) & (a.kap != a.k_pass))   # relaxation did something
