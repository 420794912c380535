"""Parameters are declared once (the fields of Material and PorePressure, the numerics fields, volume_scale): the
solver's validation, the study file's validation, the store's attributes and the README table all agree."""

import math
import re
from pathlib import Path

import pytest

from ensemble.schema import PARAMETERS, markdown_table
from ensemble.study import Study, load_study
from ensemble.task import parameter_attrs
from solver import Dilatancy, Material, PorePressure

ROOT = Path(__file__).resolve().parents[1]
SOLVER_CLASSES = {"material": Material, "pore_pressure": PorePressure, "dilatancy": Dilatancy}


def _study(parameters, experiment="usgs_flume_unconfined", **extra):
    return Study.model_validate(dict(name="s", scene=dict(experiment=experiment), parameters=parameters, **extra))


def _study_accepts(name, value) -> bool:
    try:
        _study({name: value})
    except ValueError:
        return False
    return True


def _solver_accepts(name, value) -> bool:
    p = PARAMETERS[name]
    kw = {name: value}
    if name == "phi_bed":
        kw["phi_int"] = 89.0          # the cross-field rule phi_bed <= phi_int is not a range
    if name == "phi_int":
        kw["phi_bed"] = 0.0
    if name == "rho_f":
        kw["rho"] = 1e5               # nor rho_f <= rho
    try:
        SOLVER_CLASSES[p.group](**kw)
    except ValueError:
        return False
    return True


def _edges(p):
    """Values on and just beyond both ends of a parameter's range."""
    out = []
    for b in (p.lo, p.hi):
        if math.isfinite(b):
            step = max(abs(b), 1.0) * 1e-9
            out += [b, b - step, b + step]
    return out + [math.nan, math.inf]


@pytest.mark.parametrize("name", [n for n, p in PARAMETERS.items() if p.group in SOLVER_CLASSES])
def test_a_study_accepts_exactly_the_values_the_solver_accepts(name):
    """Open and closed ends included (phi_int > 0, fluid_fraction < 1): the study's range is the solver's."""
    for v in _edges(PARAMETERS[name]):
        assert _study_accepts(name, v) == _solver_accepts(name, v), (name, v)


def test_every_numeric_solver_field_is_a_parameter_with_its_declaration():
    for group, cls in SOLVER_CLASSES.items():
        for f in cls.__dataclass_fields__.values():
            if "range" not in f.metadata:
                continue
            p = PARAMETERS[f.name]
            assert (p.group, p.units, (p.lo, p.hi), p.doc, p.default) == \
                (group, f.metadata["units"], f.metadata["range"], f.metadata["doc"], f.default)


def test_the_open_ends_of_the_papers_ranges():
    assert not _study_accepts("phi_int", 0.0) and _study_accepts("phi_int", 1e-3)
    assert not _study_accepts("fluid_fraction", 1.0) and _study_accepts("fluid_fraction", 0.999)
    assert _study_accepts("d_body", 50.0) and _study_accepts("ramp_time", 500.0)   # the solver's [0, inf)
    with pytest.raises(ValueError, match=r"parameters.phi_int = 0.0 lies outside its allowed range \(0, 89\]"):
        _study({"phi_int": {"dist": "uniform", "low": 0.0, "high": 40.0}})


def test_pore_pressure_validation_names_the_field_and_its_range():
    with pytest.raises(ValueError, match=r"d_body must lie in \[0, inf\), got -1.0"):
        PorePressure(d_body=-1.0)
    with pytest.raises(ValueError, match=r"ramp_time must lie in \[0, inf\), got nan"):
        PorePressure(ramp_time=math.nan)
    with pytest.raises(ValueError, match=r"lambda_hydrostatic must lie in \[0, 1\], got 1.5"):
        PorePressure(lambda_hydrostatic=1.5)
    assert PorePressure(lambda_hydrostatic=None).lambda_hydrostatic is None
    assert PorePressure(d_snout=3).d_snout == 3.0 and isinstance(PorePressure(d_snout=3).d_snout, float)


