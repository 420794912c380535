"""The paper's four experiments (Denlinger & Iverson 2001, sec. 3-4, Table 1) as declarations.

Every number is a measured value of Table 1 or a geometric fact of the flumes; nothing is tuned to a result.
Geometry notes (from the verification notes and the public D-Claw set-up of the USGS flume):

* Small flume: 31.4 deg Formica plane, a 10 cm radius bend centred on the break at x = 100 cm, horizontal runout,
  20 cm between vertical walls; 290 cm^3 of sand behind a vertical gate whose foot is at x = 62.5 cm, graded
  level.  In bed coordinates the gravitationally vertical gate leans upslope: the sand is a triangle with zero
  depth at the gate foot, its bed-normal apex 3.59 cm deep at 62.5 - 3.59 tan(31.4) = 60.3 cm, and its level top
  reaching the bed 8.1 cm upslope of the foot (centroid 59.1 cm).  Wide gate: the whole width opens.  Narrow
  gate: a 4 cm slot in the centre of a barrier that stays in place.  Paper grid 0.5 cm.
* USGS flume: 2 m wide concrete chute, 31 deg from the gate (x = 0) to x = 78 m, a 10 m radius bend to 2.5 deg
  ending at 82.97 m, then the 2.5 deg runout.  Side walls end at 82.5 m (1994, unconfined) or 89.9 m (1995,
  confined).  Source wedge (x, h) = (-4.7, 0), (-4.18, 0.83), (-0.98, 1.63), (0, 0): 9.9 m^3.  Gauges at 2, 33
  and 67 m.  Paper grid 0.25 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from solver import Dilatancy, Material, PorePressure, Scene, Terrain

CITATION = ("Denlinger, R. P. and Iverson, R. M. (2001), Flow of variably fluidized granular masses across "
            "three-dimensional terrain: 2. Numerical predictions and experimental tests, J. Geophys. Res. 106(B1).")

# grain diameters: the flume sand is about 0.5 mm; the USGS mixture is 56 % gravel (2-32 mm), about 1 cm
SAND = Material(phi_bed=29.0, phi_int=40.0, lambda0=0.0, rho=1600.0, rho_f=0.0, viscosity=2e-5,
                fluid_fraction=0.4, grain_diameter=5e-4)
DEBRIS = Material(phi_bed=28.0, phi_int=42.0, lambda0=0.9, rho=2000.0, rho_f=1200.0, viscosity=0.1,
                  fluid_fraction=0.4, grain_diameter=0.01)
# coarse snouts drain (docs/pore_pressure.md: the paper's snouts "sustained little or no positive pore fluid
# pressure", and the records' fronts carry lambda 0.03-0.15); the hydrostatic target of physics.md is the option
DEBRIS_PORE = PorePressure(d_body=1e-4, d_snout=1e-2, ramp_time=1.0, snout_threshold=1e-3, drained_snouts=True)

# The dilatancy model (George & Iverson 2014) with its own parameter table: the D-Claw set-up of these gate
# releases (dlgeorge/flume GateRelease1: DClaw_parameters.tex and setrun.py), not Table 1.  phi_bed 40.7 deg, pore
# fluid 1100 kg/m^3 at 0.01 Pa s, m0 = 0.61 (rho = 2076 kg/m^3); the mixture's grain size as above
DILATANCY = Dilatancy()
DILATANCY_DEBRIS = DILATANCY.kernel_material(Material(
    phi_bed=40.7, phi_int=40.7, rho=DILATANCY.density(DILATANCY.m0, 1100.0), rho_f=1100.0, viscosity=0.01,
    fluid_fraction=1.0 - DILATANCY.m0, grain_diameter=0.01, earth_pressure="isotropic"))


@dataclass(frozen=True)
class Experiment:
    """One experiment: how to build its scene at a cell size, and what to output."""

    name: str
    description: str
    dx: float                      # the paper's cell size (m)
    t_end: float                   # s; runs stop earlier when the mass is at rest
    contour: float                 # isopach interval (m)
    threshold: float               # thickness that counts as deposit (m)
    map_times: tuple               # s, isopach maps during flow
    gauges: tuple = ()             # bed x of depth gauges on the centre line (m)
    confined_to: float | None = None
    narrow: bool = False
    kind: str = "sand"
    citation: str = CITATION
    units: dict = field(default_factory=lambda: dict(x="m", y="m", depth="m", time="s"))

    @property
    def material(self) -> Material:
        return {"sand": SAND, "debris": DEBRIS, "dilatancy": DILATANCY_DEBRIS}[self.kind]

    @property
    def pore_pressure(self) -> PorePressure | Dilatancy | None:
        return {"sand": None, "debris": DEBRIS_PORE, "dilatancy": DILATANCY}[self.kind]

    def closure(self, snouts: str | None = None, snout_criterion: str | None = None) -> PorePressure | None:
        """The experiment's pore-pressure model with what coarse snouts relax towards (``"drained"`` or
        ``"hydrostatic"``) and the snout criterion overridden where given (None: the experiment's own)."""
        pp = self.pore_pressure
        if not isinstance(pp, PorePressure):
            return pp
        if snouts is not None:
            pp = replace(pp, drained_snouts=snouts == "drained")
        if snout_criterion is not None:
            pp = replace(pp, snout_criterion=snout_criterion)
        return pp

    def scene(self, dx: float | None = None) -> Scene:
        dx = self.dx if dx is None else dx
        return sand_scene(dx, self.narrow) if self.kind == "sand" else usgs_scene(dx, self.confined_to)

    @property
    def release_x(self) -> float:
        return 0.5851 if self.kind == "sand" else -2.0


def _cells(length: float, dx: float) -> int:
    return int(round(length / dx))


SAND_GATE = 0.625                  # m, bed x of the sand flume's gate line


def sand_wedge(x: np.ndarray, slope: float = 31.4, depth: float = 0.0359, length: float = 0.081) -> np.ndarray:
    """Bed-normal depth of sand graded level behind a gravitationally vertical gate whose foot is at SAND_GATE.

    A vertical face on a bed inclined at `slope` runs upslope in bed coordinates: depth (gate - x) / tan(slope)
    from the foot up to the apex, `depth` deep at gate - depth tan(slope); the level top falls from there to the
    bed at gate - length.  Same area as the wedge with its apex at the gate, centroid depth tan(slope) / 3 upslope.
    """
    apex = SAND_GATE - depth * math.tan(math.radians(slope))
    return np.interp(x, (SAND_GATE - length, apex, SAND_GATE), (0.0, depth, 0.0), left=0.0, right=0.0)


def sand_scene(dx: float, narrow: bool) -> Scene:
    x0, x1, width = 0.50, 1.40, 0.20
    t = Terrain.profile((31.4, 0.0), breaks=(1.0,), radii=(0.1,), nx=_cells(x1 - x0, dx), ny=_cells(width, dx),
                        dx=dx, x_min=x0)
    h0 = np.broadcast_to(sand_wedge(t.x), t.shape).copy()
    walls = None
    if narrow:
        walls = np.zeros(t.shape, bool)
        i = int(np.searchsorted(t.x, SAND_GATE))      # first cell downslope of the gate line
        walls[:, i] = True
        walls[np.abs(t.y) < 0.02, i] = False           # the 4 cm slot
    return Scene(t, h0, walls=walls, boundary={"x_hi": "open"})


USGS_WEDGE = ((-4.7, 0.0), (-4.18, 0.83), (-0.98, 1.63), (0.0, 0.0))


def usgs_scene(dx: float, confined_to: float | None) -> Scene:
    arc = 10.0 * math.radians(31.0 - 2.5)
    x0, x1, half = -4.75, 200.0, 10.0
    t = Terrain.profile((31.0, 2.5), breaks=(78.0 + 0.5 * arc,), radii=(10.0,), nx=_cells(x1 - x0, dx),
                        ny=_cells(2 * half, dx), dx=dx, x_min=x0)
    xs, hs = zip(*USGS_WEDGE)
    wedge = np.interp(t.x, xs, hs, left=0.0, right=0.0)
    inside = np.abs(t.y) < 1.0
    h0 = np.where(inside[:, None], wedge[None, :], 0.0)
    walls = np.zeros(t.shape, bool)
    end = 82.5 if confined_to is None else confined_to
    ring = (np.abs(t.y) >= 1.0) & (np.abs(t.y) < 1.0 + dx)
    walls[np.ix_(ring, t.x < end)] = True
    walls[np.ix_(np.abs(t.y) >= 1.0, t.x < -4.7 + dx)] = True
    return Scene(t, h0, walls=walls, boundary={"x_hi": "open", "y_lo": "open", "y_hi": "open"})


EXPERIMENTS = {
    "sand_flume_wide": Experiment(
        "sand_flume_wide", "dry sand released through a full-width gate (paper Figs 3, 5)", 0.005, 8.0, 0.001,
        0.001, (0.2, 0.4, 0.6, 0.8, 1.0, 1.2)),
    "sand_flume_narrow": Experiment(
        "sand_flume_narrow", "dry sand released through a 4 cm slot in a barrier that stays (paper Fig 6)",
        0.005, 8.0, 0.001, 0.001, (0.2, 0.4, 0.6, 0.8, 1.0, 1.2), narrow=True),
    "usgs_flume_unconfined": Experiment(
        "usgs_flume_unconfined", "USGS flume, 10 m^3 debris, unconfined runout (April 1994; paper Figs 4, 7, 8)",
        0.25, 60.0, 0.04, 0.04, (2.0, 4.0, 6.0, 8.0, 10.0, 12.0), gauges=(2.0, 33.0, 67.0), kind="debris"),
    "usgs_flume_confined": Experiment(
        "usgs_flume_confined", "USGS flume, walls extended 7.4 m across the runout (July 1995; paper Figs 4, 9)",
        0.25, 60.0, 0.04, 0.04, (2.0, 4.0, 6.0, 8.0, 10.0, 12.0), gauges=(2.0, 33.0, 67.0), kind="debris",
        confined_to=89.9),
    "usgs_flume_dilatancy": Experiment(
        "usgs_flume_dilatancy", "USGS flume, unconfined, with the dilatancy model (George & Iverson 2014; D-Claw's "
        "parameter table)", 0.25, 60.0, 0.04, 0.04, (2.0, 4.0, 6.0, 8.0, 10.0, 12.0), gauges=(2.0, 33.0, 67.0),
        kind="dilatancy"),
}


def register_scenes(register) -> None:
    """Entry point ``runout.scenes``: make the experiments available to study files (``experiment = NAME``)."""
    for name, experiment in EXPERIMENTS.items():
        register(name, experiment)
