"""What computed a stored member is named exactly: the solver's version and source digest in every member hash
and in the store, with the package versions; ``runout --version``; the licence the package declares."""

import json
import re
import subprocess
import sys
import tomllib
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pytest

import solver
from ensemble import store
from ensemble.params import member_hash
from ensemble.study import Study
from ensemble.task import solver_version

ROOT = Path(__file__).resolve().parents[1]


def test_the_solver_version_names_its_sources():
    assert solver_version() == f"{solver.__version__}+{solver.source_digest()}"
    assert re.fullmatch(r"[0-9a-f]{16}", solver.source_digest())
    s = Study.model_validate(dict(name="s", scene=dict(experiment="sand_flume_wide")))
    v = {"phi_bed": 29.0}
    assert member_hash(s, v, solver_version()) != member_hash(s, v, f"{solver.__version__}+0000000000000000")


def test_one_version_for_the_package_and_the_solver():
    assert solver.__version__ == "0.2.0"
    assert version("runout") == solver.__version__, "reinstall (pip install -e .) after a version change"
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "solver.__version__"}


def test_runout_version():
    r = subprocess.run([sys.executable, "-m", "ensemble.cli", "--version"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"runout {solver.__version__} (solver {solver.source_digest()})"


def test_the_license_matches_pyproject():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "Copyright (c) 2026 the runout developers" in text
    assert "THE SOFTWARE IS PROVIDED \"AS IS\", WITHOUT WARRANTY OF ANY KIND" in text


def _tiny_store(tmp_path, **study):
    from ensemble.params import members, varied
    from solver import Scene, Terrain
    s = Study.model_validate(dict(name="tiny", scene=dict(experiment="sand_flume_wide"), outputs=dict(maps=[]),
                                  **study))
    table = members(s)
    t = Terrain.plane(20.0, nx=4, ny=2, dx=0.1)
    out = tmp_path / "t.zarr"
    store.create(out, s, table, np.zeros(table["_n"], np.int64), Scene(t, np.zeros(t.shape)))
    return s, out, varied(s)


def test_the_store_records_solver_and_package_versions(tmp_path):
    _, out, _ = _tiny_store(tmp_path, parameters={"phi_int": {"dist": "uniform", "low": 41.0, "high": 45.0}})
    attrs = store.root_attrs(out)
    assert attrs["solver_digest"] == solver.source_digest() and attrs["solver_version"] == solver_version()
    versions = json.loads(attrs["package_versions"])
    for name in ("python", "numpy", "numba", "xarray", "zarr", "dask", "distributed", "scipy", "pydantic"):
        assert re.match(r"\d+\.\d+", versions[name]), (name, versions[name])
    assert versions["numba"] == version("numba")


def test_a_store_of_another_solver_is_not_resumed(tmp_path, monkeypatch):
    """Members of two kernels never mix in one store: a store written by another solver version is refused
    (exit status 2 from the command line) unless --fresh replaces it."""
    from ensemble import runner
    s, out, _ = _tiny_store(tmp_path, parameters={"phi_bed": {"values": [25.0, 27.0]}}, design=dict(kind="grid"))
    before = (out / "zarr.json").read_text()
    monkeypatch.setattr(runner, "solver_version", lambda: "0.2.0+0123456789abcdef")
    with pytest.raises(ValueError, match="members of two solvers must not mix"):
        runner.run_study(s, out, workers=1, progress=False)
    assert (out / "zarr.json").read_text() == before
