"""Study files: a TOML declaration of scene, material, pore pressure, numerics, outputs and a parameter space.

Validated on load with pydantic; every error names the field, the value and what is allowed, before anything
runs.  Example (``studies/usgs_flume_uncertainty.toml``)::

    name = "usgs_flume_uncertainty"
    [scene]
    experiment = "usgs_flume_unconfined"        # or: dem = "dem.asc", release = "release.asc"
    [numerics]
    dx = 0.5
    t_end = 60.0
    [outputs]
    maps = ["thickness", "max_depth"]
    threshold = 0.04
    [parameters]
    phi_bed = { dist = "normal", mean = 28.0, sd = 0.7 }
    lambda0 = { dist = "uniform", low = 0.7, high = 0.95 }
    d_snout = { dist = "loguniform", low = 1e-3, high = 1e-1 }
    [design]
    kind = "lhs"                                 # grid | random | lhs | sobol | saltelli
    n = 64
    seed = 1
"""

from __future__ import annotations

import tomllib
from dataclasses import fields, replace
from pathlib import Path

from pydantic import Field, ValidationError, field_validator, model_validator

from solver import Dilatancy, Material, PorePressure

from . import scenes
from .schema import (PARAMETERS, SCENE_BUILT_WITH, SCENE_FILES, Choice, Design, Numerics, Outputs, ParamSpec, SceneSpec, Score,
                     _Strict, fixed_value, spec_bounds)

# the [material] and [pore_pressure] keys a study file may set: the solver's own fields (``initial``, an array,
# has no place in a TOML file)
MATERIAL_KEYS = tuple(f.name for f in fields(Material))
PORE_PRESSURE_KEYS = tuple(f.name for f in fields(PorePressure) if f.name != "initial")
DILATANCY_KEYS = tuple(f.name for f in fields(Dilatancy))


