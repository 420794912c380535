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

import math
import tomllib
from pathlib import Path
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

# every parameter a member can vary: units, allowed range, meaning
PARAMETERS = {
    "phi_bed": ("degree", 0.0, 89.0, "basal friction angle"),
    "phi_int": ("degree", 0.0, 89.0, "internal friction angle"),
    "lambda0": ("1", 0.0, 1.0, "peak basal pore-pressure ratio after release"),
    "d_body": ("m2 s-1", 0.0, 10.0, "hydraulic diffusivity of the flow body"),
    "d_snout": ("m2 s-1", 0.0, 10.0, "hydraulic diffusivity of coarse snouts"),
    "ramp_time": ("s", 0.0, 100.0, "time for pore pressure to rise to lambda0 after release"),
    "volume_scale": ("1", 1e-3, 1e3, "factor on the released volume (depths scaled)"),
    "rho": ("kg m-3", 1.0, 1e5, "mixture bulk density"),
    "rho_f": ("kg m-3", 0.0, 1e5, "pore-fluid density"),
    "viscosity": ("Pa s", 0.0, 1e6, "pore-fluid viscosity"),
    "fluid_fraction": ("1", 0.0, 0.999, "pore-fluid volume fraction"),
    "k_strain": ("1", 0.0, 1e6, "mobilisation strain of the lateral stress coefficient (0: instantaneous)"),
    "dx": ("m", 1e-5, 1e4, "cell size"),
    "order": ("1", 1, 2, "order of the scheme (1 or 2)"),
    "cfl": ("1", 1e-6, 1.0, "Courant number"),
}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Fixed(_Strict):
    value: float


class Choice(_Strict):
    values: list[float] = Field(min_length=1)


def _check_order(spec):
    if not spec.low < spec.high:
        raise ValueError(f"low must be < high, got low = {spec.low}, high = {spec.high}")
    return spec


class Uniform(_Strict):
    dist: Literal["uniform"]
    low: float
    high: float

    _order = model_validator(mode="after")(_check_order)


class LogUniform(Uniform):
    dist: Literal["loguniform"]

    @model_validator(mode="after")
    def _positive(self):
        if self.low <= 0:
            raise ValueError(f"loguniform needs low > 0, got {self.low}")
        return self


class Normal(_Strict):
    dist: Literal["normal"]
    mean: float
    sd: float = Field(gt=0)


class TruncNormal(_Strict):
    dist: Literal["truncnormal"]
    mean: float
    sd: float = Field(gt=0)
    low: float
    high: float

    _order = model_validator(mode="after")(_check_order)


Distribution = Annotated[Union[Uniform, LogUniform, Normal, TruncNormal], Field(discriminator="dist")]
ParamSpec = Union[Fixed, Choice, Distribution, float]


class SceneSpec(_Strict):
    experiment: str | None = None
    dem: str | None = None
    dem_dx: float | None = Field(default=None, gt=0)
    release: str | None = None
    release_ellipse: dict | None = None      # {x, y, rx, ry, depth}: a paraboloid cap of bed-normal depth
    boundary: Literal["wall", "open"] = "open"

    @model_validator(mode="after")
    def _one_source(self):
        from studies.experiments import EXPERIMENTS
        if (self.experiment is None) == (self.dem is None):
            raise ValueError("give exactly one of scene.experiment (a built-in experiment) or scene.dem (a file)")
        if self.experiment is not None and self.experiment not in EXPERIMENTS:
            raise ValueError(f"experiment must be one of {sorted(EXPERIMENTS)}, got {self.experiment!r}")
        if self.dem is not None and (self.release is None) == (self.release_ellipse is None):
            raise ValueError("a DEM scene needs exactly one of scene.release (a depth raster) or "
                             "scene.release_ellipse")
        if self.release_ellipse is not None:
            need = {"x", "y", "rx", "ry", "depth"}
            if set(self.release_ellipse) != need:
                raise ValueError(f"release_ellipse needs exactly the keys {sorted(need)}, "
                                 f"got {sorted(self.release_ellipse)}")
        return self


