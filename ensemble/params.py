"""Parameter space to members: designs over the unit hypercube, mapped through each parameter's inverse CDF.

Every design draws points u in [0, 1]^d (scipy.stats.qmc for Latin hypercube and Sobol, SALib for Saltelli) and
maps coordinate k through the inverse CDF of parameter k, so that all designs sample the declared distributions
and Sobol indices refer to them.  ``grid`` is the full factorial of the listed values.
"""

from __future__ import annotations

import hashlib
import itertools
import json

import numpy as np
from scipy.stats import qmc

from .schema import fixed_value
from .study import Study


def varied(study: Study) -> list[str]:
    """The varied parameters in the order the study file declares them: the columns of every design."""
    return [k for k, s in study.parameters.items() if fixed_value(s) is None]


def fixed(study: Study) -> dict[str, float]:
    return {k: v for k, v in ((k, fixed_value(s)) for k, s in study.parameters.items()) if v is not None}


def unit_sample(study: Study, n: int | None = None) -> np.ndarray:
    """Points in [0, 1]^d of the study's design (n rows, or the design's own count for saltelli)."""
    names = varied(study)
    d = len(names)
    n = study.design.n if n is None else n
    seed = study.design.seed
    kind = study.design.kind
    if d == 0:
        return np.zeros((n, 0))
    if kind == "random":
        return np.random.default_rng(seed).uniform(size=(n, d))
    if kind == "lhs":
        return qmc.LatinHypercube(d=d, seed=seed).random(n)
    if kind == "sobol":
        return qmc.Sobol(d=d, scramble=True, seed=seed).random(n)
    if kind == "saltelli":
        from SALib.sample import sobol as salib_sobol
        problem = dict(num_vars=d, names=names, bounds=[[0.0, 1.0]] * d)
        return salib_sobol.sample(problem, n, calc_second_order=False, seed=seed)
    raise ValueError(f"design.kind {kind!r} has no unit sample")


def members(study: Study, limit: int | None = None) -> dict[str, np.ndarray]:
    """Values of every varied parameter for every member: {name: array(n_members)}."""
    names = varied(study)
    if study.design.kind == "grid":
        lists = [study.parameters[k].values for k in names]
        rows = np.array(list(itertools.product(*lists)), float).reshape(-1, len(names))
    else:
        u = unit_sample(study)
        rows = np.column_stack([study.parameters[k].ppf(u[:, i]) for i, k in enumerate(names)]) \
            if names else np.zeros((u.shape[0], 0))
    if limit is not None:
        rows = rows[:limit]
    if rows.shape[0] == 0:
        rows = np.zeros((1, 0))
    return {k: rows[:, i].copy() for i, k in enumerate(names)} | {"_n": rows.shape[0]}


def member_hash(study: Study, values: dict[str, float], version: str) -> int:
    """Content hash of one member: its parameter values, the study's scene, material, numerics and outputs,
    and ``version``, which names the solver (:func:`ensemble.task.solver_version`: the package version and the
    digest of the solver's sources and toolchain).  A stored member with the same hash is the same computation."""
    payload = dict(values={k: float(v).hex() for k, v in sorted(values.items())},
                   scene=study.scene.model_dump(), material=study.material, pore=study.pore_pressure,
                   **({"dilatancy": study.dilatancy} if study.dilatancy is not None else {}),
                   numerics=study.numerics.model_dump(), outputs=study.outputs.model_dump(), version=version)
    digest = hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).digest()
    return int.from_bytes(digest[:8], "little", signed=True)
