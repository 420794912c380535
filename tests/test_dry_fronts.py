"""A dry bed costs no more steps than a nearly dry one: the time step follows the physical speeds of the flow.

2-D radial dam break (h = 1 inside r < 0.3 on [-1, 1]^2, flat frictionless bed, lambda = 1 so the equations are
plain shallow water, t = 0.15 s).  The fastest fluid moves at about 4 m/s.  Before the wave speeds were bounded
by the Riemann invariants of the two states, faces between films just above the dry threshold reached 80-100 m/s
and the dry bed took 11 times the steps of the bed wetted to 1 mm (959 against 87 at 100^2).
"""

import numpy as np
import pytest

from solver import Material, Scene, Terrain, simulate


def _dam_break(n, outside, order=1, split=False):
    t = Terrain.from_dem(np.zeros((n, n)), dx=2.0 / n, x0=-1.0 + 1.0 / n, y0=-1.0 + 1.0 / n)
    X, Y = np.meshgrid(t.x, t.y)
    h0 = np.where(X ** 2 + Y ** 2 < 0.09, 1.0, outside)
    water = Material(phi_bed=0.0, phi_int=1.0, lambda0=1.0, earth_pressure="isotropic")
    return (simulate(Scene(t, h0), water, t_end=0.15, stop_at_rest=False, order=order, split=split),
            np.hypot(X, Y))


@pytest.mark.parametrize("order, split", [(1, False), (2, True)])
def test_dry_bed_takes_no_more_steps_than_a_nearly_dry_one(order, split):
    """Both steppers estimate a step's rate before they know it (first order from the last step's state, the
    split step each direction from the last sweep along it) and redo a step that came out above CFL_MAX: on an
    accelerating dry front that happens in few steps."""
    dry, r = _dam_break(100, 0.0, order, split)
    damp, _ = _dam_break(100, 1e-3, order, split)
    assert dry.time == damp.time == 0.15
    assert dry.steps <= 1.2 * damp.steps
    assert dry.cfl_retries <= 0.05 * dry.steps and dry.positivity_retries == 0
    assert dry.mass_error < 1e-13 and dry.depth.min() >= 0.0
    # the front never outran the Ritter speed 2 sqrt(g h0) (plus a cell for the first-order smearing)
    assert r[dry.depth > 1e-6].max() <= 0.3 + 2.0 * np.sqrt(9.81) * 0.15 + 0.02


def test_the_rear_of_a_layer_leaving_a_dry_bed_moves_within_the_riemann_invariants():
    """A frictionless layer moving away from dry ground at u0: every velocity of the exact solution lies between
    u0 - 2 c0 (the rear front) and u0 + 2 c0 (the forward front).  With the HLLC contact placed on the rear front,
    the films left behind reached 11 m/s for u0 = 1.44 m/s, c0 = 0.87 m/s."""
    t = Terrain.plane(0.0, nx=200, ny=1, dx=0.05)
    h0 = np.where((t.x > 3.0) & (t.x < 8.0), 0.077, 0.0)[None, :]
    water = Material(phi_bed=0.0, phi_int=1.0, lambda0=1.0, earth_pressure="isotropic")
    u0, c0 = 1.44, np.sqrt(9.81 * 0.077)
    r = simulate(Scene(t, h0, velocity=(u0, 0.0), boundary="open"), water, t_end=1.0, stop_at_rest=False)
    assert r.max_speed.max() <= u0 + 2.0 * c0
    assert r.mass_error < 1e-13


@pytest.mark.parametrize("order, split", [(1, False), (2, False), (2, True)])
def test_a_film_beside_held_resting_material_is_not_shot_off(order, split):
    # A 0.1 m block held by friction on a flat bed (its edge drive 0.049 is below the resistance 0.082), a film of
    # 3 h_dry beside it.  The held face transmits the block's pressure, and the film, with no mass to speak of,
    # used to leave at 66 000 m/s.  No material can move faster than the dry-front speeds |v| + 2c of the states
    # (Ritter: 2 sqrt(g h0) = 1.98 m/s here); the scheme's per-step bound may exceed that, not by orders
    t = Terrain.plane(0.0, nx=20, dx=0.2)
    h0 = np.zeros((1, 20))
    h0[0, :10] = 0.1
    h0[0, 10] = 3e-7
    r = simulate(Scene(t, h0), Material(phi_bed=40.0, phi_int=40.0), 2.0, order=order, split=split, stop_at_rest=False)
    front = 2.0 * np.sqrt(9.81 * 0.1)
    assert r.max_speed.max() < 2.0 * front
    assert r.mass_error < 1e-14
