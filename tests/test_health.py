"""The run's health checks (solver.health): each check fires on the state it exists for, naming the step, the time
and the cell, and the runs that the checks once stopped now run."""

import math

import numpy as np
import pytest

import solver
from solver import InstabilityError, Material, Terrain, simulate
from solver.health import MASS_TOLERANCE, Health, speed_bound
from solver.state import H, HU
from studies.stress import stress_scene


def _plane_health(slope=30.0, depth=1.0, n=20, dx=1.0):
    t = Terrain.from_dem(np.broadcast_to(-math.tan(math.radians(slope)) * np.arange(n) * dx, (8, n)).copy(), dx=dx)
    h0 = np.zeros(t.shape)
    h0[3:5, 3:5] = depth
    health = Health(t, speed_bound(t, h0, 1.0), dx, depth, k_pass=1.0, cfl=0.8, h_dry=1e-6 * depth,
                    h_tol=1e-12 * depth)
    q = np.zeros((3,) + t.shape)
    q[H] = h0
    return t, health, q


def test_the_speed_bound_is_free_fall_down_the_scene_plus_the_dry_front_speed():
    t, health, _ = _plane_health(slope=30.0, depth=2.0, n=20)
    drop = math.tan(math.radians(30.0)) * 19 * 1.0           # first to last cell centre
    assert float(np.ptp(t.z)) == pytest.approx(drop, rel=1e-9)
    free_fall = 2 * math.sqrt(t.g * 2.0) + math.sqrt(2 * t.g * drop)
    assert health.bound == pytest.approx(free_fall, rel=1e-12)
    assert speed_bound(t, np.zeros(t.shape), 1.0) == pytest.approx(math.sqrt(2 * t.g * drop))


@pytest.mark.parametrize("corrupt, check", [
    (lambda q, b: q.__setitem__((HU, 4, 7), math.nan), "finite state"),
    (lambda q, b: q.__setitem__((H, 4, 7), -1e-6), "positivity"),
    (lambda q, b: q.__setitem__((HU, 4, 7), q[H, 4, 7] * 1.01 * b), "speed bound"),   # b = V + g t
])
def test_each_check_names_the_step_time_and_cell(corrupt, check):
    t, health, q = _plane_health()
    q[H, 4, 7] = 0.5
    box = (0, t.shape[0], 0, t.shape[1])
    health.after_step(q, box, 5, 0.25, 0.01, 1.0)           # the healthy state passes
    corrupt(q, health.bound + t.g * 0.26)
    with pytest.raises(InstabilityError) as info:
        health.after_step(q, box, 6, 0.26, 0.01, 1.0)
    e = info.value
    assert (e.check, e.step, e.time, e.cell) == (check, 6, 0.26, (4, 7))
    assert (e.x, e.y) == (t.x[7], t.y[4])
    assert f"{check} failed at step 6, t = 0.26 s in cell (j, i) = (4, 7)" in str(e)


def test_the_speed_bound_grows_with_g_t():
    """V bounds material points; a cell may hold a smeared remnant at the sheet's a t (solver.health), so what is
    enforced is V + g t: what no material point can exceed in time, and what a thin-film instability exceeds."""
    t, health, q = _plane_health()
    box = (0, t.shape[0], 0, t.shape[1])
    q[H, 4, 10] = 1e-5
    q[HU, 4, 10] = q[H, 4, 10] * (health.bound + 0.5 * t.g * 1.0)
    health.after_step(q, box, 9, 1.0, 0.01, 1.0)             # within V + g t at t = 1 s
    with pytest.raises(InstabilityError, match="exceeds V \\+ g t"):
        health.after_step(q, box, 9, 0.1, 0.01, 1.0)         # not at t = 0.1 s


def test_a_collapsed_step_fails_unless_it_lands_on_a_time_asked_for():
    t, health, q = _plane_health()
    box = (0, t.shape[0], 0, t.shape[1])
    tiny = 0.5 * health.floor
    health.after_step(q, box, 3, 1.0, tiny, tiny)            # the last sliver before a save time or t_end
    with pytest.raises(InstabilityError, match="below the floor"):
        health.after_step(q, box, 3, 1.0, tiny, 1.0)
    with pytest.raises(InstabilityError, match="not a positive number"):
        health.after_step(q, box, 3, 1.0, math.nan, 1.0)


