"""The avalanche rheologies beside the mixture: plain Coulomb (isotropic Savage-Hutter) and Voellmy.

Truths: a uniform layer on an infinite plane under Voellmy resistance accelerates as
``u(t) = U tanh(t sqrt(a b))`` with ``a = g (sin θ - μ cos θ)``, ``b = g / (ξ h)`` and the terminal speed
``U = sqrt(a / b) = sqrt(ξ h (sin θ - μ cos θ))`` (the ODE ``du/dt = a - b u^2``); under Coulomb alone it accelerates
at ``a``.  A Coulomb material is the mixture with k = 1 and no internal friction terms, whatever phi_int says.
"""

import dataclasses
import math

import numpy as np
import pytest

from solver import Material, Scene, Terrain, simulate
from solver.plan import initial_state, make_setup
from solver.state import MODE_ISOTROPIC, MODE_SWITCHING
from solver.steppers import SecondOrder

THETA, PHI, XI, H0, G = 35.0, 20.0, 500.0, 1.0, 9.81


def uniform_layer(nx=400, dx=1.0):
    t = Terrain.plane(THETA, nx=nx, dx=dx)
    return Scene(t, np.full((1, nx), H0), boundary="open")


def speed_at(result, terrain, x):
    return float(result.u[0, int(np.argmin(np.abs(terrain.x - x)))])


@pytest.mark.parametrize("order", [1, 2])
def test_voellmy_layer_accelerates_to_its_terminal_speed(order):
    """Downstream of the rarefaction from the upper edge the layer is uniform, so its speed is the ODE's.  The
    sources are one first-order split step (in both schemes), so the error halves with the step."""
    a = G * (math.sin(math.radians(THETA)) - math.tan(math.radians(PHI)) * math.cos(math.radians(THETA)))
    b = G / (XI * H0)
    terminal = math.sqrt(a / b)
    for t_end in (2.0, 8.0):
        exact = terminal * math.tanh(t_end * math.sqrt(a * b))
        errors = []
        for dx in (1.0, 0.5):
            sc = uniform_layer(nx=int(400 / dx), dx=dx)
            r = simulate(sc, Material(phi_bed=PHI, rheology="voellmy", xi=XI), t_end, order=order,
                         stop_at_rest=False)
            errors.append(abs(speed_at(r, sc.terrain, 300.0) / exact - 1.0))
            middle = np.abs(sc.terrain.x - 300.0) < 50.0
            np.testing.assert_allclose(r.depth[0, middle], H0, rtol=1e-12)      # still uniform there
        assert errors[0] < 1e-2
        assert 1.8 < errors[0] / errors[1] < 2.2
    assert exact > 0.9 * terminal                                               # the drag did the limiting


def test_coulomb_layer_accelerates_at_gravity_less_friction():
    sc = uniform_layer()
    a = G * (math.sin(math.radians(THETA)) - math.tan(math.radians(PHI)) * math.cos(math.radians(THETA)))
    r = simulate(sc, Material(phi_bed=PHI, rheology="coulomb"), 4.0, stop_at_rest=False)
    assert speed_at(r, sc.terrain, 300.0) == pytest.approx(a * 4.0, rel=1e-12)
    # Voellmy with a very smooth bed tends to Coulomb: (1 - U tanh(t/τ) / (a t)) ~ a b t^2 / 3
    rv = simulate(sc, Material(phi_bed=PHI, rheology="voellmy", xi=1e6), 4.0, stop_at_rest=False)
    b = G / (1e6 * H0)
    assert speed_at(rv, sc.terrain, 300.0) == pytest.approx(a * 4.0 * (1.0 - a * b * 16.0 / 3.0), rel=1e-5)


def test_coulomb_is_the_isotropic_mixture_without_internal_friction():
    """phi_int does not enter a Coulomb run (here 10°, below phi_bed, which the mixture refuses): one row of cells
    (no transverse shear to differ by) runs bit for bit as the isotropic mixture with phi_int = phi_bed."""
    t = Terrain.profile((40.0, 0.0), breaks=(6.0,), radii=(2.0,), nx=240, dx=0.05)
    h0 = np.where((t.x > 1.0) & (t.x < 2.0), 0.3, 0.0)[None, :]
    sc = Scene(t, h0)
    coulomb = simulate(sc, Material(phi_bed=30.0, phi_int=10.0, rheology="coulomb"), 3.0)
    mixture = simulate(sc, Material(phi_bed=30.0, phi_int=30.0, earth_pressure="isotropic"), 3.0)
    assert coulomb.steps == mixture.steps
    np.testing.assert_array_equal(coulomb.depth, mixture.depth)
    switching = simulate(sc, Material(phi_bed=30.0, phi_int=40.0), 3.0)
    assert not np.array_equal(switching.depth, coulomb.depth)    # the mixture's lateral stress does act


def test_coulomb_and_voellmy_switch_off_the_internal_friction_terms():
    t = Terrain.plane(30.0, nx=20, ny=10, dx=0.5)
    sc = Scene(t, np.full(t.shape, 0.5))
    for rheology in ("coulomb", "voellmy"):
        s = make_setup(sc, Material(phi_bed=25.0, phi_int=26.0, rheology=rheology))
        assert (s.k_act, s.k_pass, s.transverse) == (1.0, 1.0, False)
        assert s.turb == (G / 4000.0 if rheology == "voellmy" else 0.0)
    s = make_setup(sc, Material(phi_bed=25.0, phi_int=26.0))
    assert s.transverse and s.k_pass > 1.0 and s.turb == 0.0


