import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

from solver import write_ascii_grid

warnings.filterwarnings("ignore", message=".*Consolidated metadata.*")


@pytest.fixture
def mini_study(tmp_path):
    """A small ensemble that runs in well under a second per member: a sand cap on a 16.7 deg planar DEM."""
    x = np.arange(40) * 0.025
    z = -0.3 * x[None, :] * np.ones((24, 1))
    write_ascii_grid(tmp_path / "dem.asc", z, dx=0.025)

    def make(extra="", design='kind = "lhs"\nn = 6\nseed = 3', params=None):
        params = params or ('phi_bed = { dist = "uniform", low = 20.0, high = 30.0 }\n'
                            'volume_scale = { values = [0.5, 1.0] }')
        text = textwrap.dedent(f"""\
            name = "mini"
            [scene]
            dem = "{tmp_path / 'dem.asc'}"
            release_ellipse = {{ x = 0.5, y = 0.3, rx = 0.12, ry = 0.1, depth = 0.05 }}
            [material]
            phi_int = 40.0
            [numerics]
            t_end = 1.0
            [outputs]
            maps = ["thickness", "max_depth"]
            gauges = [[0.7, 0.3]]
            threshold = 0.001
            [parameters]
            """) + params + "\n[design]\n" + design + "\n" + extra
        p = tmp_path / "mini.toml"
        p.write_text(text)
        return p
    return make


SAND_STUDY = Path(__file__).resolve().parents[2] / "studies" / "sand_flume_uncertainty.toml"


def sand_study_text(dx=0.01):
    """The built-in sand study at a coarser cell size, varying the same parameters (phi_bed, phi_int) on a 3 x 2
    grid whose phi_bed = 45 members exceed phi_int and fail: the README's answers run on the same variables,
    maps and coordinates as the study's own store, with failures to find."""
    text = SAND_STUDY.read_text()
    assert "dx = 0.005" in text and "\n[parameters]\n" in text
    text = text.replace("dx = 0.005", f"dx = {dx}").split("\n[parameters]\n")[0]
    return text + textwrap.dedent("""
        [parameters]
        phi_bed = { values = [27.0, 30.0, 45.0] }
        phi_int = { values = [39.0, 41.0] }
        [design]
        kind = "grid"
        """)


@pytest.fixture(scope="session")
def sand_store(tmp_path_factory):
    """A small store of the sand study (:func:`sand_study_text`) written in this process the way the runner
    writes one (template, then each member's data, status and failure reason), without starting a cluster."""
    from ensemble import store
    from ensemble.inputs import member_scene
    from ensemble.runner import plan
    from ensemble.study import load_study
    from ensemble.task import run_member

    folder = tmp_path_factory.mktemp("sand")
    (folder / "sand.toml").write_text(sand_study_text())
    study = load_study(folder / "sand.toml")
    table, rows, hashes, n = plan(study, None)
    out = folder / "sand.zarr"
    store.create(out, study, table, hashes, member_scene(study, rows[0]))
    writer = store.Writer(out)
    for i in range(n):
        ds1 = run_member(study, i, rows[i], int(hashes[i]))
        writer.write(ds1)
        if ds1.attrs["reason"]:
            store.record_failure(out, i, ds1.attrs["reason"])
    return out
