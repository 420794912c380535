"""Real-terrain studies from GIS files: a DEM with NODATA and a CRS, a release polygon, walls, a thalweg, paths
relative to the study file, runout along the path on a north-running slope, scores, and maps out with the CRS."""

import math
import os

import numpy as np
import pytest

pytest.importorskip("pyogrio")
pytest.importorskip("shapely")
rasterio = pytest.importorskip("rasterio")

import pyogrio  # noqa: E402
import shapely  # noqa: E402

from ensemble.cli import main  # noqa: E402
from ensemble.inputs import member_path, member_scene  # noqa: E402
from ensemble.study import load_study  # noqa: E402
from ensemble.task import run_member  # noqa: E402
from solver.terrain import write_ascii_grid  # noqa: E402

CRS = "EPSG:31287"
DX = 5.0


def _wkt():
    return rasterio.crs.CRS.from_epsg(31287).to_wkt()


def north_slope(nx=24, ny=90):
    """A slope falling northwards at 30 degrees onto a flat run-out, with NODATA in the north-east corner and
    along the west edge: what a DEM clipped to a catchment looks like."""
    y = (np.arange(ny) + 0.5) * DX
    drop = np.tan(np.radians(30.0)) * np.clip(250.0 - y, 0.0, None)
    z = np.tile((1000.0 + drop)[:, None], (1, nx))
    z[70:, 18:] = np.nan
    z[:, 0] = np.nan
    return z


def _write_vector(path, geoms, fields=None, crs=CRS):
    fields = fields or {}
    pyogrio.raw.write(path, shapely.to_wkb(geoms), list(fields.values()) if fields else [],
                      list(fields) if fields else [], geometry_type=geoms[0].geom_type, crs=crs,
                      driver="GPKG" if str(path).endswith(".gpkg") else None)


def make_case(folder, thalweg=True, walls=False, extra="", release_crs=CRS):
    data = folder / "data"
    data.mkdir(parents=True)
    x0, y0 = 100000.0, 300000.0
    write_ascii_grid(data / "dem.asc", north_slope(), dx=DX, x0=x0, y0=y0, nodata=-9999.0, crs=_wkt())
    release = shapely.box(x0 + 35.0, y0 + 20.0, x0 + 85.0, y0 + 60.0)
    _write_vector(data / "release.gpkg", np.array([release]), {"thickness": np.array([1.5])}, crs=release_crs)
    if thalweg:     # drawn uphill on purpose: the study takes it downhill
        line = shapely.LineString([(x0 + 60.0, y0 + 440.0), (x0 + 60.0, y0 + 2.5)])
        _write_vector(data / "path.gpkg", np.array([line]))
    if walls:       # a dam across the run-out
        dam = shapely.LineString([(x0 + 5.0, y0 + 330.0), (x0 + 120.0, y0 + 330.0)])
        _write_vector(data / "dam.gpkg", np.array([dam]))
    study = folder / "study.toml"
    study.write_text(f'''name = "north"
[scene]
dem = "data/dem.asc"
release_polygons = "data/release.gpkg"
{'thalweg = "data/path.gpkg"' if thalweg else ''}
{'walls = "data/dam.gpkg"' if walls else ''}
[material]
rheology = "coulomb"
phi_bed = 24.0
[numerics]
t_end = 60.0
[outputs]
maps = ["max_depth", "thickness"]
threshold = 0.05
peak_threshold = 0.1
{extra}
''')
    return study


def test_study_files_resolve_against_the_study_and_build_the_scene(tmp_path, monkeypatch):
    study_file = make_case(tmp_path / "case", walls=True)
    monkeypatch.chdir(tmp_path)          # not the study's folder
    study = load_study(study_file)
    sc = member_scene(study, study.nominal_values())
    t = sc.terrain
    assert t.crs and rasterio.crs.CRS.from_wkt(t.crs).to_epsg() == 31287
    X, Y = np.meshgrid(t.x - 100000.0, t.y - 300000.0)
    inside = (X > 35.0) & (X < 85.0) & (Y > 20.0) & (Y < 60.0)
    np.testing.assert_array_equal(sc.depth > 0.0, inside)
    assert np.all(sc.depth[inside] == 1.5)
    # the dam: one cell thick across every column with data, and no gap a flow could pass diagonally
    dam_rows = np.flatnonzero(sc.walls[:, 5])
    assert dam_rows.tolist() == [65] or dam_rows.tolist() == [65, 66]
    assert sc.walls[65, 1:24].all()
    assert np.array_equal(sc.sinks, ~t.valid_mask & ~sc.walls)
    path = member_path(study, sc)
    assert path.xy[0, 1] < path.xy[-1, 1] and path.xy[0, 1] - 300000.0 < 10.0      # taken downhill


