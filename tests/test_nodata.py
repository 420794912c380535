"""DEMs with NODATA: the bed beside it keeps its true geometry, mass that reaches it leaves and is counted, or
stays behind walls, and the CRS of the file travels with the terrain."""

import numpy as np
import pytest

from solver import Material, Scene, Terrain, simulate
from solver.state import CXX, CYY, GX, GY, GZ, INVA
from solver.terrain import write_ascii_grid

WKT = ('PROJCS["MGI / Austria Lambert",GEOGCS["MGI",DATUM["Militar_Geographisch_Institut",SPHEROID["Bessel 1841",'
       '6377397.155,299.1528128]],PRIMEM["Greenwich",0],UNIT["degree",0.0174532925199433]],'
       'PROJECTION["Lambert_Conformal_Conic_2SP"],UNIT["metre",1]]')


def inclined_plane(nx=60, ny=20, dx=2.0, slope=0.7, cross=0.1):
    x = (np.arange(nx) + 0.5) * dx
    y = (np.arange(ny) + 0.5) * dx
    return -slope * x[None, :] + cross * y[:, None] + 0.0 * y[:, None]


def test_cells_beside_nodata_keep_the_planes_geometry():
    """One-sided differences of a plane are exact, and a plane has no curvature: every data cell, those beside
    the holes and the ragged edge included, must carry the plane's frame to round-off."""
    z = inclined_plane()
    full = Terrain.from_dem(z, dx=2.0)
    holes = z.copy()
    rng = np.random.default_rng(3)
    holes[rng.uniform(size=z.shape) < 0.15] = np.nan
    holes[:, 50:] = np.nan
    t = Terrain.from_dem(holes, dx=2.0, nodata=True)
    ok = t.valid_mask
    padded = np.pad(ok, 1, constant_values=False)
    isolated_x = ok & ~padded[1:-1, :-2] & ~padded[1:-1, 2:]      # no data neighbour along x: no x slope known
    isolated_y = ok & ~padded[:-2, 1:-1] & ~padded[2:, 1:-1]
    keep = ok & ~isolated_x & ~isolated_y
    for k in (GX, GY, GZ, INVA):
        np.testing.assert_allclose(t.aux[k][keep], full.aux[k][keep], rtol=1e-12, atol=1e-12)
    assert np.all(t.aux[CXX][ok] == 0.0) and np.all(t.aux[CYY][ok] == 0.0)
    assert not ok[:, 50:].any() and ok.sum() == np.isfinite(holes).sum()
    with pytest.raises(ValueError, match="NaN marks NODATA only with nodata=True"):
        Terrain.from_dem(holes, dx=2.0)


def _slide(nodata_from=None, outside="outflow", nx=80, crop=None):
    """A block sliding down a 35 degree plane (phi_bed 20) towards NODATA columns or an open edge."""
    dx = 1.0
    x = (np.arange(nx) + 0.5) * dx
    z = np.tile(-np.tan(np.radians(35.0)) * x, (8, 1))
    if nodata_from is not None:
        z[:, nodata_from:] = np.nan
    if crop is not None:
        z = z[:, :crop]
    t = Terrain.from_dem(z, dx=dx, nodata=True)
    h0 = np.zeros(t.shape)
    h0[2:6, 5:15] = 1.0
    boundary = dict(x_lo="wall", x_hi="open", y_lo="wall", y_hi="wall")
    return Scene(t, h0, boundary=boundary, outside=outside)


def test_mass_reaching_nodata_leaves_as_through_an_open_edge():
    mat = Material(phi_bed=20.0, rheology="coulomb")
    sink = simulate(_slide(nodata_from=50), mat, 6.0, stop_at_rest=False)
    edge = simulate(_slide(crop=50), mat, 6.0, stop_at_rest=False)
    assert sink.mass_outflow > 0.5 * sink.mass_initial
    assert sink.mass_error < 1e-13
    # the flow leaves faster than its wave speed, so a dry sink takes nearly what the open edge's copy of the cell
    # lets out (the two differ by HLLC's estimate of the dry-front fan)
    assert sink.mass_outflow == pytest.approx(edge.mass_outflow, rel=1e-3)
    np.testing.assert_allclose(sink.depth[:, :50], edge.depth, atol=1e-2 * edge.depth.max())
    assert np.all(sink.depth[:, 50:] == 0.0)


def test_nodata_as_walls_keeps_the_mass():
    r = simulate(_slide(nodata_from=50, outside="wall"), Material(phi_bed=20.0, rheology="coulomb"), 6.0,
                 stop_at_rest=False)
    assert r.mass_outflow == 0.0
    assert r.mass_final == pytest.approx(r.mass_initial, rel=1e-13)
    assert np.all(r.depth[:, 50:] == 0.0) and r.depth[:, 45:50].sum() > 0.0


def test_release_on_nodata_is_refused():
    sc = _slide(nodata_from=50)
    h0 = sc.depth.copy()
    h0[3, 60] = 1.0
    with pytest.raises(ValueError, match="NODATA"):
        Scene(sc.terrain, h0)


def test_ascii_grid_with_nodata_and_prj_round_trips(tmp_path):
    z = inclined_plane(nx=12, ny=9)
    z[2:4, 7:] = np.nan
    path = tmp_path / "dem.asc"
    write_ascii_grid(path, z, dx=2.0, x0=100.0, y0=200.0, nodata=-9999.0, crs=WKT)
    t = Terrain.from_file(path)
    assert t.crs == WKT
    np.testing.assert_array_equal(t.valid_mask, np.isfinite(z))
    np.testing.assert_allclose(t.z[np.isfinite(z)], z[np.isfinite(z)])
    assert t.x[0] == pytest.approx(101.0) and t.y[0] == pytest.approx(201.0)
    (tmp_path / "dem.prj").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ValueError, match="not a text projection file"):
        Terrain.from_file(path)
