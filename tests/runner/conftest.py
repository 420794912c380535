import textwrap
import warnings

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
