"""Runout along a path, travel angle and the steepest-descent path (solver.thalweg).

Independent truths: closed-form point-to-line geometry on straight and L-shaped paths; the runout of a rectangle
of exceeding cells along a diagonal line, ``max (x + y) / sqrt 2``; priority-flood against the Planchon-Darboux
iteration (the minimal pit-free surface, computed another way); descents on a plane and a cone whose directions
are known; and AvaFrame's own runout of its Kot avalanche (shared data) along its thalweg.
"""

import math
from pathlib import Path as FsPath

import numpy as np
import pytest

from solver import thalweg
from solver.thalweg import (Path, fill_depressions, release_top, runout_along_path, steepest_descent_path,
                            travel_angle)

KOT = FsPath(__file__).resolve().parents[1] / ".." / "shared" / "data" / "avaframe_kot"


# ------------------------------------------------------------------------------------------------ projection

def test_on_a_straight_path_s_is_the_distance_along_the_line_and_d_the_perpendicular_distance():
    rng = np.random.default_rng(1)
    a, u, length = np.array([12.0, -7.0]), np.array([math.cos(0.6), math.sin(0.6)]), 250.0
    # collinear vertices, one repeated: the segmentation must not show in s or d
    cuts = [0.0, 40.0, 40.0, 170.0, length]
    path = Path(a + np.outer(cuts, u))
    assert path.length == pytest.approx(length) and path.s[-1] == pytest.approx(length)
    p = a + rng.uniform(-100, 350, (2000, 1)) * u + rng.uniform(-80, 80, (2000, 1)) * np.array([-u[1], u[0]])
    along = (p - a) @ u
    across = np.abs((p - a) @ np.array([-u[1], u[0]]))
    s, d = path.project(p[:, 0], p[:, 1])                       # extend=True: the line continues both ways
    np.testing.assert_allclose(s, along, atol=1e-9)
    np.testing.assert_allclose(d, across, atol=1e-9)
    s, d = path.project(p[:, 0], p[:, 1], extend=False)         # clipped: beyond the ends, the end vertex
    clipped = np.clip(along, 0.0, length)
    np.testing.assert_allclose(s, clipped, atol=1e-9)
    np.testing.assert_allclose(d, np.hypot(along - clipped, across), atol=1e-9)


