"""Evolving basal pore pressure: exact relaxation, conservative advection, snout criteria, and the dry skip."""

import math

import numpy as np
import pytest

from solver import Material, PorePressure, Scene, Terrain, simulate
from solver.pore_pressure import snout_flags

DEBRIS = dict(phi_bed=28.0, phi_int=42.0, lambda0=0.9, rho=2000.0, rho_f=1200.0, viscosity=0.0, fluid_fraction=0.4)


@pytest.mark.parametrize("c_d", [math.pi ** 2 / 4, 3.0])
def test_still_layer_relaxes_exactly(c_d):
    t = Terrain.plane(0.0, nx=20, ny=3, dx=0.1)
    h = 0.1
    pp = PorePressure(d_body=1e-3, d_snout=1e-2, ramp_time=1.0, decay_constant=c_d)
    for t_end in (0.5, 1.0, 2.0, 4.0):
        r = simulate(Scene(t, np.full(t.shape, h)), Material(**DEBRIS), t_end, stop_at_rest=False,
                     pore_pressure=pp)
        lam_h = 0.6
        if t_end <= 1.0:
            expect = lam_h + (0.9 - lam_h) * t_end
        else:
            expect = lam_h + (0.9 - lam_h) * math.exp(-c_d * 1e-3 * (t_end - 1.0) / h ** 2)
        np.testing.assert_allclose(r.lam, expect, rtol=1e-12)
        assert np.all(r.depth == h) and np.all(r.u == 0.0)


def test_lambda_pulse_advects_without_creating_or_losing_h_lambda():
    # frictionless flat bed, k = 1: kappa = 1 whatever lambda, so lambda is a passive tracer of a uniform flow
    n, dx, u0, T = 400, 0.01, 0.5, 0.6
    t = Terrain.plane(0.0, nx=n, dx=dx)
    mat = Material(phi_bed=0.0, phi_int=30.0, lambda0=0.9, rho=2000.0, rho_f=1200.0, earth_pressure="isotropic")
    pulse = np.where(np.abs(t.x - 1.5) < 0.2, 0.9, 0.1)[None, :]
    pp = PorePressure(d_body=0.0, d_snout=0.0, ramp_time=0.0, lambda_hydrostatic=0.0, initial=pulse)
    h0 = np.full((1, n), 0.05)
    r = simulate(Scene(t, h0, velocity=(u0, 0.0), boundary="wall"), mat, T, stop_at_rest=False, pore_pressure=pp)
    mid = np.abs(t.x - 2.0) < 1.0                      # far from both edges at T
    assert np.all(r.depth[0, mid] == 0.05) and np.allclose(r.u[0, mid], u0, rtol=1e-12)
    hl0 = np.sum(h0 * pulse)
    hl = np.sum(r.depth * r.lam)
    assert hl == pytest.approx(hl0, rel=1e-12)          # closed box: h lambda is conserved
    excess = (r.lam[0] - 0.1) * r.depth[0]
    centroid = np.sum(excess * t.x) / np.sum(excess)
    assert centroid == pytest.approx(1.5 + u0 * T, abs=dx)
    assert r.lam.max() <= 0.9 + 1e-12 and r.lam.min() >= 0.1 - 1e-12   # no new extrema


@pytest.mark.parametrize("criterion", ["gradient", "step", "none"])
def test_snout_flags_follow_the_four_criteria(criterion):
    """Eqs 24a-d with each reading of "the depth falls": a gradient beyond 0.001, a fall of more than snout_step
    across one cell (a gradient beyond snout_step / dx), or any fall."""
    rng = np.random.default_rng(4)
    ny, nx, dx = 12, 15, 0.1
    t = Terrain.plane(0.0, nx=nx, ny=ny, dx=dx)
    h = rng.uniform(0.01, 0.2, size=(ny, nx))
    u, v = rng.normal(size=(ny, nx)), rng.normal(size=(ny, nx))
    q = np.zeros((4, ny, nx))
    q[0], q[1], q[2] = h, h * u, h * v
    out = np.zeros((ny, nx), np.uint8)
    pp = PorePressure(snout_criterion=criterion, snout_step=0.02)
    flagged, wet = snout_flags(q, np.zeros((ny, nx), np.uint8), t.fx, t.fy, 1e-8, *pp.snout_thresholds, 0, ny, 0,
                               nx, out)
    eps = {"gradient": 1e-3, "step": 0.02 / dx, "none": 0.0}[criterion]
    hp = np.pad(h, 1, mode="edge")
    dhdx = (hp[1:-1, 2:] - hp[1:-1, :-2]) / np.where((np.arange(nx) == 0) | (np.arange(nx) == nx - 1), 0.1, 0.2)
    dhdy = (hp[2:, 1:-1] - hp[:-2, 1:-1]) / np.where((np.arange(ny) == 0) | (np.arange(ny) == ny - 1), 0.1, 0.2)[:, None]
    expect = ((u > 0) & (dhdx < -eps)) | ((u < 0) & (dhdx > eps)) | ((v > 0) & (dhdy < -eps)) | \
        ((v < 0) & (dhdy > eps))
    np.testing.assert_array_equal(out.astype(bool), expect)
    assert 0 < expect.sum() < expect.size
    assert (flagged, wet) == (expect.sum(), h.size)



