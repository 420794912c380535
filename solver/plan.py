"""The one non-jitted boundary: turn a typed Scene and Material into what a run holds fixed and what it advances.

Nothing here is numerical.  :class:`Setup` (frozen) decides *what* the kernels compute for this scene (P4/P6 of
the architecture): curvature only on curved terrain, transverse shear and a y sweep only when the grid has more
than one row, λ transport only when pore pressure evolves, viscous resistance only when the fluid has a
viscosity.  :class:`State` holds the arrays a step advances.  Each stepper keeps its own scratch arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .material import Material
from .scene import Scene
from .state import EARTH_PRESSURE_MODES, H, HL, HU, HV, NSTATE


@dataclass(frozen=True, eq=False)
class Setup:
    """What is fixed for one run: terrain fields, boundaries, material coefficients and the terms switched on.

    ``aux``, ``fx``, ``fy`` are the terrain's per-cell fields and face geometry (see :mod:`solver.state`);
    ``wall`` the wall mask (uint8); ``open_x``/``open_y`` whether the lower / upper edge of each direction is
    open; ``tanphi = tan(phi_bed)``, ``sin_phi_int``, ``visc = 2 v_f mu / rho``, ``turb = g / xi`` (Voellmy; 0:
    none); ``h_dry`` the depth below which a cell has no velocity and ``h_tol`` the round-off below zero that is
    clipped; ``h_film`` the depth (the grain diameter) below which a moving or changing cell is not counted in the
    step's statistics; ``margin`` the cells the active box grows by (the stencil's reach); ``split``: the
    second-order step is dimensionally split (:class:`solver.steppers.SecondOrder`).
    """

    aux: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    wall: np.ndarray
    open_x: tuple[bool, bool]
    open_y: tuple[bool, bool]
    k_act: float
    k_pass: float
    mode: int
    tanphi: float
    sin_phi_int: float
    visc: float
    turb: float
    h_dry: float
    h_tol: float
    h_film: float
    k_strain: float
    do_y: bool
    curvature: bool
    transverse: bool
    tracer: bool
    order: int
    margin: int
    split: bool = False

    @property
    def shape(self) -> tuple[int, int]:
        return self.wall.shape

    @property
    def fields(self) -> int:
        """How many components of the state a step advances: h, hu, hv, and h lambda with the tracer."""
        return 4 if self.tracer else 3


@dataclass(eq=False)
class State:
    """What a step advances: the conserved state ``q[H|HU|HV|HL, j, i]``, λ and k_ap per cell (k is read back
    only when it relaxes with strain), and the length of the last step."""

    q: np.ndarray
    lam: np.ndarray
    kap: np.ndarray
    dt_prev: float = 0.0

    @property
    def depth(self) -> np.ndarray:
        return self.q[H]


def make_setup(scene: Scene, material: Material, order: int = 1, h_dry: float | None = None,
               tracer: bool = False, transverse: bool | None = None, split: bool = False,
               lam_fixed: bool = False) -> Setup:
    """The fixed part of a run of ``scene`` with ``material``; ``tracer``: λ is carried with the flow;
    ``transverse``: the transverse-shear source (None: wherever the grid has more than one row; False for models
    without it, as the dilatancy model's κ = 1 momentum equations); ``split``: dimensionally split second-order
    steps (order 2 only); ``lam_fixed``: λ stays λ0 for the whole run (no pore-pressure process).

    A mixture fluidized throughout (``lam_fixed`` and λ0 = 1) has no effective stress anywhere: the wave
    coefficient ``((1 - λ) k + λ) g_z`` is g_z whatever k is, and transverse shear, proportional to the gradient of
    ``(1 - λ) g_z h``, is zero.  Such a run takes k = 1 (the isotropic mode, which reads no neighbour) and no
    transverse shear, which changes no result: the equations are plain shallow water."""
    t = scene.terrain
    ny, nx = t.shape
    hmax = float(scene.depth.max()) if scene.depth.size else 0.0
    if h_dry is None:
        h_dry = 1e-6 * hmax
    elif not (math.isfinite(h_dry) and h_dry >= 0.0):
        raise ValueError(f"h_dry must be a finite depth >= 0 m, got {h_dry!r}")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    if not isinstance(split, (bool, np.bool_)):
        raise ValueError(f"split must be True or False, got {split!r}")
    if split and order != 2:
        raise ValueError("split = True needs order = 2: the first-order row sweep is unsplit")
    k_act, k_pass = material.k_act_pass
    fluidized = bool(lam_fixed) and material.lambda0 == 1.0
    e = scene.edges
    return Setup(
        aux=t.aux, fx=t.fx, fy=t.fy, wall=scene.walls.astype(np.uint8),
        open_x=(e["x_lo"] == "open", e["x_hi"] == "open"), open_y=(e["y_lo"] == "open", e["y_hi"] == "open"),
        k_act=k_act, k_pass=k_pass,
        mode=EARTH_PRESSURE_MODES["isotropic" if fluidized else material.stress_mode],
        tanphi=math.tan(math.radians(material.phi_bed)), sin_phi_int=math.sin(math.radians(material.phi_int)),
        visc=material.viscous_coefficient, turb=material.turbulence(t.g), h_dry=float(h_dry),
        h_tol=1e-12 * max(hmax, 1e-300), h_film=material.grain_diameter,
        k_strain=material.k_strain, do_y=ny > 1, curvature=t.curved,
        transverse=(ny > 1 and material.internal_friction and not fluidized
                    and (transverse is None or bool(transverse))),
        tracer=bool(tracer),
        order=order, margin=2 + (order == 2), split=bool(split))


def initial_state(scene: Scene, material: Material, setup: Setup) -> State:
    """The released mass at rest (or with the scene's initial velocity), λ = λ0 everywhere, k = 1."""
    ny, nx = setup.shape
    h0 = scene.depth
    q = np.zeros((NSTATE, ny, nx))
    q[H] = h0
    if scene.velocity is not None:
        wet = h0 > setup.h_dry
        q[HU] = np.where(wet, h0 * scene.velocity[0], 0.0)
        q[HV] = np.where(wet, h0 * scene.velocity[1], 0.0)
    lam = np.full((ny, nx), material.lambda0)
    q[HL] = lam * h0
    return State(q=q, lam=lam, kap=np.ones((ny, nx)))
