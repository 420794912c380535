"""The vocabulary of a study file: every parameter a member can vary, declared once, and the models of its sections.

:data:`PARAMETERS` is not written here by hand: it is read from the declarations themselves, the numeric fields of
:class:`solver.Material`, :class:`solver.PorePressure` and :class:`solver.Dilatancy` (their dataclass
``metadata``: units, range, meaning, default), the fields of :class:`Numerics` below that a member can vary, and
the scene's ``volume_scale``.  Study validation, the store's coordinate attributes and the README's table of
parameters (:func:`markdown_table`; ``python -m ensemble.schema`` prints it) are all generated from it.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, StrictBool, ValidationInfo, field_validator, model_validator
from scipy import stats

from solver.dilatancy import Dilatancy
from solver.material import Material, interval, number, parameters
from solver.pore_pressure import PorePressure

from . import scenes


@dataclass(frozen=True)
class Parameter:
    """One parameter a member can vary: where it belongs, its units, allowed range, meaning and default."""

    name: str
    group: str                          # "material" | "pore_pressure" | "dilatancy" | "scene" | "numerics"
    units: str
    lo: float
    hi: float
    doc: str
    default: object = None
    lo_open: bool = False
    hi_open: bool = False
    values: tuple | None = None         # the only values allowed (the order of the scheme: 1 or 2)
    labels: tuple | None = None         # a categorical parameter's names, by code (the values 0, 1, ...)

    @property
    def interval(self) -> str:
        if self.labels is not None:
            return ", ".join(f"{lab} ({k})" for k, lab in enumerate(self.labels))
        if self.values is not None:
            return " or ".join(f"{v:g}" for v in self.values)
        return interval(self.lo, self.hi, self.lo_open, self.hi_open)

    def code(self, v) -> float:
        """A categorical parameter's code for its label ``v`` (numbers pass through)."""
        if isinstance(v, str):
            if self.labels is None or v not in self.labels:
                allowed = self.interval if self.labels is not None else "a number"
                raise ValueError(f"{self.name} takes {allowed}, got {v!r}")
            return float(self.labels.index(v))
        return v

    def contains(self, v: float) -> bool:
        v = float(v)
        if self.values is not None:
            return v in self.values
        return math.isfinite(v) and (self.lo < v if self.lo_open else self.lo <= v) and \
            (v < self.hi if self.hi_open else v <= self.hi)


def _from_field(f, group: str) -> Parameter:
    m = f.metadata
    default = None if f.default is MISSING else f.default
    labels = m.get("labels")
    values = tuple(range(len(labels))) if labels is not None else None
    return Parameter(f.name, group, m["units"], *m["range"], m["doc"], default, m["lo_open"], m["hi_open"],
                     values, labels)


def _numeric(default, units: str, lo: float, hi: float, doc: str, lo_open: bool = False, hi_open: bool = False,
             values: tuple | None = None):
    """A field of :class:`Numerics` that a member can vary, declared with its units and range (checked on load)."""
    info = dict(units=units, range=(lo, hi), lo_open=lo_open, hi_open=hi_open, values=values)
    return Field(default=default, description=doc, json_schema_extra={"runout_parameter": info})


def _takes_number(annotation) -> bool:
    """Whether a field's type admits a number and no string (pydantic would read "0.02" as 0.02 there)."""
    args = getattr(annotation, "__args__", None)
    if args is not None and getattr(annotation, "__origin__", None) is not Literal:
        return any(_takes_number(a) for a in args) and str not in args
    return annotation in (float, int)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _numbers_are_not_strings(cls, data):
        # a quoted number is a typo or a unit slipped in ("0.02 m"); read as a number it would hide either
        if isinstance(data, dict):
            for key, value in data.items():
                f = cls.model_fields.get(key)
                if f is not None and isinstance(value, str) and _takes_number(f.annotation):
                    raise ValueError(f"{key} must be a number, not the string {value!r}")
        return data


