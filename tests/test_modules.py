"""The ensemble package's modules depend one way, and the runner knows built-in scenes only through a registry."""

import ast
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# schema -> study -> parameters -> GIS files -> member inputs -> task -> store -> runner -> cli; status and scenes
# are leaves that any module may use, and stats / plots / export read stores (statuses only) on the side
ORDER = ["status", "scenes", "schema", "study", "params", "gis", "inputs", "cost", "task", "store", "runner", "stats",
         "plots", "export", "cli"]


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import in the file, at any depth (inside functions too), relative ones resolved
    within the ensemble package."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 1:
                base = f"ensemble.{node.module}" if node.module else "ensemble"
                names = [f"ensemble.{a.name}" for a in node.names] if not node.module else [base]
                out += [(node.lineno, n) for n in names]
            else:
                out.append((node.lineno, node.module))
    return out


def test_every_module_is_in_the_chain():
    mods = {p.stem for p in (ROOT / "ensemble").glob("*.py")} - {"__init__"}
    assert mods == set(ORDER)


@pytest.mark.parametrize("module", ORDER)
def test_a_module_imports_only_modules_before_it(module):
    rank = {m: i for i, m in enumerate(ORDER)}
    for line, name in _imports(ROOT / "ensemble" / f"{module}.py"):
        if name.startswith("ensemble."):
            dep = name.split(".")[1]
            assert rank[dep] < rank[module], f"ensemble/{module}.py:{line} imports ensemble.{dep}, later in the chain"
        assert not name.startswith("studies"), f"ensemble/{module}.py:{line} imports {name}: use the scene registry"


def test_reading_a_store_does_not_import_numba():
    code = "import ensemble.stats, ensemble.status, sys; assert 'numba' not in sys.modules, 'numba imported'"
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_experiments_come_from_the_registry_that_studies_fills():
    from ensemble import scenes
    from studies.experiments import EXPERIMENTS
    from studies.scenes import SCENES
    assert scenes.names() == sorted(EXPERIMENTS | SCENES)
    assert all(scenes.get(n) is EXPERIMENTS[n] for n in EXPERIMENTS)
    eps = {ep.value for ep in entry_points(group=scenes.GROUP)}
    assert {"studies.experiments:register_scenes", "studies.scenes:register_scenes"} <= eps, \
        "pip install -e . registers the entry points"


def test_a_registered_scene_serves_a_study(monkeypatch):
    import numpy as np

    from ensemble import scenes
    from ensemble.inputs import build_member_inputs
    from ensemble.study import Study
    from solver import Material, Scene, Terrain

    class Heap:
        description = "a heap on a plane"
        material = Material(phi_bed=20.0, phi_int=30.0)
        pore_pressure = None

        def scene(self, dx=None):
            t = Terrain.plane(25.0, nx=20, ny=4, dx=dx or 0.1)
            return Scene(t, np.where(t.x < 0.5, 0.02, 0.0) * np.ones((4, 1)))

    monkeypatch.setattr(scenes, "_REGISTRY", dict(scenes._REGISTRY))
    with pytest.raises(ValueError, match="'heap' is not a registered scene; the registered scenes are .*'slope'"):
        Study.model_validate(dict(name="h", scene=dict(experiment="heap")))
    scenes.register("heap", Heap())
    with pytest.raises(ValueError, match="already registered"):
        scenes.register("heap", Heap())
    with pytest.raises(TypeError, match="scene source needs"):
        scenes.register("thing", object())
    s = Study.model_validate(dict(name="h", scene=dict(experiment="heap"), parameters={"phi_bed": 22.0}))
    sc, mat, pp, num = build_member_inputs(s, s.nominal_values())
    assert sc.terrain.shape == (4, 20) and (mat.phi_bed, mat.phi_int) == (22.0, 30.0) and pp is None