class Study(_Strict):
    name: str = Field(min_length=1)
    description: str = ""
    scene: SceneSpec
    material: dict[str, float | str] = {}
    pore_pressure: dict[str, float | bool | str] | None = None
    dilatancy: dict[str, float] | None = None
    numerics: Numerics = Numerics()
    outputs: Outputs = Outputs()
    score: Score | None = None
    parameters: dict[str, ParamSpec] = {}
    design: Design = Design()
    source_path: str | None = None

    @field_validator("material")
    @classmethod
    def _material_keys(cls, d):
        return _known_keys(d, MATERIAL_KEYS, "material")

    @field_validator("pore_pressure")
    @classmethod
    def _pore_keys(cls, d):
        return d if d is None else _known_keys(d, PORE_PRESSURE_KEYS, "pore_pressure")

    @field_validator("dilatancy")
    @classmethod
    def _dilatancy_keys(cls, d):
        return d if d is None else _known_keys(d, DILATANCY_KEYS, "dilatancy")

    @field_validator("parameters")
    @classmethod
    def _known(cls, params):
        params = dict(params)
        for name, spec in params.items():
            if name not in PARAMETERS:
                raise ValueError(f"unknown parameter {name!r}; the parameters a study can vary are "
                                 f"{sorted(PARAMETERS)}")
            p = PARAMETERS[name]
            if isinstance(spec, Choice):
                spec = params[name] = Choice(values=[p.code(v) for v in spec.values])
            if p.values is not None and fixed_value(spec) is None and not isinstance(spec, Choice):
                raise ValueError(f"parameters.{name} takes only the values {p.interval}: give a number or a list "
                                 f"(values = [...]), not a distribution")
            for v in spec_bounds(spec):
                if not p.contains(v):
                    raise ValueError(f"parameters.{name} = {v!r} lies outside its allowed range {p.interval} "
                                     f"{p.units}")
        return params

    @model_validator(mode="after")
    def _designs(self):
        varied = [k for k, s in self.parameters.items() if fixed_value(s) is None]
        if self.design.kind == "grid":
            bad = [k for k in varied if not isinstance(self.parameters[k], Choice)]
            if bad:
                raise ValueError(f"design.kind = 'grid' needs lists of values (values = [...]) for every varied "
                                 f"parameter; {bad} are distributions")
        if self.design.kind == "saltelli" and not varied:
            raise ValueError("design.kind = 'saltelli' needs at least one varied parameter")
        taken = [k for k in self.parameters if k in SCENE_BUILT_WITH]
        if taken:
            src = self.scene_source()
            allowed = tuple(getattr(src, "scene_parameters", ())) if src is not None else ()
            bad = [k for k in taken if k not in allowed]
            if bad:
                what = (f"scene {self.scene.experiment!r} takes " + (", ".join(allowed) if allowed else "none")
                        if src is not None else "a DEM scene takes none")
                raise ValueError(f"parameters.{bad[0]} builds a scene, and {what}")
        if "dx" in varied and self.outputs.maps:
            raise ValueError("parameters.dx varies the grid, and maps on different grids cannot share one store: "
                             "set outputs.maps = [] (scalars and gauges are stored for every member)")
        return self

    # ---- one member's material, pore-pressure model and numerics from the study and the member's values

    def scene_source(self):
        """The registered built-in scene this study names, or None for a DEM scene."""
        return scenes.get(self.scene.experiment) if self.scene.experiment is not None else None

    def nominal_values(self) -> dict[str, float]:
        """One value per declared parameter: fixed values, the first listed value, a distribution's median."""
        return {k: fixed_value(s) if fixed_value(s) is not None else s.nominal for k, s in self.parameters.items()}

    def member_material(self, values: dict[str, float]) -> Material:
        """The built-in scene's material (or the solver's default), then [material], then the member's values;
        raises ValueError from :class:`solver.Material`'s own checks."""
        src = self.scene_source()
        base = src.material if src is not None else Material()
        kw = {f.name: getattr(base, f.name) for f in fields(Material)}
        kw.update(self.material)
        kw.update({k: v for k, v in values.items() if PARAMETERS[k].group == "material"})
        if self.runs_dilatancy():
            # κ = 1 momentum equations, no internal friction: phi_int has no role and follows phi_bed
            kw.update(phi_int=kw["phi_bed"], earth_pressure="isotropic")
        return Material(**kw)

    def runs_dilatancy(self) -> bool:
        """Whether members run the dilatancy model: the scene's model, or a [dilatancy] section."""
        src = self.scene_source()
        return self.dilatancy is not None or isinstance(src.pore_pressure if src is not None else None, Dilatancy)

    def member_pore_pressure(self, values: dict[str, float]) -> PorePressure | Dilatancy | None:
        """The member's pore-pressure model: the built-in scene's, with [pore_pressure] and the member's values on
        top; or the dilatancy model, where the scene runs it or the study has a [dilatancy] section, with that
        section and the member's values on top.  None for a study without one (then varying one of its parameters
        is an error, not silently ignored)."""
        src = self.scene_source()
        pp = src.pore_pressure if src is not None else None
        if self.runs_dilatancy():
            if self.pore_pressure is not None:
                raise ValueError("[pore_pressure] sets the paper's closure, and this study runs the dilatancy model "
                                 "(its scene's, or a [dilatancy] section): set the model's parameters in "
                                 "[dilatancy], or remove it")
            return self._dilatancy(pp, values)
        if self.pore_pressure is not None:
            pp = replace(pp, **self.pore_pressure) if pp is not None else PorePressure(**self.pore_pressure)
        over = {k: v for k, v in values.items() if PARAMETERS[k].group == "pore_pressure"}
        if over and pp is None:
            raise ValueError(f"parameters {sorted(over)} belong to the pore-pressure model, and this study has "
                             f"none: add a [pore_pressure] section (or remove them)")
        wrong = sorted(k for k in values if PARAMETERS[k].group == "dilatancy")
        if wrong:
            runs = "the paper's closure" if pp is not None else "no pore-pressure model"
            raise ValueError(f"parameters {wrong} belong to the dilatancy model, and this study runs {runs}: add a "
                             f"[dilatancy] section (or remove them)")
        return replace(pp, **over) if over else pp

    def _dilatancy(self, pp, values: dict[str, float]) -> Dilatancy:
        wrong = sorted(k for k in values if PARAMETERS[k].group == "pore_pressure")
        if wrong:
            raise ValueError(f"parameters {wrong} belong to the paper's pore-pressure closure, and this study runs "
                             f"the dilatancy model: vary its own parameters instead")
        model = pp if isinstance(pp, Dilatancy) else Dilatancy()
        over = dict(self.dilatancy or {})
        over.update({k: v for k, v in values.items() if PARAMETERS[k].group == "dilatancy"})
        return replace(model, **over) if over else model

    def member_scene_values(self, values: dict[str, float]) -> dict[str, float]:
        """The values a built-in scene is built with (its ``scene_parameters``; volume_scale is applied after)."""
        return {k: float(v) for k, v in values.items() if k in SCENE_BUILT_WITH}

    def member_numerics(self, values: dict[str, float]) -> dict:
        """``{dx, order, cfl, t_end}`` of one member: [numerics] with the member's values on top."""
        num = self.numerics.model_dump()
        for k, v in values.items():
            if PARAMETERS[k].group == "numerics":
                num[k] = int(v) if k == "order" else float(v)
        return num

    def split_for(self, order: int) -> bool:
        """Whether a member of this ``order`` runs split steps: [numerics] split applies at second order only (a
        sampled order of 1 runs the first-order row sweep, which is unsplit)."""
        return bool(self.numerics.split) and int(order) == 2