class Numerics(_Strict):
    dx: float | None = _numeric(None, "m", 1e-5, 1e4, "cell size (default: the scene's own)")
    order: Literal[1, 2] = _numeric(1, "1", 1, 2, "order of the scheme", values=(1, 2))
    cfl: float = _numeric(0.8, "1", 0.0, 1.0, "Courant number", lo_open=True)
    split: StrictBool = Field(default=False, description="second order only: dimensionally split MUSCL-Hancock "
                                                          "steps, half the steps of the unsplit one on 2-D flows")
    t_end: float = Field(default=60.0, gt=0, allow_inf_nan=False,
                         description="end time (s); a run ends earlier when the mass is at rest")
    rest_ke_fraction: float = Field(default=1e-6, gt=0, lt=1, allow_inf_nan=False,
                                    description="the run is at rest once its kinetic energy has stayed below this "
                                                "fraction of its peak for rest_duration (AvaFrame stops at 0.01)")
    rest_duration: float = Field(default=0.5, ge=0, le=1e6, allow_inf_nan=False,
                                 description="seconds the kinetic energy must stay below rest_ke_fraction")
    wall_time_limit: float = Field(default=21600.0, gt=0, allow_inf_nan=False,
                                   description="wall-clock seconds a member may run before it is stopped and "
                                               "stored as failed")

    @field_validator("dx", "order", "cfl")
    @classmethod
    def _declared_range(cls, v, info: ValidationInfo):
        p = PARAMETERS[info.field_name]
        if v is not None and not p.contains(v):
            raise ValueError(f"{info.field_name} must lie in {p.interval}, got {v!r}")
        return v

    @model_validator(mode="after")
    def _split_needs_order_2(self):
        if self.split and self.order != 2:
            raise ValueError("split = true needs order = 2 (the first-order scheme is unsplit)")
        return self


def _numerics_parameters() -> list[Parameter]:
    out = []
    for name, f in Numerics.model_fields.items():
        extra = (f.json_schema_extra or {}).get("runout_parameter")
        if extra is not None:
            out.append(Parameter(name, "numerics", extra["units"], *extra["range"], f.description, f.default,
                                 extra["lo_open"], extra["hi_open"], extra["values"]))
    return out


VOLUME_SCALE = Parameter("volume_scale", "scene", "1", 1e-3, 1e3, "factor on the released volume (depths scaled)",
                         1.0)
# what a built-in scene may take to build itself (it lists them in its ``scene_parameters``; the stress scene takes
# them all): a study refuses one its scene does not take
SCENE_PARAMETERS = (
    Parameter("slope", "scene", "degree", 0.0, 80.0, "slope of the scene's plane (scenes that take it)"),
    Parameter("release_depth", "scene", "m", 1e-9, 1e4, "deepest release depth, normal to the bed (scenes that "
              "take it)"),
    Parameter("relief", "scene", "1", 0.0, 100.0, "RMS height of the scene's random relief, in cells (scenes that "
              "take it)"),
    Parameter("terrain_seed", "scene", "1", 0.0, 2.0 ** 31 - 1, "seed of the scene's random terrain, whole part "
              "(scenes that take it)"),
)
SCENE_BUILT_WITH = frozenset(p.name for p in SCENE_PARAMETERS)

PARAMETERS: dict[str, Parameter] = {
    p.name: p for p in (
        [_from_field(f, "material") for f in parameters(Material).values()]
        + [_from_field(f, "pore_pressure") for f in parameters(PorePressure).values()]
        + [_from_field(f, "dilatancy") for f in parameters(Dilatancy).values()]
        + [VOLUME_SCALE, *SCENE_PARAMETERS] + _numerics_parameters())}


# defaults that are not a plain number
_SHOWN_DEFAULTS = {"dx": "the scene's", "lambda_hydrostatic": "rho_f / rho", "decay_constant": "π²/4",
                   "lambda_initial": "rho_f / rho", **{p.name: "the scene's" for p in SCENE_PARAMETERS}}