class Numerics(_Strict):
    dx: float | None = Field(default=None, gt=0)
    order: Literal[1, 2] = 1
    cfl: float = Field(default=0.8, gt=0, le=1)
    t_end: float = Field(default=60.0, gt=0)


MAPS = ("thickness", "max_depth", "max_speed", "arrival_time", "lambda_at_rest")


class Outputs(_Strict):
    maps: list[Literal["thickness", "max_depth", "max_speed", "arrival_time", "lambda_at_rest"]] = ["thickness"]
    gauges: list[tuple[float, float]] = []
    gauge_dt: float = Field(default=0.1, gt=0)
    threshold: float | None = Field(default=None, gt=0)


class Design(_Strict):
    kind: Literal["grid", "random", "lhs", "sobol", "saltelli"] = "lhs"
    n: int = Field(default=16, ge=1, le=10_000_000)
    seed: int = 0


class Study(_Strict):
    name: str = Field(min_length=1)
    description: str = ""
    scene: SceneSpec
    material: dict[str, float | str] = {}
    pore_pressure: dict[str, float | bool] | None = None
    numerics: Numerics = Numerics()
    outputs: Outputs = Outputs()
    parameters: dict[str, ParamSpec] = {}
    design: Design = Design()
    source_path: str | None = None

    @field_validator("parameters")
    @classmethod
    def _known(cls, params):
        for name, spec in params.items():
            if name not in PARAMETERS:
                raise ValueError(f"unknown parameter {name!r}; the parameters a study can vary are "
                                 f"{sorted(PARAMETERS)}")
            units, lo, hi, _ = PARAMETERS[name]
            for v in _bounds(spec):
                if not (math.isfinite(v) and lo <= v <= hi):
                    raise ValueError(f"parameters.{name} = {v!r} lies outside its allowed range [{lo:g}, {hi:g}] "
                                     f"{units}")
        return params

    @model_validator(mode="after")
    def _designs(self):
        varied = [k for k, s in self.parameters.items() if not isinstance(s, (Fixed, float, int))]
        if self.design.kind == "grid":
            bad = [k for k in varied if not isinstance(self.parameters[k], Choice)]
            if bad:
                raise ValueError(f"design.kind = 'grid' needs lists of values (values = [...]) for every varied "
                                 f"parameter; {bad} are distributions")
        if self.design.kind == "saltelli" and not varied:
            raise ValueError("design.kind = 'saltelli' needs at least one varied parameter")
        return self


def _bounds(spec) -> list[float]:
    if isinstance(spec, (int, float)):
        return [float(spec)]
    if isinstance(spec, Fixed):
        return [spec.value]
    if isinstance(spec, Choice):
        return list(spec.values)
    if isinstance(spec, (Uniform, TruncNormal)):
        return [spec.low, spec.high]
    return [spec.mean]


def _format(err: ValidationError, path: str) -> str:
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"] if not isinstance(p, int) or True)
        val = e.get("input")
        shown = repr(val) if not isinstance(val, dict) or len(repr(val)) < 80 else "{...}"
        lines.append(f"{path}: {loc or '(top)'}: {e['msg']} (got {shown})")
    return "\n".join(lines)


def load_study(path) -> Study:
    """Read and validate a study file; raises ValueError with one line per problem."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"study file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    data["source_path"] = str(path.resolve())
    try:
        study = Study.model_validate(data)
    except ValidationError as err:
        raise ValueError(_format(err, str(path))) from None
    _check_material(study, path)
    return study


def _check_material(study: Study, path: Path) -> None:
    """Build the nominal material and pore-pressure model once so that their own range checks run now."""
    from .task import build_member_inputs, nominal_values
    try:
        build_member_inputs(study, nominal_values(study), scene=False)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