def test_the_volume_balance_is_checked_at_the_end():
    Health.at_end(0.5 * MASS_TOLERANCE, 10, 1.0)
    with pytest.raises(InstabilityError, match="volume balance failed at step 10"):
        Health.at_end(10 * MASS_TOLERANCE, 10, 1.0)
    with pytest.raises(InstabilityError):
        Health.at_end(math.nan, 10, 1.0)


@pytest.mark.parametrize("order, split", [(1, False), (2, False), (2, True)])
def test_a_film_at_rest_on_a_steep_plane_does_not_outrun_free_fall(order, split):
    """A 1e-6 m film's wave speed is near zero, so its CFL step was the whole run: the first step of 20 s gave it
    g_bed 20 s = 180 m/s on a 4.8 m plane whose free fall reaches 11 m/s (the stress study's members 9, 11, 12, 35,
    37 were unstable at step 1).  The step is now capped by gravity's acceleration (solver.steppers.fall_limit).
    Second order comes to 12.66 m/s at the bottom against V = 12.65 m/s (the smeared tail, solver.health)."""
    sc = stress_scene(0.1, slope=60.0, release_depth=1e-6, relief=0.0)
    r = simulate(sc, Material(phi_bed=10.0, phi_int=30.0), 20.0, order=order, split=split)     # raises if a check fails
    assert r.steps > 10
    assert float(np.nanmax(r.max_speed)) <= 1.05 * speed_bound(sc.terrain, sc.depth, 1.0)      # 16x before
    assert r.mass_error < 1e-12


def test_healthy_runs_pass_and_checks_can_be_switched_off():
    sc = stress_scene(1.0, slope=35.0, release_depth=2.0, relief=1.0, terrain_seed=3)
    mat = Material(phi_bed=20.0, phi_int=30.0)
    a = simulate(sc, mat, 10.0)
    b = simulate(sc, mat, 10.0, check=False)
    assert np.array_equal(a.depth, b.depth) and a.steps == b.steps        # the checks change nothing they pass
    assert isinstance(InstabilityError("x", 1, 0.0), FloatingPointError)  # old `except FloatingPointError` still holds
    assert solver.InstabilityError is InstabilityError


def test_the_scan_counts_what_numpy_counts_inside_the_box_only():
    """:func:`solver.health.scan` counts non-finite values, depths below ``-h_tol`` and wet cells faster than the
    limit over the box, as NumPy counts them on the box's slice; what lies outside the box is not counted."""
    from solver.health import scan
    rng = np.random.default_rng(5)
    q = np.zeros((4, 30, 41))
    q[H] = rng.uniform(0.0, 1.0, size=q[H].shape)
    q[HU] = rng.normal(size=q[H].shape) * 3.0
    q[2] = rng.normal(size=q[H].shape) * 3.0
    q[H][rng.uniform(size=q[H].shape) < 0.1] = -1e-3
    q[H][rng.uniform(size=q[H].shape) < 0.1] = 1e-9                  # below h_dry: never counted as fast
    for k in range(4):
        q[k][rng.uniform(size=q[H].shape) < 0.02] = rng.choice([math.nan, math.inf, -math.inf])
    h_dry, h_tol, limit = 1e-6, 1e-12, 4.0
    for box in ((0, 30, 0, 41), (3, 17, 5, 40), (10, 11, 0, 1)):
        j0, j1, i0, i1 = box
        s = q[:, j0:j1, i0:i1]
        with np.errstate(invalid="ignore"):
            fast = (s[H] > h_dry) & (s[HU] ** 2 + s[2] ** 2 > (limit * s[H]) ** 2)
            expect = (int((~np.isfinite(s)).sum()), int((s[H] < -h_tol).sum()), int(fast.sum()))
        assert scan(q, h_dry, h_tol, limit, *box) == expect
        if box == (0, 30, 0, 41):
            assert min(expect) > 0                  # each count has something to count