def markdown_table() -> str:
    """The table of every parameter a study can vary, as it appears in the README."""
    rows = ["| parameter | of | units | allowed | default | meaning |", "| --- | --- | --- | --- | --- | --- |"]
    for p in PARAMETERS.values():
        allowed = p.interval.replace("inf", "∞")
        default = _SHOWN_DEFAULTS.get(p.name) or (p.default if isinstance(p.default, str) else number(p.default))
        rows.append(f"| `{p.name}` | {p.group.replace('_', ' ')} | {p.units} | {allowed} | {default} | {p.doc} |")
    return "\n".join(rows)


# ---- parameter specifications of a study file's [parameters] section


class Fixed(_Strict):
    value: float

    def ppf(self, u: np.ndarray) -> np.ndarray:
        return np.full(np.shape(u), self.value)


class Choice(_Strict):
    values: list[float | str] = Field(min_length=1)     # names of a categorical parameter become its codes

    def ppf(self, u: np.ndarray) -> np.ndarray:
        idx = np.minimum((np.asarray(u) * len(self.values)).astype(int), len(self.values) - 1)
        return np.asarray(self.values, float)[idx]

    @property
    def nominal(self) -> float:
        return float(self.values[0])


def _check_order(spec):
    if not spec.low < spec.high:
        raise ValueError(f"low must be < high, got low = {spec.low}, high = {spec.high}")
    return spec


class _Distribution(_Strict):
    @property
    def nominal(self) -> float:
        """The median: the value a nominal member takes."""
        return float(self.ppf(np.array([0.5]))[0])


class Uniform(_Distribution):
    dist: Literal["uniform"]
    low: float
    high: float

    _order = model_validator(mode="after")(_check_order)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        return self.low + u * (self.high - self.low)


class LogUniform(Uniform):
    dist: Literal["loguniform"]

    @model_validator(mode="after")
    def _positive(self):
        if self.low <= 0:
            raise ValueError(f"loguniform needs low > 0, got {self.low}")
        return self

    def ppf(self, u: np.ndarray) -> np.ndarray:
        return np.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))


class Normal(_Distribution):
    dist: Literal["normal"]
    mean: float
    sd: float = Field(gt=0)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        return stats.norm.ppf(np.clip(u, 1e-12, 1 - 1e-12), loc=self.mean, scale=self.sd)


class TruncNormal(_Distribution):
    dist: Literal["truncnormal"]
    mean: float
    sd: float = Field(gt=0)
    low: float
    high: float

    _order = model_validator(mode="after")(_check_order)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        a, b = (self.low - self.mean) / self.sd, (self.high - self.mean) / self.sd
        return stats.truncnorm.ppf(u, a, b, loc=self.mean, scale=self.sd)


Distribution = Annotated[Union[Uniform, LogUniform, Normal, TruncNormal], Field(discriminator="dist")]
ParamSpec = Union[Fixed, Choice, Distribution, Annotated[float, Field(strict=True)]]


def fixed_value(spec) -> float | None:
    """The value of a parameter spec that does not vary (a number or ``{value = ...}``), else None."""
    if isinstance(spec, (float, int)):
        return float(spec)
    if isinstance(spec, Fixed):
        return spec.value
    return None


def spec_bounds(spec) -> list[float]:
    """The values of a spec that must lie in the parameter's allowed range."""
    if isinstance(spec, (int, float)):
        return [float(spec)]
    if isinstance(spec, Fixed):
        return [spec.value]
    if isinstance(spec, Choice):
        return list(spec.values)
    if isinstance(spec, (Uniform, TruncNormal)):
        return [spec.low, spec.high]
    return [spec.mean]


# ---- the other sections


# the [scene] fields that name files: a relative path is taken relative to the study file
SCENE_FILES = ("dem", "release", "release_polygons", "walls", "thalweg")
RELEASES = ("release", "release_ellipse", "release_polygons")
DEM_ONLY = ("release_thickness", "walls", "thalweg", "corridor", "crs")


