"""The registry of built-in scenes: what ``runout scene NAME`` runs and a study file names with
``[scene] experiment = "NAME"``.

The generic runner knows no scene by name: packages register theirs through the ``runout.scenes`` entry point
group, each entry a function that is called once with :func:`register` (this project's own register the paper's
four experiments, ``studies.experiments:register_scenes``, and two scenes that run in seconds,
``studies.scenes:register_scenes``).  The entry points are loaded lazily, once, on the first lookup.

A registered scene source provides what :class:`SceneSource` lists: ``scene(dx=None)`` builds the scene at a cell
size (None: its own), ``material`` and ``pore_pressure`` are the defaults that a study's ``[material]``,
``[pore_pressure]`` and ``[parameters]`` override, and ``description`` is one line for listings.  ``runout scene``
also reads ``t_end`` and ``threshold`` (the deposit's thickness) where a source has them.
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import entry_points
from typing import Any, Protocol, runtime_checkable

GROUP = "runout.scenes"
# a source checkout run without installing has no entry-point metadata; it gets this project's own scenes
_FALLBACK = ("studies.experiments:register_scenes", "studies.scenes:register_scenes")

_REGISTRY: dict[str, Any] = {}
_loaded = False


@runtime_checkable
class SceneSource(Protocol):
    description: str
    material: Any           # solver.Material
    pore_pressure: Any      # solver.PorePressure or None

    def scene(self, dx: float | None = None) -> Any:  # solver.Scene
        ...


def register(name: str, source: SceneSource) -> None:
    """Make ``source`` available to study files as ``experiment = name``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"a scene name must be a non-empty string, got {name!r}")
    if not isinstance(source, SceneSource):
        raise TypeError(f"scene {name!r}: a scene source needs scene(dx), material, pore_pressure and description, "
                        f"got {type(source).__name__}")
    old = _REGISTRY.get(name)
    if old is not None and old is not source:
        raise ValueError(f"scene {name!r} is already registered (by {type(old).__module__})")
    _REGISTRY[name] = source


def _load() -> None:
    global _loaded
    if _loaded:
        return
    eps = list(entry_points(group=GROUP))
    if eps:
        for ep in eps:
            ep.load()(register)
    else:
        for target in _FALLBACK:
            module, func = target.split(":")
            getattr(import_module(module), func)(register)
    _loaded = True


def names() -> list[str]:
    """The registered scene names, sorted."""
    _load()
    return sorted(_REGISTRY)


def get(name: str) -> SceneSource:
    """The scene source registered as ``name``; ValueError listing the known names otherwise."""
    _load()
    if name not in _REGISTRY:
        raise ValueError(f"{name!r} is not a registered scene; the registered scenes are {sorted(_REGISTRY)}")
    return _REGISTRY[name]