@pytest.mark.parametrize("criterion", ["gradient", "step"])
def test_snout_flags_beside_walls_and_in_a_box(criterion):
    """One-sided differences next to walls and the grid's edges, over a box that touches two edges: the flags and
    counts are those of the criterion written out in NumPy (a neighbour that is a wall or off the grid adds
    neither its depth difference nor its threshold), and cells outside the box keep what they had."""
    rng = np.random.default_rng(7)
    ny, nx, dx = 11, 37, 0.1
    t = Terrain.plane(0.0, nx=nx, ny=ny, dx=dx)
    h = rng.uniform(0.01, 0.2, size=(ny, nx))
    h[rng.random((ny, nx)) < 0.15] = 0.0
    wall = (rng.random((ny, nx)) < 0.1).astype(np.uint8)
    u, v = rng.normal(size=(ny, nx)), rng.normal(size=(ny, nx))
    q = np.zeros((4, ny, nx))
    q[0], q[1], q[2] = h, h * u, h * v
    pp = PorePressure(snout_criterion=criterion, snout_step=0.02)
    eps, step = pp.snout_thresholds
    j0, j1, i0, i1 = 0, 8, 3, nx
    out = np.full((ny, nx), 7, np.uint8)
    flagged, wet = snout_flags(q, wall, t.fx, t.fy, 1e-8, eps, step, j0, j1, i0, i1, out)

    hp = np.pad(h, 1)
    open_ = np.pad(wall == 0, 1)             # off the grid counts as a wall
    c = (slice(1, -1), slice(1, -1))
    e, w, n, s = (slice(1, -1), slice(2, None)), (slice(1, -1), slice(None, -2)), (slice(2, None), slice(1, -1)), \
        (slice(None, -2), slice(1, -1))
    ddx = np.where(open_[e], hp[e] - hp[c], 0.0) + np.where(open_[w], hp[c] - hp[w], 0.0)
    ddy = np.where(open_[n], hp[n] - hp[c], 0.0) + np.where(open_[s], hp[c] - hp[s], 0.0)
    tx = (open_[e].astype(float) + open_[w]) * (eps * dx + step)
    ty = (open_[n].astype(float) + open_[s]) * (eps * dx + step)
    fluid = (h > 1e-8) & (wall == 0)
    expect = fluid & (((u > 0) & (ddx < -tx)) | ((u < 0) & (ddx > tx)) | ((v > 0) & (ddy < -ty)) |
                      ((v < 0) & (ddy > ty)))
    box = (slice(j0, j1), slice(i0, i1))
    np.testing.assert_array_equal(out[box], expect[box].astype(np.uint8))
    outside = np.ones((ny, nx), bool)
    outside[box] = False
    assert np.all(out[outside] == 7)
    assert 0 < expect[box].sum() < fluid[box].sum()
    assert (flagged, wet) == (expect[box].sum(), fluid[box].sum())

def _block_on_a_slope(initial_lambda, drained, lam_h=None):
    t = Terrain.plane(31.0, nx=120, ny=10, dx=0.05)
    h0 = np.zeros(t.shape)
    h0[2:8, 10:40] = 0.02
    pp = PorePressure(d_body=1e-4, d_snout=1e-2, ramp_time=0.0, drained_snouts=drained,
                      initial=np.broadcast_to(initial_lambda, t.shape).copy(), lambda_hydrostatic=lam_h)
    return t, Scene(t, h0), pp


