"""The corpus of malformed study files (issue 13): every one is refused by ``runout run`` with exit status 2 and one
line on stderr that names the field (or file) and what is allowed, no traceback, nothing written, and a store that
``--out`` names left exactly as it was.  The messages of the parameter specs and of quoted numbers have their own
tests (``test_hardening.py``); this is the breadth."""

import hashlib
from pathlib import Path

import pytest

from ensemble.cli import main

BASE = 'name = "s"\n[scene]\nexperiment = "slope"\n[numerics]\ndx = 0.02\nt_end = 1.0\n'

# (what is wrong, the study file, words the one-line message must hold)
CASES = [
    ("not toml", 'name = "s"\n[scene\n', ["not valid TOML"]),
    ("unknown top key", 'colour = "red"\n' + BASE, ["colour", "Extra inputs are not permitted"]),
    ("unknown section", BASE + '[materials]\nphi_bed = 30\n', ["materials"]),
    ("unknown material key", BASE + '[material]\nphi_bedd = 30\n', ["phi_bedd", "material"]),
    ("misspelt pore key", 'name = "s"\n[scene]\nexperiment = "usgs_flume_unconfined"\n[pore_pressure]\nd_snot = 0.01\n',
     ["d_snot", "pore_pressure"]),
    ("material out of range", BASE + '[material]\nphi_bed = 95\n', ["phi_bed", "95"]),
    ("material negative", BASE + '[material]\nrho = -1\n', ["rho", "-1"]),
    ("phi_bed > phi_int", BASE + '[material]\nphi_bed = 40\nphi_int = 30\n', ["phi_bed", "phi_int"]),
    ("cfl zero", BASE + 'cfl = 0.0\n', ["cfl", "0"]),
    ("cfl two", BASE + 'cfl = 2.0\n', ["cfl", "2"]),
    ("order three", BASE + 'order = 3\n', ["order", "3"]),
    ("split at first order", BASE + 'split = true\n', ["split", "order = 2"]),
    ("split not a boolean", BASE + 'order = 2\nsplit = "yes"\n', ["split"]),
    ("dx zero", BASE.replace("dx = 0.02", "dx = 0.0"), ["dx", "0"]),
    ("t_end inf", BASE.replace("t_end = 1.0", "t_end = inf"), ["t_end", "inf"]),
    ("t_end nan", BASE.replace("t_end = 1.0", "t_end = nan"), ["t_end", "nan"]),
    ("t_end negative", BASE.replace("t_end = 1.0", "t_end = -1.0"), ["t_end", "-1"]),
    ("wall time zero", BASE + 'wall_time_limit = 0\n', ["wall_time_limit", "0"]),
    ("threshold negative", BASE + '[outputs]\nthreshold = -1e-3\n', ["threshold", "-0.001"]),
    ("unknown map", BASE + '[outputs]\nmaps = ["thickness", "velocity"]\n', ["maps", "velocity"]),
    ("gauge off grid", BASE + '[outputs]\ngauges = [[100.0, 0.0]]\n', ["gauges", "100"]),
    ("gauge not a point", BASE + '[outputs]\ngauges = [[1.0]]\n', ["gauges"]),
    ("gauge_dt zero", BASE + '[outputs]\ngauges = [[0.5, 0.0]]\ngauge_dt = 0\n', ["gauge_dt", "0"]),
    ("unknown parameter", BASE + '[parameters]\nfriction = 30\n', ["friction"]),
    ("parameter out of range", BASE + '[parameters]\nphi_bed = { dist = "uniform", low = 20, high = 100 }\n',
     ["phi_bed", "100"]),
    ("low above high", BASE + '[parameters]\nphi_bed = { dist = "uniform", low = 30, high = 20 }\n',
     ["phi_bed", "low"]),
    ("loguniform zero", BASE + '[parameters]\nd_snout = { dist = "loguniform", low = 0, high = 1 }\n',
     ["d_snout", "low"]),
    ("sd negative", BASE + '[parameters]\nphi_bed = { dist = "normal", mean = 29.0, sd = -1 }\n', ["phi_bed", "sd"]),
    ("empty choice", BASE + '[parameters]\nphi_bed = { values = [] }\n', ["phi_bed", "values"]),
    ("bad label", BASE + '[parameters]\nrheology = { values = ["mixture", "bingham"] }\n', ["rheology", "bingham"]),
    ("distribution for order", BASE + '[parameters]\norder = { dist = "uniform", low = 1, high = 2 }\n', ["order"]),
    ("design kind", BASE + '[design]\nkind = "montecarlo"\n', ["kind", "montecarlo"]),
    ("design n zero", BASE + '[design]\nn = 0\n', ["n", "0"]),
    ("design n huge", BASE + '[design]\nn = 100000000\n', ["n", "100000000"]),
    ("grid with distribution",
     BASE + '[parameters]\nphi_bed = { dist = "uniform", low = 20, high = 30 }\n[design]\nkind = "grid"\n',
     ["grid", "phi_bed"]),
    ("both scenes", 'name = "s"\n[scene]\nexperiment = "slope"\ndem = "x.asc"\n', ["experiment", "dem"]),
    ("no scene", 'name = "s"\n[scene]\n', ["experiment", "dem"]),
    ("no scene section", 'name = "s"\n', ["scene"]),
    ("unknown experiment", 'name = "s"\n[scene]\nexperiment = "avalanche"\n', ["avalanche"]),
    ("missing dem",
     'name = "s"\n[scene]\ndem = "nowhere.asc"\nrelease_ellipse = { x = 0, y = 0, rx = 1, ry = 1, depth = 1 }\n',
     ["scene.dem: no such DEM file", "nowhere.asc"]),
    ("release for experiment", 'name = "s"\n[scene]\nexperiment = "slope"\nrelease_thickness = 1.0\n',
     ["release_thickness"]),
    ("scene parameter not taken", BASE + '[parameters]\nslope = 30\n', ["slope", "takes"]),
    ("boundary word", BASE.replace('experiment = "slope"\n', 'experiment = "slope"\nboundary = "closed"\n'),
     ["boundary", "closed"]),
    ("name missing", '[scene]\nexperiment = "slope"\n', ["name"]),
    ("name not string", 'name = 3\n[scene]\nexperiment = "slope"\n', ["name"]),
    ("quoted number", BASE.replace("dx = 0.02", 'dx = "0.02"'), ["dx", "'0.02'"]),
    ("dx varies with maps", BASE + '[parameters]\ndx = { values = [0.02, 0.04] }\n', ["dx", "maps"]),
    ("score without reference", BASE + '[score]\nthreshold = 0.1\n', ["reference"]),
    ("nan parameter", BASE + '[parameters]\nphi_bed = nan\n', ["phi_bed", "nan"]),
    ("rest_ke_fraction one", BASE + 'rest_ke_fraction = 1.0\n', ["rest_ke_fraction", "1"]),
    ("peak threshold negative", BASE + '[outputs]\npeak_threshold = -1\n', ["peak_threshold", "-1"]),
    ("seed not int", BASE + '[design]\nseed = 1.5\n', ["seed", "1.5"]),
]


