"""Conservation, positivity, mirror/rotation symmetry, DEM against bed-fitted plane, walls, the active box."""

import numpy as np
import pytest

from solver import Material, Scene, Terrain, simulate


def rough_dem(n=40, seed=3):
    rng = np.random.default_rng(seed)
    x = np.arange(n) * 0.05
    z = 0.4 * np.sin(x[None, :] * 2.0) * np.cos(x[:, None] * 1.5) + rng.normal(size=(n, n)) * 0.02
    return z


@pytest.mark.parametrize("order, split", [(1, False), (2, False), (2, True)])
def test_mass_conserved_in_closed_box_over_rough_dem(order, split):
    z = rough_dem()
    t = Terrain.from_dem(z, dx=0.05)
    rng = np.random.default_rng(7)
    h0 = np.zeros(z.shape)
    h0[10:25, 8:20] = rng.uniform(0.0, 0.15, size=(15, 12))
    r = simulate(Scene(t, h0), Material(phi_bed=15.0, phi_int=30.0), t_end=1.5, order=order, split=split,
                 save_times=np.linspace(0.1, 1.5, 15), stop_at_rest=False)
    assert r.steps > 50
    assert abs(r.mass_final - r.mass_initial) / r.mass_initial < 1e-13
    assert r.mass_outflow == 0.0 and r.mass_clipped < 1e-14 * r.mass_initial
    assert r.snapshots.min() >= 0.0 and r.depth.min() >= 0.0


def test_open_edges_count_what_leaves():
    t = Terrain.plane(30.0, nx=100, ny=6, dx=0.02)
    h0 = np.zeros(t.shape)
    h0[:, 60:90] = 0.02
    r = simulate(Scene(t, h0, boundary={"x_hi": "open"}), Material(phi_bed=20.0, phi_int=30.0), t_end=2.0,
                 stop_at_rest=False)
    assert r.mass_outflow > 0.5 * r.mass_initial
    assert r.mass_error < 1e-13


def _release(ny, nx, seed):
    rng = np.random.default_rng(seed)
    h0 = np.zeros((ny, nx))
    h0[8:18, 5:14] = rng.uniform(0.02, 0.1, size=(10, 9))
    return h0


@pytest.mark.parametrize("order, split", [(1, False), (2, False), (2, True)])
def test_mirror_in_x_gives_mirrored_flow(order, split):
    z = np.zeros((30, 36))
    h0 = _release(30, 36, 1)
    mat = Material(phi_bed=20.0, phi_int=30.0)
    r = simulate(Scene(Terrain.from_dem(z, 0.05), h0), mat, 0.6, order=order, split=split, stop_at_rest=False)
    m = simulate(Scene(Terrain.from_dem(z[:, ::-1], 0.05), h0[:, ::-1]), mat, 0.6, order=order, split=split,
                 stop_at_rest=False)
    assert r.steps == m.steps
    np.testing.assert_allclose(m.depth[:, ::-1], r.depth, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.u[:, ::-1], -r.u, rtol=0, atol=1e-10)


@pytest.mark.parametrize("order", [1, 2])
def test_rotation_by_90_degrees_gives_rotated_flow(order):
    # a plane inclined along x, and its copy inclined along y, with the release rotated with it
    z = -np.tan(np.radians(25.0)) * (np.arange(36) * 0.05)[None, :] * np.ones((30, 1))
    h0 = _release(30, 36, 2)
    mat = Material(phi_bed=20.0, phi_int=30.0)
    r = simulate(Scene(Terrain.from_dem(z, 0.05), h0), mat, 0.6, order=order, stop_at_rest=False)
    rot = simulate(Scene(Terrain.from_dem(z.T, 0.05), h0.T), mat, 0.6, order=order, stop_at_rest=False)
    np.testing.assert_allclose(rot.depth.T, r.depth, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rot.v.T, r.u, rtol=0, atol=1e-10)