@pytest.mark.parametrize("t_end", [1.0, 3.0])
def test_drained_material_gains_no_pore_pressure_without_a_source(t_end):
    """A 2 cm layer at λ = 0 sliding with drained snouts: nothing raises λ (diffusion only dissipates).  Before
    the fix the body relaxed back *up* towards ρ_f/ρ = 0.6: 0.28 at 1 s, 0.57 at 5 s."""
    t, scene, pp = _block_on_a_slope(0.0, drained=True)
    r = simulate(scene, Material(**DEBRIS), t_end, stop_at_rest=False, pore_pressure=pp)
    wet = r.depth > 1e-4
    assert wet.sum() > 100 and np.abs(r.u[wet]).max() > 0.5     # it flows
    assert r.lam[wet].max() == 0.0


@pytest.mark.parametrize("drained", [True, False])
def test_the_highest_lambda_never_rises_after_the_ramp(drained):
    """Advection averages hλ, relaxation lowers λ towards its target: the largest λ on the grid cannot grow,
    whichever the snout target, from a field that starts below hydrostatic (drained) or above it."""
    rng = np.random.default_rng(11)
    lo, hi = (0.0, 0.5) if drained else (0.6, 0.9)
    t, scene, pp = _block_on_a_slope(rng.uniform(lo, hi, size=(10, 120)), drained)
    top = pp.initial[scene.depth > 0].max()
    for t_end in (0.5, 2.0):
        r = simulate(scene, Material(**DEBRIS), t_end, stop_at_rest=False, pore_pressure=pp)
        wet = r.depth > 0
        assert r.lam[wet].max() <= top + 1e-12
        assert r.lam[wet].min() >= (0.0 if drained else 0.6 - 1e-12)


def test_a_run_reports_its_snout_share_and_the_lambda_at_its_gauges():
    t, scene, pp = _block_on_a_slope(0.9, drained=True)
    pp = PorePressure(d_body=1e-4, d_snout=1e-2, ramp_time=0.5, drained_snouts=True)
    r = simulate(scene, Material(**DEBRIS), 1.5, stop_at_rest=False, pore_pressure=pp, gauges=[(2.0, 0.0)])
    during = r.history_time <= 0.5
    assert np.all(np.isnan(r.history_snout[during]))           # no flags while λ ramps up
    after = r.history_snout[~during]
    assert np.all((after >= 0.0) & (after <= 1.0)) and after.max() > 0.0
    j, i = r.gauge_cells[0]
    assert r.gauge_lambda.shape == r.gauge_depth.shape and r.gauge_lambda[-1, 0] == r.lam[j, i]
    dry = simulate(scene, Material(phi_bed=29.0, phi_int=40.0), 0.2, stop_at_rest=False)
    assert np.all(np.isnan(dry.history_snout))


def test_dry_scene_identical_with_or_without_the_model():
    t = Terrain.plane(31.4, nx=200, ny=8, dx=0.005)
    h0 = np.zeros(t.shape)
    h0[:, 20:40] = 0.02
    sand = Material(phi_bed=29.0, phi_int=40.0)
    a = simulate(Scene(t, h0), sand, 0.5, stop_at_rest=False)
    b = simulate(Scene(t, h0), sand, 0.5, stop_at_rest=False, pore_pressure=PorePressure())
    assert np.array_equal(a.depth, b.depth) and not b.settings["pore_pressure"]


def test_pore_pressure_lengthens_runout_and_is_recorded_at_deposition():
    t = Terrain.profile((31.0, 2.5), breaks=(8.0,), radii=(2.0,), nx=300, dx=0.05)
    h0 = np.where((t.x > 0.5) & (t.x < 1.5), 0.3, 0.0)[None, :]
    dry = simulate(Scene(t, h0), Material(**{**DEBRIS, "lambda0": 0.0, "rho_f": 0.0}), 20.0)
    wet = simulate(Scene(t, h0), Material(**DEBRIS), 20.0, pore_pressure=PorePressure())
    front = lambda r: t.x[np.flatnonzero(r.depth[0] > 1e-3)[-1]]
    assert front(wet) > front(dry) + 1.0
    dep = wet.depth[0] > 1e-3
    assert np.all(np.isfinite(wet.lam_at_rest[0, dep]) | (wet.u[0, dep] != 0))
    assert np.nanmax(wet.lam_at_rest) <= 0.9 and np.nanmin(wet.lam_at_rest) >= 0.6 - 1e-12