def test_numerics_parameters_are_declared_with_the_numerics_model():
    assert (PARAMETERS["cfl"].lo_open, PARAMETERS["cfl"].interval) == (True, "(0, 1]")
    assert PARAMETERS["order"].values == (1, 2)
    with pytest.raises(ValueError, match=r"(?s)numerics.cfl.*cfl must lie in \(0, 1\], got 1.5"):
        _study({}, numerics=dict(cfl=1.5))
    with pytest.raises(ValueError, match="order takes only the values 1 or 2"):
        _study({"order": {"dist": "uniform", "low": 1.0, "high": 2.0}})
    with pytest.raises(ValueError, match="parameters.order = 3.0 lies outside"):
        _study({"order": {"values": [1, 3]}})
    assert _study({"order": {"values": [1, 2]}}, design=dict(kind="grid")).parameters["order"].values == [1, 2]


def test_store_attributes_come_from_the_declaration():
    a = parameter_attrs("phi_int")
    assert a == dict(units="degree", long_name=PARAMETERS["phi_int"].doc, allowed_range="(0, 89]", valid_min=0.0,
                     valid_max=89.0)
    assert "valid_max" not in parameter_attrs("d_snout")          # no finite upper bound: none written


def test_readme_parameter_table_is_the_generated_one():
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- parameters: .*? -->\n(.*?)\n<!-- end of parameters -->", text, re.S)
    assert m, "the README has no generated parameter table"
    assert m.group(1) == markdown_table(), "regenerate the README table with: python -m ensemble.schema"
    for name in PARAMETERS:
        assert f"| `{name}` |" in m.group(1)


def _write(tmp_path, body):
    p = tmp_path / "s.toml"
    p.write_text('name = "s"\n' + body)
    return p


def test_a_pore_pressure_parameter_needs_a_pore_pressure_model(tmp_path):
    dry = _write(tmp_path, '[scene]\nexperiment = "sand_flume_wide"\n[parameters]\n'
                           'd_snout = { dist = "loguniform", low = 1e-3, high = 1e-1 }\n')
    with pytest.raises(ValueError, match=r"\['d_snout'\] belong to the pore-pressure model.*has none"):
        load_study(dry)
    wet = _write(tmp_path, '[scene]\nexperiment = "sand_flume_wide"\n[pore_pressure]\nramp_time = 0.5\n'
                           '[parameters]\nd_snout = { dist = "loguniform", low = 1e-3, high = 1e-1 }\n')
    s = load_study(wet)
    pp = s.member_pore_pressure({"d_snout": 0.05})
    assert (pp.d_snout, pp.ramp_time, pp.d_body) == (0.05, 0.5, PorePressure().d_body)


def test_the_dilatancy_model_is_chosen_by_its_scene_or_its_section(tmp_path):
    s = load_study(ROOT / "studies" / "usgs_flume_dilatancy.toml")
    values = dict(s.nominal_values(), permeability=3e-10, phi_bed=42.5)
    pp, mat = s.member_pore_pressure(values), s.member_material(values)
    assert isinstance(pp, Dilatancy) and pp.permeability == 3e-10 and pp.m0 == Dilatancy().m0
    assert mat.phi_bed == mat.phi_int == 42.5 and mat.earth_pressure == "isotropic"   # no internal friction
    section = _write(tmp_path, '[scene]\nexperiment = "usgs_flume_unconfined"\n[dilatancy]\nm0 = 0.58\n'
                               '[material]\nviscosity = 0.01\n')
    pp = load_study(section).member_pore_pressure({})
    assert isinstance(pp, Dilatancy) and pp.m0 == 0.58
    both = _write(tmp_path, '[scene]\nexperiment = "usgs_flume_unconfined"\n[dilatancy]\nm0 = 0.58\n'
                            '[pore_pressure]\nd_body = 1e-3\n')
    with pytest.raises(ValueError, match=r"\[pore_pressure\] sets the paper's closure.*dilatancy model"):
        load_study(both)
    wrong = _write(tmp_path, '[scene]\nexperiment = "usgs_flume_unconfined"\n[parameters]\n'
                             'permeability = { dist = "loguniform", low = 1e-12, high = 1e-8 }\n')
    with pytest.raises(ValueError, match=r"\['permeability'\] belong to the dilatancy model.*paper's closure"):
        load_study(wrong)
    closure = _write(tmp_path, '[scene]\nexperiment = "usgs_flume_dilatancy"\n[parameters]\n'
                               'd_snout = { dist = "loguniform", low = 1e-3, high = 1e-1 }\n')
    with pytest.raises(ValueError, match=r"\['d_snout'\] belong to the paper's pore-pressure closure"):
        load_study(closure)
    with pytest.raises(ValueError, match=r"unknown dilatancy field\(s\) \['k'\]"):
        load_study(_write(tmp_path, '[scene]\nexperiment = "usgs_flume_dilatancy"\n[dilatancy]\nk = 1e-9\n'))