@pytest.mark.parametrize("order, mode", [(1, "active"), (1, "switching"), (2, "active"), (2, "switching")])
def test_planar_dem_equals_bed_fitted_plane(order, mode):
    """The metric of a planar DEM is the bed-fitted one to round-off, so with a fixed k the flows agree to
    round-off.  Switching k by the sign of div v (and the minmod limiter) turns round-off into different
    branch choices where div v or a slope changes sign, so there the flows agree within discretisation error."""
    theta, ds, n, m = 28.0, 0.02, 120, 12
    bed = Terrain.plane(theta, nx=n, ny=m, dx=ds)
    dxm = ds * np.cos(np.radians(theta))
    z = -np.tan(np.radians(theta)) * (np.arange(n) + 0.5)[None, :] * dxm * np.ones((m, 1))
    dem = Terrain.from_dem(z, dx=dxm, dy=ds)
    h0 = np.zeros((m, n))
    h0[3:9, 10:30] = 0.05
    mat = Material(phi_bed=22.0, phi_int=32.0, earth_pressure=mode)
    a = simulate(Scene(bed, h0), mat, 0.8, order=order, stop_at_rest=False)
    b = simulate(Scene(dem, h0), mat, 0.8, order=order, stop_at_rest=False)
    assert b.mass_initial == pytest.approx(a.mass_initial, rel=1e-12)
    if order == 1 and mode == "active":
        np.testing.assert_allclose(b.depth, a.depth, rtol=0, atol=1e-9)
    else:
        assert np.abs(b.depth - a.depth).sum() / a.depth.sum() < 3e-2
    # and both moved well away from the release
    assert np.abs(a.depth - h0).sum() / h0.sum() > 0.5


def test_barrier_holds_and_slot_passes():
    t = Terrain.plane(30.0, nx=120, ny=20, dx=0.01)
    h0 = np.zeros(t.shape)
    h0[:, 10:40] = 0.03
    walls = np.zeros(t.shape, bool)
    walls[:, 45] = True
    mat = Material(phi_bed=25.0, phi_int=35.0)
    closed = simulate(Scene(t, h0, walls=walls), mat, 1.0, stop_at_rest=False)
    assert closed.depth[:, 46:].max() == 0.0 and closed.mass_error < 1e-13
    slot = walls.copy()
    slot[8:12, 45] = False
    opened = simulate(Scene(t, h0, walls=slot), mat, 1.0, stop_at_rest=False)
    assert opened.depth[:, 46:].sum() > 0.0 and opened.mass_error < 1e-13
    np.testing.assert_allclose(opened.depth, opened.depth[::-1], atol=1e-10)   # slot centred: symmetric


def test_dry_cells_cost_nothing_and_change_nothing():
    """The same release on a grid with a large dry margin gives the same flow, for about the same work."""
    mat = Material(phi_bed=25.0, phi_int=35.0)
    small = Terrain.plane(30.0, nx=100, ny=50, dx=0.01)
    big = Terrain.plane(30.0, nx=400, ny=150, dx=0.01)
    h_small = np.zeros(small.shape)
    h_small[20:30, 5:20] = 0.02
    h_big = np.zeros(big.shape)
    h_big[20:30, 5:20] = 0.02
    a = simulate(Scene(small, h_small), mat, 0.3, stop_at_rest=False)
    b = simulate(Scene(big, h_big), mat, 0.3, stop_at_rest=False)
    edge = np.concatenate([a.max_depth[0], a.max_depth[-1], a.max_depth[:, -1]])
    assert edge.max() == 0.0                              # the flow never reached the small grid's far edges
    assert b.max_depth[50:].max() == 0.0 and b.max_depth[:, 100:].max() == 0.0
    np.testing.assert_array_equal(b.depth[:50, :100], a.depth)
    assert b.cell_updates == a.cell_updates                # the dry margin cost nothing
    assert b.cell_updates < 0.1 * big.shape[0] * big.shape[1] * b.steps