def test_an_l_shaped_path_projects_points_by_the_corner_and_past_the_ends():
    path = Path([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0]])     # east 100 m, then north 100 m
    px = np.array([90.0, 95.0, 110.0, 103.0, -20.0])
    py = np.array([5.0, 8.0, -10.0, 130.0, 4.0])
    s, d = path.project(px, py)
    # inside the corner: (90, 5) is 5 m from the first leg, 10 m from the second: s on the first leg
    # (95, 8) is 8 m from the first leg, 5 m from the second (at y = 8): s = 100 + 8
    # outside the corner: (110, -10) is nearest the corner vertex itself
    # (103, 130) is 30 m past the end, 3 m beside the second leg's line; (-20, 4) is 20 m behind the start
    np.testing.assert_allclose(s, [90.0, 108.0, 100.0, 230.0, -20.0], atol=1e-12)
    np.testing.assert_allclose(d, [5.0, 5.0, math.hypot(10, 10), 3.0, 4.0], atol=1e-12)
    s, d = path.project(px, py, extend=False)
    np.testing.assert_allclose(s, [90.0, 108.0, 100.0, 200.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(d[3:], [math.hypot(3, 30), math.hypot(20, 4)], atol=1e-12)


def test_the_ray_past_the_end_does_not_capture_a_point_nearer_the_path():
    # the last leg heads south towards the first one; its ray crosses the first leg at (50, 0)
    path = Path([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [50.0, 100.0], [50.0, 20.0]])
    s, d = path.project(50.0, 3.0)
    assert (float(s), float(d)) == pytest.approx((50.0, 3.0))
    s, d = path.project(50.0, 10.0)                             # 10 m past the end, 10 m above the first leg
    assert float(d) == pytest.approx(10.0)


def test_projection_in_chunks_equals_projection_at_once(monkeypatch):
    rng = np.random.default_rng(2)
    path = Path(np.cumsum(rng.uniform(-10, 30, (40, 2)), axis=0))
    p = rng.uniform(-50, 700, (3000, 2))
    whole = path.project(p[:, 0], p[:, 1])
    monkeypatch.setattr(thalweg, "_PAIRS_PER_CHUNK", 1000)
    parts = path.project(p[:, 0], p[:, 1])
    np.testing.assert_array_equal(whole[0], parts[0])
    np.testing.assert_array_equal(whole[1], parts[1])
    s, d = path.project(p[:50, 0].reshape(5, 10), p[:50, 1].reshape(5, 10))
    assert s.shape == d.shape == (5, 10)


def test_point_at_inverts_project_along_the_extended_path():
    path = Path([[0.0, 0.0], [30.0, 40.0], [30.0, 40.0], [90.0, 40.0]])
    s = np.linspace(-40.0, path.length + 40.0, 57)
    x, y = path.point_at(s)
    back, d = path.project(x, y)
    np.testing.assert_allclose(back, s, atol=1e-9)
    np.testing.assert_allclose(d, 0.0, atol=1e-9)
    assert path.point_at(-10.0, extend=False) == (0.0, 0.0)


@pytest.mark.parametrize("xy, match", [([[0.0, 0.0]], "n >= 2"), ([0.0, 1.0, 2.0], r"\(n, 2\)"),
                                       ([[0.0, 0.0], [np.nan, 1.0]], "finite"),
                                       ([[1.0, 2.0], [1.0, 2.0]], "zero total length")])
def test_a_bad_polyline_is_refused_naming_xy(xy, match):
    with pytest.raises(ValueError, match=f"xy.*{match}"):
        Path(xy)


# ------------------------------------------------------------------------------------------------ runout

def _grid(nx=80, ny=60, dx=2.0, dy=3.0):
    return (np.arange(nx) + 0.5) * dx, (np.arange(ny) + 0.5) * dy


def test_runout_of_a_rectangle_along_a_diagonal_path_is_its_closed_form():
    x, y = _grid()
    path = Path([[0.0, 0.0], [150.0, 150.0]])                    # s = (x + y) / sqrt 2, d = |x - y| / sqrt 2
    peak = np.zeros((len(y), len(x)))
    j1, j2, i1, i2 = 10, 24, 12, 30
    peak[j1:j2 + 1, i1:i2 + 1] = 2.0
    peak[j1, i1] = np.nan                                        # NaN never exceeds
    r = runout_along_path(peak, x, y, path, 1.0)
    s_max = (x[i2] + y[j2]) / math.sqrt(2)
    assert r["runout_s"] == pytest.approx(s_max, abs=1e-9)
    assert r["rear_s"] == pytest.approx((x[i1 + 1] + y[j1]) / math.sqrt(2), abs=1e-9)   # (j1, i1) is NaN
    assert (r["runout_x"], r["runout_y"]) == pytest.approx((s_max / math.sqrt(2), s_max / math.sqrt(2)))
    cells = (j2 - j1 + 1) * (i2 - i1 + 1) - 1
    assert r["affected_cells"] == cells and r["affected_area"] == pytest.approx(cells * 2.0 * 3.0)
    assert r["runout_cell"] == (j2, i2)

    # a patch far from the line, further along it: counted without a corridor, left out with one
    peak[2:5, 70:75] = 5.0                                       # x ~ 141..149, y ~ 7.5..13.5: ~95 m off the line
    far = runout_along_path(peak, x, y, path, 1.0)
    assert far["runout_s"] == pytest.approx((x[74] + y[4]) / math.sqrt(2))
    assert far["affected_cells"] == cells + 15
    near = runout_along_path(peak, x, y, path, 1.0, corridor=60.0)
    assert near["runout_s"] == pytest.approx(s_max) and near["affected_cells"] == cells

    # valid leaves out the top row of the rectangle
    valid = np.ones(peak.shape, dtype=bool)
    valid[j2, :] = False
    v = runout_along_path(peak, x, y, path, 1.0, corridor=60.0, valid=valid)
    assert v["runout_s"] == pytest.approx((x[i2] + y[j2 - 1]) / math.sqrt(2))
    assert v["affected_cells"] == cells - (i2 - i1 + 1)


def test_runout_past_the_last_vertex_is_not_clipped_unless_asked():
    x, y = _grid()
    path = Path([[0.0, 0.0], [40.0, 40.0]])                      # ends at s = 56.6 m, the patch reaches 72.5 m
    peak = np.zeros((len(y), len(x)))
    peak[5:21, 5:21] = 1.0
    s_max = (x[20] + y[20]) / math.sqrt(2)
    assert runout_along_path(peak, x, y, path, 0.5)["runout_s"] == pytest.approx(s_max)
    assert runout_along_path(peak, x, y, path, 0.5, extend=False)["runout_s"] == pytest.approx(path.length)


def test_nothing_above_the_threshold_gives_nan_runout_and_no_area():
    x, y = _grid(10, 8)
    r = runout_along_path(np.zeros((8, 10)), x, y, Path([[0.0, 0.0], [10.0, 5.0]]), 0.1)
    assert math.isnan(r["runout_s"]) and math.isnan(r["rear_s"]) and math.isnan(r["runout_x"])
    assert r["affected_area"] == 0.0 and r["affected_cells"] == 0 and r["runout_cell"] is None


@pytest.mark.parametrize("kw, match", [(dict(peak=np.zeros((7, 10))), r"peak has shape \(7, 10\).*\(8, 10\)"),
                                       (dict(x=np.array([0.0, 1.0, 3.0] + [4.0] * 7)), "x must be increasing"),
                                       (dict(threshold=np.nan), "threshold must be a finite"),
                                       (dict(corridor=-1.0), "corridor must be None"),
                                       (dict(valid=np.ones((8, 10))), "valid must be a boolean"),
                                       (dict(path=[[0, 0], [1, 1]]), "path must be a solver.thalweg.Path")])
def test_runout_arguments_are_checked(kw, match):
    x, y = _grid(10, 8)
    args = dict(peak=np.zeros((8, 10)), x=x, y=y, path=Path([[0.0, 0.0], [10.0, 5.0]]), threshold=0.1)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        runout_along_path(**args)


def test_travel_angle_and_the_top_of_the_release():
    assert travel_angle(1000.0, 0.0, 900.0, 100.0) == pytest.approx(45.0)
    assert travel_angle(1000.0, 50.0, 1000.0 - 100.0 * math.tan(math.radians(30)), 150.0) == pytest.approx(30.0)
    assert math.isnan(travel_angle(1000.0, 100.0, 900.0, 100.0))
    np.testing.assert_allclose(travel_angle(1000.0, 0.0, [900.0, 950.0], [100.0, -1.0]), [45.0, np.nan])

    x, y = _grid(20, 10, 5.0, 5.0)
    z = 500.0 - 0.4 * x[None, :] + 0.0 * y[:, None]              # falls eastwards
    depth = np.zeros_like(z)
    depth[3:6, 4:8] = 1.0
    path = Path([[0.0, 10.0], [100.0, 10.0]])                    # along y = 10
    zt, st, xt, yt = release_top(depth, z, x, y, path)
    assert (zt, st, xt, yt) == pytest.approx((z[3, 4], x[4], x[4], y[3]))     # west edge, first row of it
    assert all(math.isnan(v) for v in release_top(np.zeros_like(z), z, x, y, path))


# ------------------------------------------------------------------------------------------------ descent

def _planchon_darboux(z, ok):
    """Minimal pit-free surface by the Planchon & Darboux (2001) iteration: start at +inf off the edge of the valid
    area and lower each cell to max(z, lowest neighbour) until nothing changes."""
    ny, nx = z.shape
    okp = np.pad(ok, 1, constant_values=False)
    edge = np.zeros_like(ok)
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            edge |= ~okp[1 + dj:ny + 1 + dj, 1 + di:nx + 1 + di]
    edge &= ok
    w = np.where(edge, z, np.inf)
    w[~ok] = np.inf
    while True:
        wp = np.pad(w, 1, constant_values=np.inf)
        low = np.full_like(w, np.inf)
        for dj in (-1, 0, 1):
            for di in (-1, 0, 1):
                if dj or di:
                    low = np.minimum(low, wp[1 + dj:ny + 1 + dj, 1 + di:nx + 1 + di])
        new = np.where(ok & ~edge, np.maximum(z, np.minimum(w, low)), w)
        if np.array_equal(new, w):
            return np.where(ok, w, np.nan), edge
        w = new


def test_priority_flood_is_the_minimal_pit_free_surface_and_drains_everywhere():
    rng = np.random.default_rng(3)
    z = rng.uniform(0.0, 10.0, (25, 30))
    z[8:12, 5:9] = np.nan                                        # a hole in the DEM: its rim is an outlet too
    valid = np.ones(z.shape, dtype=bool)
    valid[20:, 20:] = False
    ok = valid & np.isfinite(z)
    filled = fill_depressions(z, valid)
    ref, edge = _planchon_darboux(z, ok)
    assert np.isnan(filled[~ok]).all()
    assert (filled[ok] >= z[ok]).all()
    np.testing.assert_allclose(filled[ok], ref[ok], rtol=0, atol=1e-9)
    assert (filled[edge] == z[edge]).all()
    assert (ref[ok] > z[ok]).sum() > 20                          # the random field has depressions to fill
    # off the edge every cell has a strictly lower neighbour: a walk never stops there
    fp = np.pad(filled, 1, constant_values=np.nan)
    lower = np.zeros(z.shape, dtype=bool)
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            with np.errstate(invalid="ignore"):
                lower |= fp[1 + dj:26 + dj, 1 + di:31 + di] < filled
    assert lower[ok & ~edge].all()


def _plane(nx=40, ny=21, d=10.0, slope=0.5):
    x, y = (np.arange(nx) - 0.5) * d, (np.arange(ny) + 3.0) * d
    return x, y, (x[-1] - x)[None, :] * slope + 0.0 * y[:, None] + 100.0


def test_descent_on_a_plane_runs_straight_downslope_through_a_pit_to_the_edge():
    x, y, z = _plane()
    j0 = 10
    z[j0 - 2:j0 + 3, 15:20] -= 40.0                              # a pit 5 cells wide, all below its rim
    filled = fill_depressions(z)
    pit = np.zeros(z.shape, dtype=bool)
    pit[j0 - 2:j0 + 3, 15:20] = True
    assert (filled[~pit] == z[~pit]).all()
    spill = z[j0, 20]                                            # the pit fills to its downslope rim
    assert (filled[pit] > spill).all() and (filled[pit] < spill + 1e-9).all()
    path = steepest_descent_path(z, x, y, (x[3] + 2.0, y[j0] - 3.0))
    np.testing.assert_array_equal(path.xy, np.column_stack((x[3:], np.full(len(x) - 3, y[j0]))))


def test_descent_stops_at_the_edge_of_the_valid_area():
    x, y, z = _plane()
    z[:, 30:] = np.nan
    path = steepest_descent_path(z, x, y, (x[2], y[5]))
    np.testing.assert_array_equal(path.xy[:, 0], x[2:30])
    x, y, z = _plane()
    valid = np.ones(z.shape, dtype=bool)
    valid[:, 25:] = False
    assert steepest_descent_path(z, x, y, (x[2], y[5]), valid=valid).xy[-1, 0] == x[24]
    assert len(steepest_descent_path(z, x, y, (x[2], y[5]), max_steps=4).s) == 5


@pytest.mark.parametrize("angle", [10.0, 29.0, 61.0, 100.0, 200.0, 313.0])
def test_descent_on_a_cone_runs_outwards_from_the_apex(angle):
    n, d = 81, 5.0
    x = y = (np.arange(n) - 40) * d
    r = np.hypot(x[None, :], y[:, None])
    z = 1500.0 - 0.7 * r
    a = math.radians(angle)
    path = steepest_descent_path(z, x, y, (26.0 * math.cos(a), 26.0 * math.sin(a)))
    rr = np.hypot(path.xy[:, 0], path.xy[:, 1])
    zz = 1500.0 - 0.7 * rr
    assert (np.diff(rr) > 0).all() and (np.diff(zz) < 0).all()
    end = path.xy[-1]
    assert end[0] in (x[0], x[-1]) or end[1] in (y[0], y[-1])   # it reaches the grid edge
    # each D8 step is the one of the 8 closest to the radial direction: within 22.5 degrees of it, plus under half
    # a degree where the longer diagonal step gains from the cone's curvature (l sin^2 b / 2r at r = 26 m); and
    # moving along it turns the radial direction towards it, so the end stays within that angle of the start
    step = np.diff(path.xy, axis=0)
    radial = path.xy[:-1] / rr[:-1, None]
    cos = np.einsum("ij,ij->i", step, radial) / np.hypot(step[:, 0], step[:, 1])
    assert (cos > math.cos(math.radians(23.0))).all()
    assert np.hypot(*(path.xy[-1] / rr[-1] - path.xy[0] / rr[0])) < 2 * math.sin(math.radians(23.0) / 2)


def test_descent_start_is_checked():
    x, y, z = _plane()
    with pytest.raises(ValueError, match="start_xy .* is off the grid"):
        steepest_descent_path(z, x, y, (x[-1] + 30.0, y[3]))
    z2 = z.copy()
    z2[4, 4] = np.nan
    with pytest.raises(ValueError, match=r"start_xy .*\(j=4, i=4\), which is not valid"):
        steepest_descent_path(z2, x, y, (x[4], y[4]))
    with pytest.raises(ValueError, match="on the edge of the grid"):
        steepest_descent_path(z, x, y, (x[0], y[4]))
    with pytest.raises(ValueError, match="max_steps must be"):
        steepest_descent_path(z, x, y, (x[4], y[4]), max_steps=0)


# ------------------------------------------------------------------------------------------------ Kot

def _read_asc(path):
    header = {}
    with open(path) as f:
        for _ in range(6):
            key, value = f.readline().split()
            header[key.lower()] = float(value)
    a = np.loadtxt(path, skiprows=6)[::-1]                       # the file runs north to south
    a[a == header["nodata_value"]] = np.nan
    c = header["cellsize"]
    x = header["xllcorner"] + (np.arange(a.shape[1]) + 0.5) * c
    y = header["yllcorner"] + (np.arange(a.shape[0]) + 0.5) * c
    return a, x, y


def _first_shape(path):
    """Vertices of the first line, or of the first polygon's outer ring, of a vector file (the geo extra)."""
    pyogrio = pytest.importorskip("pyogrio", reason="reading shapefiles needs the geo extra")
    shapely = pytest.importorskip("shapely", reason="reading shapefiles needs the geo extra")
    geom = shapely.from_wkb(pyogrio.raw.read(path)[2][0])
    if geom.geom_type == "MultiPolygon":
        geom = geom.geoms[0]
    return np.asarray((geom.exterior if geom.geom_type == "Polygon" else geom).coords)[:, :2]


def _inside(poly, px, py):
    """Even-odd ray casting of points against a polygon ring (numpy, no GIS library)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    cross = (a[:, 1][None] > py[:, None]) != (b[:, 1][None] > py[:, None])
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = a[:, 0] + (py[:, None] - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (cross & (px[:, None] < xi)).sum(axis=1) % 2 == 1


def test_kot_runout_along_path_aimec_matches_avaframe():
    if not KOT.is_dir():
        pytest.skip(f"the shared AvaFrame Kot data are not here ({KOT.resolve()})")
    pft, x, y = _read_asc(KOT / "avaframe_mu0.5" / "pft.asc")
    path = Path(_first_shape(KOT / "path" / "path_aimec.shp"))
    tol = 5.0 * math.sqrt(2)                                     # one cell diagonal: both sample cell centres
    r01 = runout_along_path(pft, x, y, path, 0.1)
    r1 = runout_along_path(pft, x, y, path, 1.0)
    assert abs(r01["runout_s"] - 1551.0) < tol                   # README: AvaFrame 1 551 m (its ana3AIMEC 1 549)
    assert abs(r1["runout_s"] - 1540.0) < tol
    # the README's areas are map areas (cells x 25 m^2), to its rounding
    assert abs(r01["affected_area"] / 1e4 - 11.85) <= 0.006 and abs(r1["affected_area"] / 1e4 - 6.17) <= 0.006

    z, _, _ = _read_asc(KOT / "dem_5m.asc")
    ring = _first_shape(KOT / "release" / "relKot.shp")
    gx, gy = np.meshgrid(x, y)
    released = _inside(ring, gx.ravel(), gy.ravel()).reshape(z.shape)
    z_top, s_top, _, _ = release_top(released.astype(float), z, x, y, path)
    assert abs(z_top - 2022.0) < 1.0                              # README: top of the release at z 2 022 m
    i = int(np.rint((r01["runout_x"] - x[0]) / 5.0))
    j = int(np.rint((r01["runout_y"] - y[0]) / 5.0))
    assert abs(travel_angle(z_top, s_top, z[j, i], r01["runout_s"]) - 31.6) < 0.2     # README: 31.6 degrees