def test_bad_rheology_parameters_are_refused_by_name():
    with pytest.raises(ValueError, match="phi_bed must not exceed phi_int"):
        Material(phi_bed=40.0, phi_int=30.0)
    Material(phi_bed=40.0, phi_int=30.0, rheology="coulomb")          # phi_int does not apply
    with pytest.raises(ValueError, match="xi must lie in"):
        Material(rheology="voellmy", xi=0.0)
    with pytest.raises(ValueError, match="rheology must be one of"):
        Material(rheology="bingham")
    with pytest.raises(ValueError, match="earth_pressure = 'passive' needs rheology = 'mixture'"):
        Material(rheology="voellmy", earth_pressure="passive")


@pytest.mark.parametrize("split", [False, True])
def test_a_mixture_fluidized_throughout_runs_as_plain_shallow_water(split):
    """At λ = 1 the wave coefficient ``((1 - λ) k + λ) g_z`` is g_z whatever k is, and transverse shear, which
    scales with the gradient of ``(1 - λ) g_z h``, is zero.  So the setup that :func:`solver.simulate` makes when λ
    stays 1 (``lam_fixed``: k = 1 by the isotropic mode, no transverse shear) steps bit for bit as the one with
    switching k and transverse shear, on a bumpy bed where k switches; with λ0 below 1 both stay on."""
    rng = np.random.default_rng(3)
    z = np.linspace(0.0, -1.0, 30)[None, :] + 0.05 * rng.normal(size=(24, 30))
    t = Terrain.from_dem(z, dx=0.1)
    yy, xx = np.meshgrid(t.y, t.x, indexing="ij")
    sc = Scene(t, np.where(np.hypot(xx - 1.0, yy - 1.2) < 0.5, 0.2, 0.0))
    mat = Material(phi_bed=20.0, phi_int=35.0, lambda0=1.0)
    full = make_setup(sc, mat, 2, split=split)
    fast = make_setup(sc, mat, 2, split=split, lam_fixed=True)
    assert (full.mode, full.transverse) == (MODE_SWITCHING, True)
    assert (fast.mode, fast.transverse) == (MODE_ISOTROPIC, False)
    runs = []
    for setup in (full, fast):
        state = initial_state(sc, mat, setup)
        stepper = SecondOrder(setup, state)
        box = (0, t.shape[0], 0, t.shape[1])
        for _ in range(40):
            stepper.step(box, 1.0)
        runs.append((state.q.copy(), state.kap.copy()))
    k = runs[0][1]
    assert (k < 0.9).any() and (k > 1.1).any()      # in the full run k did switch, to active and to passive
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    partly = make_setup(sc, dataclasses.replace(mat, lambda0=0.9), 2, split=split, lam_fixed=True)
    assert (partly.mode, partly.transverse) == (MODE_SWITCHING, True)


@pytest.mark.parametrize("order,split", [(1, False), (2, False), (2, True)])
def test_a_resting_streak_between_faster_ones_is_not_held_back_by_transverse_shear(order, split):
    """Streaks along a 35 deg plane (phi_bed 29 deg), every other row at rest between two moving ones of other
    depths and speeds.  Gravity along the bed exceeds the basal friction by ``g (sin 35 - cos 35 tan 29) = 1.2
    m/s^2`` and the plane is uniform along the streaks, so no pressure gradient acts along them.  What else
    could hold a resting streak is transverse shear, and the streaks beside it are faster on both sides: its
    two bed-normal faces are sheared opposite ways, the velocity has a minimum there and du/dy no sign, the
    shear stress on either face could only drag it forward, and what the fluxes across the streaks bring in is
    faster material.  So after one step every resting streak moves downslope at least as fast as a block sliding
    alone, ``u >= g (sin 35 - cos 35 tan 29) t``.  (The central difference of the neighbours' speeds alone saw
    the full resistance of the stress gradient there, and held them or slowed them below the block: the grid's
    odd-even mode.)"""
    ny, nx = 14, 10
    t = Terrain.plane(35.0, nx=nx, ny=ny, dx=0.01)
    rng = np.random.default_rng(5)
    row_depth = 0.05 * (1.0 + 0.3 * rng.uniform(-1.0, 1.0, size=ny))
    row_speed = np.where(np.arange(ny) % 2 == 0, rng.uniform(0.1, 0.4, size=ny), 0.0)
    h0 = np.repeat(row_depth[:, None], nx, axis=1)
    u0 = np.repeat(row_speed[:, None], nx, axis=1)
    mat = Material(phi_bed=29.0, phi_int=40.0)
    r = simulate(Scene(t, h0, velocity=(u0, np.zeros_like(u0))), mat, 1e9, order=order, split=split,
                 stop_at_rest=False, max_steps=1)
    resting = np.arange(1, ny - 1, 2)
    inner = slice(2, nx - 2)            # away from the walls across the streaks' ends
    block = G * (np.sin(np.radians(35.0)) - np.cos(np.radians(35.0)) * np.tan(np.radians(29.0))) * r.time
    assert r.steps == 1 and np.all(r.u[resting, inner] >= block)
