"""Property tests on random scenes, materials and states (hypothesis): what must hold for every legal input.

* Positivity and conservation: on a rough random DEM in a closed box, whatever the material (each rheology, each
  earth-pressure mode, any λ0, a Voellmy ξ) and scheme, depths stay finite and >= 0 and the volume is conserved to
  round-off; with open edges and NODATA sinks, initial = final + outflow.
* Mirror symmetry: a scene symmetric about y = 0 gives a result symmetric about it.
* Static piles: a uniform layer on a plane flatter than its friction angle stays at rest, bit for bit.
* The stopping impulse slows a flow and never reverses it, whatever the resistance, drag and time step.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver import Material, Scene, Terrain, simulate
from solver.sources import stopping_impulse

SETTINGS = dict(max_examples=25, deadline=None)


def _material(draw_rheology, phi_bed, lam0, mode, xi):
    if draw_rheology == "mixture":
        return Material(phi_bed=phi_bed, phi_int=min(89.0, phi_bed + 10.0), lambda0=lam0, earth_pressure=mode)
    return Material(phi_bed=phi_bed, lambda0=lam0, rheology=draw_rheology, xi=xi)


def _rough_dem(seed, ny, nx, relief, holes):
    rng = np.random.default_rng(seed)
    z = np.linspace(0.0, -0.6 * nx, nx)[None, :] + relief * rng.normal(size=(ny, nx))
    z[rng.uniform(size=z.shape) < 0.05] += 3.0 * relief          # cliffs and pits
    if holes:
        z[rng.uniform(size=z.shape) < 0.08] = np.nan
    return Terrain.from_dem(z, dx=1.0, nodata=holes)


@settings(**SETTINGS)
@given(seed=st.integers(0, 2 ** 31), ny=st.integers(1, 9), nx=st.integers(4, 14), relief=st.floats(0.0, 1.5),
       rheology=st.sampled_from(["mixture", "coulomb", "voellmy"]), phi_bed=st.floats(5.0, 60.0),
       lam0=st.sampled_from([0.0, 0.5, 0.95, 1.0]), mode=st.sampled_from(["switching", "isotropic", "active"]),
       xi=st.floats(10.0, 1e4), order=st.sampled_from([1, 2]), open_edges=st.booleans(), holes=st.booleans(),
       depth=st.sampled_from([1e-6, 1e-2, 1.0, 20.0]))
def test_depths_stay_positive_and_volume_is_conserved(seed, ny, nx, relief, rheology, phi_bed, lam0, mode, xi,
                                                      order, open_edges, holes, depth):
    t = _rough_dem(seed, ny, nx, relief, holes)
    rng = np.random.default_rng(seed + 1)
    h0 = depth * rng.uniform(0.0, 1.0, t.shape) * (rng.uniform(size=t.shape) < 0.6) * t.valid_mask
    if not h0.any():
        h0[np.unravel_index(np.argmax(t.valid_mask), t.shape)] = depth
    mat = _material(rheology, phi_bed, lam0, mode, xi)
    sc = Scene(t, h0, boundary="open" if open_edges else "wall")
    r = simulate(sc, mat, 2.0, order=order, max_steps=300)
    assert np.all(np.isfinite(r.depth)) and r.depth.min() >= 0.0
    assert np.all(np.isfinite(r.u)) and np.all(np.isfinite(r.v))
    assert r.mass_error < 1e-12
    if not open_edges and not holes:
        assert r.mass_outflow == 0.0
    assert np.all(r.depth[~t.valid_mask] == 0.0)


@settings(**SETTINGS)
@given(seed=st.integers(0, 2 ** 31), half=st.integers(1, 5), nx=st.integers(4, 12), relief=st.floats(0.0, 1.0),
       rheology=st.sampled_from(["mixture", "coulomb", "voellmy"]), phi_bed=st.floats(5.0, 40.0),
       order=st.sampled_from([1, 2]))
def test_a_scene_symmetric_about_the_axis_flows_symmetrically(seed, half, nx, relief, rheology, phi_bed, order):
    rng = np.random.default_rng(seed)
    top = np.linspace(0.0, -0.7 * nx, nx)[None, :] + relief * rng.normal(size=(half, nx))
    z = np.vstack([top, top[::-1]])                     # row j and row 2 half - 1 - j are mirror images
    t = Terrain.from_dem(z, dx=1.0)
    h = rng.uniform(0.0, 1.0, (half, nx)) * (rng.uniform(size=(half, nx)) < 0.5)
    h0 = np.vstack([h, h[::-1]])
    if not h0.any():
        h0[:, 0] = 1.0
    r = simulate(Scene(t, h0), _material(rheology, phi_bed, 0.0, "switching", 500.0), 1.5, order=order,
                 max_steps=200)
    scale = max(r.depth.max(), 1e-300)
    np.testing.assert_allclose(r.depth, r.depth[::-1], rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(r.u, r.u[::-1], rtol=0, atol=1e-8 * max(1.0, np.abs(r.u).max()))
    np.testing.assert_allclose(r.v, -r.v[::-1], rtol=0, atol=1e-8 * max(1.0, np.abs(r.v).max()))


@settings(**SETTINGS)
@given(theta=st.floats(0.0, 50.0), margin=st.floats(0.5, 20.0), depth=st.floats(1e-4, 30.0),
       ny=st.integers(1, 6), nx=st.integers(3, 12), rheology=st.sampled_from(["mixture", "coulomb", "voellmy"]),
       order=st.sampled_from([1, 2]))
def test_a_uniform_layer_on_a_plane_flatter_than_its_friction_stays_at_rest(theta, margin, depth, ny, nx, rheology,
                                                                              order):
    phi = min(theta + margin, 89.0)
    t = Terrain.plane(theta, nx=nx, ny=ny, dx=0.5)
    h0 = np.full(t.shape, depth)
    mat = _material(rheology, phi, 0.0, "switching", 500.0)
    r = simulate(Scene(t, h0), mat, 1.0, order=order, stop_at_rest=False, max_steps=400)
    assert np.all(r.u == 0.0) and np.all(r.v == 0.0)
    # wall to wall: before walls carried no mass by construction, the mirror state's round-off moved an ulp of
    # depth through them in the first step (found by this test)
    np.testing.assert_array_equal(r.depth, h0)
    rest = simulate(Scene(t, h0), mat, 1.0, order=order)
    assert rest.stop_reason == "at_rest" and rest.steps <= 2


@given(mx=st.floats(-1e3, 1e3), my=st.floats(-1e3, 1e3), dt=st.floats(0.0, 10.0), res=st.floats(0.0, 1e4),
       drag=st.floats(0.0, 1e6), quad=st.floats(0.0, 1e6))
def test_the_stopping_impulse_never_reverses_a_flow(mx, my, dt, res, drag, quad):
    m = math.hypot(mx, my)
    nx_, ny_ = stopping_impulse(mx, my, m, dt, res, drag, quad)
    assert nx_ * mx >= 0.0 and ny_ * my >= 0.0                        # no component changes sign
    assert math.hypot(nx_, ny_) <= m * (1.0 + 1e-15)                    # and the speed never grows
    if m > 0.0 and math.hypot(nx_, ny_) > 0.0:                          # the direction is kept
        assert abs(nx_ * my - ny_ * mx) <= 1e-12 * m * m


def test_a_bad_property_input_is_still_refused():
    with pytest.raises(ValueError, match="phi_bed must not exceed phi_int"):
        Material(phi_bed=60.0, phi_int=50.0)
