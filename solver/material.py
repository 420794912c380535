"""Material of the flowing mixture (Denlinger & Iverson 2001, Table 1) and its derived coefficients."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields

EARTH_PRESSURE_MODES = ("switching", "active", "passive", "isotropic")
RHEOLOGIES = ("mixture", "coulomb", "voellmy")


def _check_range(name: str, value: float, lo: float, hi: float, lo_open=False, hi_open=False) -> float:
    if isinstance(value, (str, bytes, bool)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number in {interval(lo, hi, lo_open, hi_open)}, got {value!r}")
    value = float(value)
    bad = not math.isfinite(value) or value < lo or value > hi or (lo_open and value == lo) or \
        (hi_open and value == hi)
    if bad:
        raise ValueError(f"{name} must lie in {interval(lo, hi, lo_open, hi_open)}, got {value!r}")
    return value


def _check_label(name: str, value, labels: tuple) -> str:
    if isinstance(value, str) and value in labels:
        return value
    if not isinstance(value, (str, bool)):
        try:
            code = float(value)
        except (TypeError, ValueError):
            code = math.nan
        if code in range(len(labels)):
            return labels[int(code)]
    allowed = ", ".join(f"{lab!r} ({k})" for k, lab in enumerate(labels))
    raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


def interval(lo: float, hi: float, lo_open: bool = False, hi_open: bool = False) -> str:
    """``[lo, hi]`` with round brackets on open ends, e.g. ``(0, 89]``, ``[0, 1e5]`` or ``[0, inf)``."""
    return f"{'(' if lo_open else '['}{number(lo)}, {number(hi)}{')' if hi_open else ']'}"


def number(v: float) -> str:
    """A bound or default as people write it: ``89``, ``0.01``, ``1e5``, ``1e-4``, ``inf``."""
    v = float(v)
    if math.isfinite(v) and v != 0.0 and (abs(v) >= 1e4 or abs(v) < 1e-3):
        mantissa, exponent = f"{v:e}".split("e")
        return f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"
    return f"{v:g}"


def param(default, units: str, lo: float, hi: float, doc: str, lo_open: bool = False, hi_open: bool = False,
          optional: bool = False):
    """A numeric dataclass field that declares its units, allowed range and meaning (the one declaration that
    validation, the ensemble's parameter list, the store's attributes and the README table are built from).

    An infinite bound is always open: ``param(1.0, "s", 0.0, math.inf, ...)`` allows any finite value >= 0.
    ``optional=True`` also allows ``None`` (its meaning is given in ``doc``).
    """
    hi_open = hi_open or math.isinf(hi)
    lo_open = lo_open or math.isinf(lo)
    return field(default=default, metadata=dict(units=units, range=(lo, hi), lo_open=lo_open, hi_open=hi_open,
                                                doc=doc, optional=optional))


def choice(default: str, labels: tuple, doc: str):
    """A categorical dataclass field: one of ``labels``, which an ensemble varies by its code (the label's index
    in ``labels``: what the store records, with CF ``flag_values``/``flag_meanings``).  Construction accepts the
    label or its code and keeps the label."""
    return field(default=default, metadata=dict(units="1", range=(0, len(labels) - 1), lo_open=False,
                                                hi_open=False, doc=doc, optional=False, labels=tuple(labels)))


def parameters(cls) -> dict:
    """The declared numeric fields of a dataclass: ``{name: dataclasses.Field}`` in declaration order."""
    return {f.name: f for f in fields(cls) if "range" in f.metadata}


def check_parameters(obj) -> None:
    """Range-check (and convert to float) every declared numeric field of a frozen dataclass instance; a value
    outside its range raises ``ValueError`` naming the field and the allowed range."""
    for name, f in parameters(type(obj)).items():
        value = getattr(obj, name)
        if value is None and f.metadata["optional"]:
            continue
        if "labels" in f.metadata:
            object.__setattr__(obj, name, _check_label(name, value, f.metadata["labels"]))
            continue
        lo, hi = f.metadata["range"]
        object.__setattr__(obj, name, _check_range(name, value, lo, hi, f.metadata["lo_open"],
                                                   f.metadata["hi_open"]))


@dataclass(frozen=True)
class Material:
    """A variably fluidized Coulomb mixture.

    Every numeric field carries its units, allowed range and meaning in its ``metadata``; they are checked on
    construction and a violation raises ``ValueError`` naming the field.

    ``earth_pressure`` chooses the lateral stress coefficient k: ``"switching"`` (the model: active where the flow
    extends, passive where it compresses, 1 where the divergence vanishes or the cell is at rest), or one fixed
    value everywhere (``"active"``, ``"passive"``, ``"isotropic"`` = 1), used by verification runs.
    A switching k follows its target over the mobilisation strain ``k_strain`` (:func:`solver.sources.mobilised_k`)
    and keeps its value where the material comes to rest: lateral stress is mobilised by deformation, and a deposit
    that stops deforming keeps the stress it has (Terzaghi 1943).  The default 0.04 is the order of the strain that
    mobilises passive resistance in loose sand (wall movement / height about 0.01 dense to 0.04 loose, active
    0.001-0.004; Clough & Duncan 1991); the smaller active strain is not modelled separately.  ``k_strain = 0`` is
    the paper's instantaneous switch, under which k jumps by a factor k_pass / k_act (5 for sand) with every sign
    change of div v, and a deposit held on a slope by its passive pressure creeps (``docs/deposition.md``).

    ``rheology`` chooses the momentum equations:

    * ``"mixture"`` (default): the debris-flow equations of Iverson & Denlinger (2001), basal friction phi_bed,
      internal friction phi_int (lateral stress k_ap and transverse shear); requires phi_bed <= phi_int.
    * ``"coulomb"``: the plain Savage-Hutter avalanche with isotropic stress (k = 1, no internal friction terms):
      basal stress ``(1 - lambda) sigma_n tan(phi_bed)``, what avalanche codes call Coulomb friction with
      ``mu = tan(phi_bed)``.  ``phi_int``, ``earth_pressure`` and ``k_strain`` do not apply.
    * ``"voellmy"``: the same plus the turbulent resistance of Voellmy (1955), the practitioners' standard (RAMMS,
      r.avaflow, AvaFrame's samosAT family): basal shear ``mu sigma_n + rho g |v|^2 / xi`` with ``xi`` the turbulence
      coefficient (m/s^2; 400-4000 for snow avalanches, smaller is rougher).
    """

    phi_bed: float = param(29.0, "degree", 0.0, 89.0, "basal friction angle")
    phi_int: float = param(40.0, "degree", 0.0, 89.0, "internal friction angle", lo_open=True)
    lambda0: float = param(0.0, "1", 0.0, 1.0, "basal pore-pressure ratio p_bed / sigma_bed (peak, after release)")
    rho: float = param(1600.0, "kg m-3", 1.0, 1e5, "mixture bulk density")
    rho_f: float = param(0.0, "kg m-3", 0.0, 1e5, "pore-fluid density (0 for a dry granular material in air)")
    viscosity: float = param(0.0, "Pa s", 0.0, 1e6, "pore-fluid viscosity mu (0 switches the viscous term off)")
    fluid_fraction: float = param(0.0, "1", 0.0, 1.0, "pore-fluid volume fraction v_f", hi_open=True)
    earth_pressure: str = "switching"
    k_strain: float = param(0.04, "1", 0.0, 1e6, "mobilisation strain of the lateral stress coefficient: k "
                            "relaxes towards its active or passive value over this much strain and keeps its value "
                            "at rest (0: the paper's instantaneous switch by the sign of div v)")
    grain_diameter: float = param(0.0, "m", 0.0, 10.0, "representative grain diameter: films thinner than it "
                                  "neither count as moving nor hold a run open (0: every wet cell counts)")
    rheology: str = choice("mixture", RHEOLOGIES, "momentum equations: 'mixture' (the debris-flow equations, "
                           "internal friction phi_int), 'coulomb' (isotropic Savage-Hutter, mu = tan(phi_bed)) or "
                           "'voellmy' (coulomb plus turbulent resistance rho g v^2 / xi)")
    xi: float = param(4000.0, "m s-2", 1.0, 1e6, "Voellmy turbulence coefficient: turbulent basal resistance "
                      "rho g v^2 / xi (rheology 'voellmy' only)")

    def __post_init__(self):
        check_parameters(self)
        if self.rheology == "mixture" and self.phi_bed > self.phi_int:
            raise ValueError(f"phi_bed must not exceed phi_int (the lateral stress coefficient is undefined "
                             f"otherwise), got phi_bed = {self.phi_bed} > phi_int = {self.phi_int} degrees")
        if self.earth_pressure not in EARTH_PRESSURE_MODES:
            raise ValueError(f"earth_pressure must be one of {EARTH_PRESSURE_MODES}, got {self.earth_pressure!r}")
        if self.rheology != "mixture" and self.earth_pressure not in ("switching", "isotropic"):
            raise ValueError(f"earth_pressure = {self.earth_pressure!r} needs rheology = 'mixture'; the "
                             f"{self.rheology!r} rheology has isotropic stress (k = 1)")
        if self.rho_f > self.rho:
            raise ValueError(f"rho_f must not exceed the mixture density rho = {self.rho}, got {self.rho_f}")

    @property
    def internal_friction(self) -> bool:
        """Whether the internal friction terms act (lateral stress k_ap and transverse shear): the mixture only."""
        return self.rheology == "mixture"

    @property
    def stress_mode(self) -> str:
        """The earth-pressure mode the kernels use: ``earth_pressure``, or isotropic without internal friction."""
        return self.earth_pressure if self.internal_friction else "isotropic"

    @property
    def k_act_pass(self) -> tuple[float, float]:
        """(k_act, k_pass) of Iverson & Denlinger (2001, eq. 7), from :func:`solver.riemann.earth_pressure`;
        (1, 1) without internal friction."""
        if not self.internal_friction:
            return 1.0, 1.0
        from .riemann import earth_pressure
        return earth_pressure(math.radians(self.phi_int), math.radians(self.phi_bed))

    def turbulence(self, g: float) -> float:
        """``g / xi`` (dimensionless; :func:`solver.sources.turbulent_drag`) of a Voellmy material, 0 otherwise."""
        return g / self.xi if self.rheology == "voellmy" else 0.0

    @property
    def lambda_hydrostatic(self) -> float:
        """Hydrostatic pore-pressure ratio rho_f / rho (0 for a dry material)."""
        return self.rho_f / self.rho

    @property
    def viscous_coefficient(self) -> float:
        """``2 v_f mu / rho`` (m^2/s): the pore-fluid resistance per unit area is this times |v| / h."""
        return 2.0 * self.fluid_fraction * self.viscosity / self.rho

    @property
    def dry(self) -> bool:
        return self.lambda0 == 0.0 and self.rho_f == 0.0