def test_bad_gis_inputs_are_named(tmp_path):
    study_file = make_case(tmp_path / "a", release_crs="EPSG:4326")
    with pytest.raises(ValueError, match="scene.release_polygons: .* another CRS than the DEM"):
        member_scene(load_study(study_file), {})
    study_file = make_case(tmp_path / "b")
    text = study_file.read_text().replace('phi_bed = 24.0', 'phi_bed = 24.0').replace(
        '[scene]\n', '[scene]\nrelease_attribute = "depth"\n')
    study_file.write_text(text)
    with pytest.raises(ValueError, match="scene.release_polygons: .* has no attribute 'depth'"):
        member_scene(load_study(study_file), {})
    (tmp_path / "b" / "data" / "path.gpkg").write_text("not a vector file")
    with pytest.raises(ValueError, match="scene.thalweg: .* not a vector file"):
        member_path(load_study(study_file), member_scene(load_study(make_case(tmp_path / "c")), {}))


def _independent_runout(max_depth, terrain, threshold, y_start):
    """Along a straight north-running path from y_start the runout is the northern edge of the footprint."""
    hit = (max_depth > threshold) & terrain.valid_mask
    j = np.flatnonzero(hit.any(axis=1))[-1]
    return terrain.y[j] - y_start


@pytest.mark.parametrize("thalweg", [True, False])
def test_runout_of_a_north_running_avalanche_is_measured_along_its_path(tmp_path, thalweg):
    study = load_study(make_case(tmp_path / "case", thalweg=thalweg))
    ds = run_member(study, 0, study.nominal_values(), 0).isel(member=0)
    assert int(ds.status) == 1, ds.attrs["reason"]
    sc = member_scene(study, {})
    path = member_path(study, sc)
    from solver import simulate
    r = simulate(sc, study.member_material({}), 60.0, deposit_threshold=0.05)
    expected = _independent_runout(r.max_depth, sc.terrain, 0.1, path.xy[0, 1])
    # the thalweg runs along cell centres (x = 62.5 or 60 m): the path's s is the cell's y less the start
    assert float(ds.runout_peak) == pytest.approx(expected, abs=0.5 * DX)
    assert 250.0 < float(ds.runout_peak) < 440.0          # beyond the foot of the slope, on the flat
    top = sc.terrain.z[sc.depth > 0].max()
    j_run = int(np.argmin(np.abs(sc.terrain.y - (path.xy[0, 1] + float(ds.runout_peak)))))
    drop = top - sc.terrain.z[j_run, 12]
    y_top = sc.terrain.y[np.flatnonzero((sc.depth > 0).any(axis=1))[0]]
    angle = math.degrees(math.atan2(drop, path.xy[0, 1] + float(ds.runout_peak) - y_top))
    assert float(ds.travel_angle_peak) == pytest.approx(angle, abs=1.0)
    assert 15.0 < float(ds.travel_angle_peak) < 30.0       # a Coulomb flow stops below its friction angle's line
    assert float(ds.affected_area) == pytest.approx(np.count_nonzero(r.max_depth > 0.1) * DX * DX)
    assert float(ds.mass_error) < 1e-12


