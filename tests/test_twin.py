"""The numba step equals its slow NumPy twin on random valid states, walls, open edges and rough DEMs."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from solver import Material, Scene, Terrain
from solver import reference as ref
from solver.plan import make_plan
from solver.simulation import _advance, _fluxes


def _random_case(seed, ny, nx, mode):
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(ny, nx)) * 0.03 + np.linspace(0.0, -0.4, nx)[None, :] + np.linspace(0, 0.1, ny)[:, None]
    t = Terrain.from_dem(z, dx=0.1)
    h = rng.uniform(0.0, 0.1, size=(ny, nx))
    h[rng.uniform(size=h.shape) < 0.3] = 0.0
    walls = rng.uniform(size=(ny, nx)) < 0.1
    h[walls] = 0.0
    u, v = rng.normal(size=(ny, nx)), rng.normal(size=(ny, nx))
    at_rest = rng.uniform(size=(ny, nx)) < 0.5
    u[at_rest] = 0.0
    v[at_rest] = 0.0
    edges = {e: ("open" if rng.uniform() < 0.5 else "wall") for e in ("x_lo", "x_hi", "y_lo", "y_hi")}
    sc = Scene(t, h, walls=walls, boundary=edges, velocity=(u, v))
    mat = Material(phi_bed=rng.uniform(5, 30), phi_int=35.0, lambda0=rng.uniform(0, 0.9), viscosity=0.1,
                   fluid_fraction=0.4, rho=2000.0, rho_f=1000.0, earth_pressure=mode)
    return sc, mat


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 9), st.integers(2, 11),
       st.sampled_from(["switching", "active", "passive", "isotropic"]))
def test_first_order_step_equals_numpy_twin(seed, ny, nx, mode):
    sc, mat = _random_case(seed, ny, nx, mode)
    p = make_plan(sc, mat, 1, None)
    box = (0, ny, 0, nx)
    rate = _fluxes(p, p.q, box, 1)
    assume(rate > 0.0)     # nothing to do on an all-dry grid
    dt = 0.8 / rate
    _advance(p, box, 1, dt, True)
    q_ref, dt_ref = ref.step(p.q, p.aux, p.fx, p.fy, sc.walls, p.lam, (p.k_act, p.k_pass), p.mode, p.tanphi,
                             p.sin_phi_int, p.visc, p.h_dry, p.open_x, p.open_y, cfl=0.8, curvature=p.curvature,
                             transverse=p.transverse)
    assert dt == pytest.approx(dt_ref, rel=1e-12)
    scale = max(1e-12, np.abs(q_ref[:3]).max())
    np.testing.assert_allclose(p.qn[:3], q_ref[:3], rtol=0, atol=1e-12 * scale)