@pytest.mark.parametrize("path", sorted((ROOT / "studies").glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_study_file_loads(path):
    study = load_study(path)
    assert study.name == path.stem and study.description


def test_unknown_material_and_pore_pressure_keys_are_named(tmp_path):
    with pytest.raises(ValueError, match=r"material: unknown material field\(s\) \['friction'\]"):
        load_study(_write(tmp_path, '[scene]\nexperiment = "sand_flume_wide"\n[material]\nfriction = 3.0\n'))
    with pytest.raises(ValueError, match=r"unknown pore_pressure field\(s\) \['initial'\]"):
        load_study(_write(tmp_path, '[scene]\nexperiment = "sand_flume_wide"\n[pore_pressure]\ninitial = 0.3\n'))


def test_a_study_section_overrides_the_experiments_model_field_by_field():
    s = _study({"lambda0": 0.8}, material=dict(rho=1900.0), pore_pressure=dict(d_body=1e-3))
    v = s.nominal_values()
    m, pp = s.member_material(v), s.member_pore_pressure(v)
    assert (m.phi_bed, m.rho, m.lambda0) == (28.0, 1900.0, 0.8)       # phi_bed: the experiment's (Table 1)
    assert (pp.d_body, pp.d_snout) == (1e-3, 1e-2)


def test_varying_the_cell_size_needs_no_maps():
    with pytest.raises(ValueError, match="parameters.dx varies the grid"):
        _study({"dx": {"values": [0.25, 0.5]}}, design=dict(kind="grid"))
    assert _study({"dx": {"values": [0.25, 0.5]}}, design=dict(kind="grid"), outputs=dict(maps=[]))


@pytest.mark.parametrize("scene, message", [
    ('experiment = "usgs_flume_unconfined"\nthalweg = "path.shp"', "scene.thalweg belongs to a DEM scene"),
    ('dem = "dem.asc"\nrelease_thickness = 1.0\nrelease_ellipse = { x = 1, y = 1, rx = 1, ry = 1, depth = 1 }',
     "scene.release_thickness is the thickness of scene.release_polygons"),
    ('dem = "dem.asc"\nrelease = "r.asc"\nrelease_polygons = "r.shp"', "got release, release_polygons"),
    ('dem = "dem.asc"\nrelease = "r.asc"\noutside = "sea"', "outside"),
])
def test_gis_scene_fields_are_checked_when_the_study_loads(tmp_path, scene, message):
    with pytest.raises(ValueError, match=message):
        load_study(_write(tmp_path, f"[scene]\n{scene}\n"))


def test_scene_files_are_relative_to_the_study_file(tmp_path, monkeypatch):
    (tmp_path / "sub").mkdir()
    p = tmp_path / "sub" / "s.toml"
    p.write_text('name = "s"\n[scene]\ndem = "data/dem.asc"\nrelease_polygons = "/abs/r.gpkg"\n'
                 'thalweg = "../path.gpkg"\n[score]\nreference = "ref.asc"\n')
    monkeypatch.chdir(tmp_path)
    s = load_study("sub/s.toml")
    assert s.scene.dem == str(tmp_path / "sub" / "data" / "dem.asc")
    assert s.scene.release_polygons == "/abs/r.gpkg"
    assert s.scene.thalweg == str(tmp_path / "sub" / ".." / "path.gpkg")
    assert s.score.reference == str(tmp_path / "sub" / "ref.asc")