def test_ensemble_store_scores_and_exports_maps_with_the_crs(tmp_path, capsys):
    case = tmp_path / "case"
    study_file = make_case(case)
    # the reference: the nominal member's own peak depth, so its scores must be perfect
    study = load_study(study_file)
    from solver import simulate
    sc = member_scene(study, {})
    r = simulate(sc, study.member_material({}), 60.0, deposit_threshold=0.05)
    t = sc.terrain
    write_ascii_grid(case / "data" / "ref.asc", np.where(t.valid_mask, r.max_depth, np.nan), dx=DX,
                     x0=t.x[0] - 2.5, y0=t.y[0] - 2.5)
    text = study_file.read_text() + ('[score]\nreference = "data/ref.asc"\nthreshold = 0.1\n'
                                      '[parameters]\nphi_bed = { values = [24.0, 28.0] }\n[design]\nkind = "grid"\n')
    study_file.write_text(text)
    store = tmp_path / "north.zarr"
    assert main(["run", str(study_file), "--out", str(store), "--workers", "1"]) == 0
    import xarray as xr
    ds = xr.open_zarr(store)
    assert ds.crs.attrs["crs_wkt"] == t.crs and ds.max_depth.attrs["grid_mapping"] == "crs"
    rioxarray = pytest.importorskip("rioxarray")           # the geo extra: rioxarray reads the CF grid mapping
    assert rioxarray is not None and ds.max_depth.rio.crs.to_epsg() == 31287
    assert ds.max_depth.rio.bounds() == (100000.0, 300000.0, 100000.0 + 24 * DX, 300000.0 + 90 * DX)
    m0 = int(np.flatnonzero(ds.phi_bed.values == 24.0)[0])
    assert float(ds.csi[m0]) == 1.0 and float(ds.hss[m0]) == 1.0 and float(ds.fpr[m0]) == 0.0
    m1 = 1 - m0
    assert float(ds.csi[m1]) < 1.0 and float(ds.tpr[m1]) < 1.0    # more friction: a shorter, smaller footprint
    assert float(ds.runout_peak[m1]) < float(ds.runout_peak[m0])

    out = tmp_path / "maps"
    assert main(["export", str(store), "--to", str(out)]) == 0
    with rasterio.open(out / "max_depth_exceedance.tif") as src:
        assert src.crs.to_epsg() == 31287
        assert src.transform.a == DX and src.transform.c == 100000.0 and src.transform.f == 300000.0 + 90 * DX
        frac = src.read(1)[::-1]
    both = (ds.max_depth.values > 0.1).mean(axis=0)
    np.testing.assert_allclose(frac, both, atol=1e-7)
    assert set(np.unique(frac)) <= {0.0, 0.5, 1.0}
    with rasterio.open(out / f"max_depth_member{m0:05d}.tif") as src:
        np.testing.assert_allclose(src.read(1)[::-1], ds.max_depth.values[m0], equal_nan=True)
    assert main(["export", str(store), "--to", str(tmp_path / "asc"), "--format", "asc", "--members", "none"]) == 0
    assert (tmp_path / "asc" / "thickness_q50.prj").read_text() == t.crs
    assert not list((tmp_path / "asc").glob("*member*"))
    assert main(["plot", str(store), "--out", str(tmp_path / "plots")]) == 0
    assert (tmp_path / "plots" / "affected_exceedance.png").stat().st_size > 10_000     # over a hillshade
    np.testing.assert_allclose(ds.thalweg_y.values[[0, -1]] - 300000.0, [2.5, 440.0])  # stored downhill
    assert main(["export", str(store), "--to", str(study_file)]) == 2      # a file, not a folder
    assert "--to must name a folder" in capsys.readouterr().err
    assert os.path.exists(store)


def test_geotiff_dem_with_nodata_and_crs(tmp_path):
    from rasterio.transform import Affine
    z = north_slope()
    path = tmp_path / "dem.tif"
    with rasterio.open(path, "w", driver="GTiff", height=z.shape[0], width=z.shape[1], count=1, dtype="float32",
                       crs=CRS, transform=Affine(DX, 0.0, 100000.0, 0.0, -DX, 300000.0 + z.shape[0] * DX),
                       nodata=-9999.0) as dst:
        dst.write(np.where(np.isfinite(z), z, -9999.0).astype(np.float32)[::-1], 1)
    from solver import Terrain
    t = Terrain.from_file(path)
    np.testing.assert_array_equal(t.valid_mask, np.isfinite(z))
    np.testing.assert_allclose(t.z[t.valid_mask], z[np.isfinite(z)], rtol=1e-6)
    assert t.x[0] == 100002.5 and t.y[0] == 300002.5 and rasterio.crs.CRS.from_wkt(t.crs).to_epsg() == 31287


def test_vector_files_without_the_geo_extra_say_what_to_install(tmp_path, monkeypatch):
    import sys
    study = load_study(make_case(tmp_path / "case"))
    monkeypatch.setitem(sys.modules, "pyogrio", None)        # as if not installed
    with pytest.raises(ValueError, match=r"scene.release_polygons: reading vector files needs the optional geo "
                                         r"extra \(pip install '.\[geo\]'\)"):
        member_scene(study, {})


def test_a_dem_without_a_prj_takes_the_crs_the_study_declares(tmp_path):
    study_file = make_case(tmp_path / "case")
    (tmp_path / "case" / "data" / "dem.prj").unlink()
    assert member_scene(load_study(study_file), {}).terrain.crs == ""
    study_file.write_text(study_file.read_text().replace("[scene]\n", '[scene]\ncrs = "EPSG:31287"\n'))
    t = member_scene(load_study(study_file), {}).terrain
    assert rasterio.crs.CRS.from_wkt(t.crs).to_epsg() == 31287
    write_ascii_grid(tmp_path / "case" / "data" / "dem.asc", north_slope(), dx=DX, x0=100000.0, y0=300000.0,
                     crs=rasterio.crs.CRS.from_epsg(4326).to_wkt())
    with pytest.raises(ValueError, match="scene.crs: 'EPSG:31287' differs from the CRS the DEM's own file names"):
        member_scene(load_study(study_file), {})