class SceneSpec(_Strict):
    experiment: str | None = None
    dem: str | None = None
    dem_dx: float | None = Field(default=None, gt=0)
    release: str | None = None               # a raster of bed-normal depth on the DEM's grid
    release_ellipse: dict | None = None      # {x, y, rx, ry, depth}: a paraboloid cap of bed-normal depth
    release_polygons: str | None = None      # polygons (shapefile, GeoPackage, ...) with a thickness
    release_thickness: float | None = Field(default=None, gt=0, le=1e4)   # m, normal to the bed, for every polygon
    release_attribute: str = "thickness"     # the polygons' attribute that holds their thickness (m)
    walls: str | None = None                 # polygons or lines (dams, barriers) that become wall cells
    thalweg: str | None = None               # the line runout is measured along (default: steepest descent)
    corridor: float | None = Field(default=None, gt=0)    # m either side of the thalweg that counts for runout
    outside: Literal["outflow", "wall"] = "outflow"       # the DEM's NODATA cells: mass leaves there, or walls
    crs: str | None = Field(default=None, min_length=1)  # the DEM's CRS ("EPSG:31287" or WKT) where its file has none
    boundary: Literal["wall", "open"] = "open"

    @model_validator(mode="after")
    def _one_source(self):
        if (self.experiment is None) == (self.dem is None):
            raise ValueError("give exactly one of scene.experiment (a built-in experiment) or scene.dem (a file)")
        if self.experiment is not None:
            scenes.get(self.experiment)          # ValueError naming the registered experiments
            given = [k for k in RELEASES + DEM_ONLY if getattr(self, k) is not None]
            if given:
                raise ValueError(f"scene.{given[0]} belongs to a DEM scene (scene.dem); a built-in experiment "
                                 f"brings its own terrain and release")
        given = [k for k in RELEASES if getattr(self, k) is not None]
        if self.dem is not None and len(given) != 1:
            raise ValueError("a DEM scene needs exactly one of scene.release (a depth raster), "
                             "scene.release_ellipse or scene.release_polygons (polygons with a thickness)"
                             + (f"; got {', '.join(given)}" if given else ""))
        if self.release_thickness is not None and self.release_polygons is None:
            raise ValueError("scene.release_thickness is the thickness of scene.release_polygons; give those too")
        if self.release_ellipse is not None:
            need = {"x", "y", "rx", "ry", "depth"}
            if set(self.release_ellipse) != need:
                raise ValueError(f"release_ellipse needs exactly the keys {sorted(need)}, "
                                 f"got {sorted(self.release_ellipse)}")
            for k in sorted(need):
                v = self.release_ellipse[k]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ValueError(f"release_ellipse.{k} must be a finite number, got {v!r}")
                if k in ("rx", "ry", "depth") and v <= 0:
                    raise ValueError(f"release_ellipse.{k} must be > 0 (m), got {v!r}")
        return self


MAPS = ("thickness", "max_depth", "max_speed", "arrival_time", "lambda_at_rest")


class Outputs(_Strict):
    maps: list[Literal["thickness", "max_depth", "max_speed", "arrival_time", "lambda_at_rest"]] = ["thickness"]
    gauges: list[tuple[float, float]] = []
    gauge_dt: float = Field(default=0.1, gt=0)
    threshold: float | None = Field(default=None, gt=0)
    # peak depth (m) above which a cell counts as reached: runout along the thalweg, affected area, scores
    peak_threshold: float | None = Field(default=None, gt=0)


class Score(_Strict):
    """A reference footprint to score every member against: a map on the DEM's grid (observed extent, or a peer
    model's peak thickness), affected where it exceeds ``threshold`` (default: outputs.peak_threshold)."""
    reference: str
    threshold: float | None = Field(default=None, gt=0)


class Design(_Strict):
    kind: Literal["grid", "random", "lhs", "sobol", "saltelli"] = "lhs"
    n: int = Field(default=16, ge=1, le=10_000_000)
    seed: int = 0


if __name__ == "__main__":
    print(markdown_table())