def _known_keys(d: dict, allowed: tuple, section: str) -> dict:
    bad = sorted(set(d) - set(allowed))
    if bad:
        raise ValueError(f"unknown {section} field(s) {bad}; the fields are {sorted(allowed)}")
    return d


_BRANCHES = ("Fixed", "Choice", "float")        # the untagged forms of a parameter spec (schema.ParamSpec)


def _chosen_branch(spec) -> str | None:
    """The form of a [parameters] entry that the user meant: its ``dist``, else a fixed value, a list of values or
    a number; None if it is none of them."""
    if isinstance(spec, dict):
        if "dist" in spec:
            return str(spec["dist"])
        return "Fixed" if "value" in spec else "Choice" if "values" in spec else None
    return "float" if isinstance(spec, (int, float)) else None


def _branch_errors(errors: list[dict], data: dict) -> list[dict]:
    """Of pydantic's errors for every branch of a parameter spec's union, those of the branch the entry meant,
    with the branch's name dropped from the location (``parameters.phi_bed.sd: Input should be greater than 0``,
    not ten lines of ``parameters.phi_bed.Fixed.value: Field required`` and the like)."""
    params = data.get("parameters") if isinstance(data, dict) else None
    out, seen, vague = [], set(), {}
    for e in errors:
        loc = tuple(e["loc"])
        if len(loc) >= 3 and loc[0] == "parameters" and isinstance(params, dict) and loc[1] in params:
            spec = params[loc[1]]
            chosen = _chosen_branch(spec)
            branch, tail = str(loc[2]), loc[3:]
            if branch in _BRANCHES or branch.startswith("tagged-union"):
                if branch.startswith("tagged-union"):
                    if not (isinstance(spec, dict) and "dist" in spec):
                        vague[loc[1]] = spec
                        continue
                    if tail and tail[0] != chosen:
                        continue
                    tail = tail[1:]
                elif branch != chosen:
                    if chosen is None:
                        vague[loc[1]] = spec
                    continue
                e = dict(e, loc=loc[:2] + tail)
        key = (tuple(e["loc"]), e["msg"])
        if key not in seen:
            seen.add(key)
            out.append(e)
    named = {e["loc"][1] for e in out if len(e["loc"]) >= 2 and e["loc"][0] == "parameters"}
    for name, spec in vague.items():
        if name not in named:
            out.append(dict(loc=("parameters", name), input=spec,
                            msg="give a number, { value = X }, { values = [X, ...] } or { dist = \"uniform\" | "
                                "\"loguniform\" | \"normal\" | \"truncnormal\", ... }"))
    return out


def _format(err: ValidationError, path: str, data: dict | None = None) -> str:
    lines = []
    for e in _branch_errors(err.errors(), data or {}):
        loc = ".".join(str(p) for p in e["loc"])
        msg = e["msg"].removeprefix("Value error, ")
        val = e.get("input")
        if not loc:
            lines.append(f"{path}: {msg}")
            continue
        shown = repr(val) if not isinstance(val, dict) or len(repr(val)) < 80 else "{...}"
        lines.append(f"{path}: {loc}: {msg} (got {shown})")
    return "\n".join(lines)


def _relative_to(data: dict, folder: Path) -> None:
    """Take the relative file paths of [scene] and [score] relative to ``folder`` (the study file's), so that a
    study runs the same from any working directory."""
    for section, keys in (("scene", SCENE_FILES), ("score", ("reference",))):
        part = data.get(section)
        if not isinstance(part, dict):
            continue
        for k in keys:
            v = part.get(k)
            if isinstance(v, str) and v and not Path(v).expanduser().is_absolute():
                part[k] = str(folder / v)


def load_study(path) -> Study:
    """Read and validate a study file; raises ValueError with one line per problem.

    Besides the file's own fields this builds the nominal member's material and pore-pressure model once, so
    that their range and consistency checks (``phi_bed <= phi_int``, ``rho_f <= rho``, ...) run now, before
    anything runs.
    """
    path = Path(path)
    if not path.exists():
        raise ValueError(f"study file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    data["source_path"] = str(path.resolve())
    _relative_to(data, path.resolve().parent)
    try:
        study = Study.model_validate(data)
    except ValidationError as err:
        raise ValueError(_format(err, str(path), data)) from None
    nominal = study.nominal_values()
    try:
        study.member_material(nominal)
        study.member_pore_pressure(nominal)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: the nominal member: {exc}") from None
    return study