def _fingerprint(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """A small store made by a good study: what a bad study's --out may point at."""
    folder = tmp_path_factory.mktemp("stored")
    study = folder / "good.toml"
    study.write_text(BASE.replace("t_end = 1.0", "t_end = 0.2") + "[design]\nn = 1\n")
    assert main(["run", str(study), "--out", str(folder / "kept.zarr"), "--workers", "1"]) == 0
    return folder / "kept.zarr"


@pytest.mark.parametrize("what, body, words", CASES, ids=[c[0] for c in CASES])
def test_a_malformed_study_is_refused_in_one_line_and_nothing_is_written(tmp_path, capsys, stored, what, body,
                                                                          words):
    study = tmp_path / "bad.toml"
    study.write_text(body)
    before = _fingerprint(stored)
    for out in (tmp_path / "new.zarr", stored):
        assert main(["run", str(study), "--out", str(out), "--workers", "1"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
        for w in words:
            assert w in err, err
    assert not (tmp_path / "new.zarr").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.toml"]          # no partial store, no lock, no log
    assert _fingerprint(stored) == before


@pytest.mark.parametrize("args, words", [
    (["--out", "{file}/x.zarr"], ["--out", "is not a folder"]),
    (["--out", "{tmp}/missing/x.zarr"], ["--out", "does not exist"]),
    (["--out", ""], ["--out must name a results store"]),
    (["--out", "{tmp}/x.zarr", "--workers", "0"], ["--workers must be >= 1"]),
    (["--out", "{tmp}/x.zarr", "--members", "0"], ["--members must be >= 1"]),
    (["--out", "{tmp}/x.zarr", "--batch", "0"], ["--batch must be >= 1"]),
])
def test_bad_command_line_values_are_refused_in_one_line(tmp_path, capsys, args, words):
    """An --out under a file once gave a NotADirectoryError traceback after the members had been drawn."""
    study = tmp_path / "good.toml"
    study.write_text(BASE)
    (tmp_path / "afile").write_text("not a folder")
    args = [a.format(file=tmp_path / "afile", tmp=tmp_path) for a in args]
    assert main(["run", str(study), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "good.toml"]
