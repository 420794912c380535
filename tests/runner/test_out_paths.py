"""``runout run --out``: only a runout store is ever resumed or replaced; anything else is refused before any
work, with exit status 2 and nothing deleted."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ensemble import store
from ensemble.runner import check_out

ROOT = Path(__file__).resolve().parents[2]


def _run(study, out, cwd, *extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "ensemble.cli", "run", str(study), "--out", out, *extra],
                          env=env, cwd=cwd, capture_output=True, text=True)


def _precious(folder: Path) -> Path:
    folder.mkdir(exist_ok=True)
    (folder / "thesis.tex").write_text("years of work")
    (folder / "zarr.json").write_text('{"zarr_format": 3, "node_type": "group", "attributes": {}}')
    return folder


@pytest.mark.parametrize("fresh", [True, False])
def test_a_folder_that_is_not_a_store_is_refused(mini_study, tmp_path, fresh):
    work = _precious(tmp_path / "work")
    study = mini_study()
    for out, cwd in ((str(work), tmp_path), (".", work)):
        r = _run(study, out, cwd, *(["--fresh"] if fresh else []))
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert "is a folder that is not a runout results store" in r.stderr
        assert ("refusing to delete it" if fresh else "refusing to write into it") in r.stderr
        assert (work / "thesis.tex").read_text() == "years of work"
        assert sorted(p.name for p in work.iterdir()) == ["thesis.tex", "zarr.json"]


def test_an_empty_out_is_refused(mini_study, tmp_path):
    work = _precious(tmp_path / "work")
    r = _run(mini_study(), "", work, "--fresh")
    assert r.returncode == 2 and "Traceback" not in r.stderr and "--out must name a results store" in r.stderr
    assert (work / "thesis.tex").exists()


def test_a_file_and_a_link_are_refused(tmp_path):
    f = tmp_path / "notes.txt"
    f.write_text("x")
    with pytest.raises(ValueError, match="is a file that is not a runout results store"):
        check_out(f, fresh=True)
    link = tmp_path / "link.zarr"
    link.symlink_to(tmp_path)
    with pytest.raises(ValueError, match="symbolic link"):
        check_out(link, fresh=True)
    assert f.exists() and link.is_symlink()


def test_runout_stores_are_recognised(tmp_path):
    from ensemble.params import members
    from ensemble.study import Study
    from solver import Scene, Terrain
    s = Study.model_validate(dict(name="s", scene=dict(experiment="sand_flume_wide"), outputs=dict(maps=[])))
    t = Terrain.plane(20.0, nx=4, ny=2, dx=0.1)
    out = tmp_path / "r.zarr"
    table = members(s)
    store.create(out, s, table, np.zeros(table["_n"], np.int64), Scene(t, np.zeros(t.shape)))
    assert store.is_store(out) and store.root_attrs(out)[store.MARK] == store.FORMAT
    check_out(out, fresh=True)
    check_out(tmp_path / "new.zarr", fresh=True)
    # a store of runout 0.1 carried no mark; its attributes still tell it
    legacy = tmp_path / "old.zarr"
    legacy.mkdir()
    (legacy / "zarr.json").write_text('{"attributes": {"title": "runout ensemble: s", "study_digest": "ab"}}')
    assert store.is_store(legacy)
    assert not store.is_store(_precious(tmp_path / "work")) and not store.is_store(tmp_path / "missing")
