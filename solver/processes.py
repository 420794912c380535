"""Processes that act on the state between steps; today the basal pore pressure (``physics.md`` sec. 7).

:func:`pore_pressure_process` gives :class:`EvolvingPorePressure` when λ evolves by the paper's closure,
:class:`~solver.dilatancy.DilatantPorePressure` for the dilatancy model (:class:`~solver.dilatancy.Dilatancy`),
and :class:`ConstantPorePressure` (a no-op: λ stays ``lambda0`` and no pore-pressure kernel runs) for a dry
material or without a model.

A process names its model (``name``: None, ``"closure"`` or ``"dilatancy"``), says whether the stepper carries hλ
(``tracer``) and whether it needs the step's face mass fluxes (``keep_mass_flux``), and keeps the volume its
sources added (``volume_change``); :meth:`after_step` gets the stepper.
"""

from __future__ import annotations

import numpy as np

from .dilatancy import DilatantPorePressure, Dilatancy
from .material import Material
from .plan import State
from .pore_pressure import PorePressure, record_rest, relax, set_uniform, snout_flags
from .state import H, HL


class ConstantPorePressure:
    """λ = λ0 everywhere, all the time: nothing to do.  Also what the other processes of λ share."""

    name = None
    tracer = False
    keep_mass_flux = False
    volume_change = 0.0
    rest_after = 0.0        # the fixed-point rest rule may fire from the start
    lam_at_rest = None
    snout_share = float("nan")

    def start(self, state: State) -> None:
        pass

    def lambda_of(self, state: State) -> np.ndarray:
        """The basal pore-pressure ratio p_b / σ of each cell (the array itself, updated in place)."""
        return state.lam

    def after_step(self, state: State, setup, t: float, t_new: float, box, stepper=None) -> None:
        pass


class EvolvingPorePressure(ConstantPorePressure):
    """Hydrostatic before release, a linear rise to λ0 over ``ramp_time``, then h λ advected with the mass flux
    (the stepper's tracer) and relaxed exactly between steps towards hydrostatic, or towards 0 in drained coarse
    snouts, faster in snouts, and never upwards (:func:`solver.pore_pressure.relax`).

    Also records λ of each cell at the step it came to rest (:attr:`lam_at_rest`) and the share of wet cells
    flagged as coarse snouts by the last step (:attr:`snout_share`, NaN during the ramp).  The fixed-point rest
    rule is only applied after the ramp (:attr:`rest_after`): a rising λ can remobilise a pile.
    """

    name = "closure"
    tracer = True

    def __init__(self, model: PorePressure, material: Material, shape):
        self.model = model
        self.lambda0 = material.lambda0
        self.lam_h = material.lambda_hydrostatic if model.lambda_hydrostatic is None else \
            float(model.lambda_hydrostatic)
        if model.initial is not None and np.shape(model.initial) != tuple(shape):
            raise ValueError(f"pore_pressure.initial must have the terrain's shape {tuple(shape)}, "
                             f"got {np.shape(model.initial)}")
        self.snout = np.zeros(shape, np.uint8)
        self.was_moving = np.zeros(shape, np.uint8)
        self.lam_at_rest = np.full(shape, np.nan)
        self.rest_after = model.ramp_time
        self.snout_share = float("nan")
        self.snout_eps, self.snout_step = model.snout_thresholds

    def start(self, state: State) -> None:
        pp = self.model
        if pp.ramp_time > 0.0:
            state.lam[:] = self.lam_h
        elif pp.initial is not None:
            state.lam[:] = pp.initial
        else:
            state.lam[:] = self.lambda0
        state.q[HL] = state.q[H] * state.lam

    def after_step(self, state: State, setup, t: float, t_new: float, box, stepper=None) -> None:
        """λ after the step from t to t_new over ``box``: the ramp, or snout flags and relaxation."""
        pp = self.model
        j0, j1, i0, i1 = box
        q, lam = state.q, state.lam
        if t_new <= pp.ramp_time and pp.ramp_time > 0.0:
            set_uniform(q, lam, self.lam_h + (self.lambda0 - self.lam_h) * t_new / pp.ramp_time, j0, j1, i0, i1)
        else:
            if t < pp.ramp_time:    # the step that ends the ramp: start from lambda0, relax the remainder
                set_uniform(q, lam, self.lambda0, j0, j1, i0, i1)
            flagged, wet = snout_flags(q, setup.wall, setup.fx, setup.fy, setup.h_dry, self.snout_eps,
                                       self.snout_step, j0, j1, i0, i1, self.snout)
            self.snout_share = flagged / wet if wet else 0.0
            relax(q, lam, self.snout, self.lam_h, pp.d_body, pp.d_snout, pp.decay_constant,
                  t_new - max(t, pp.ramp_time), setup.h_dry, pp.drained_snouts, j0, j1, i0, i1)
        record_rest(q, lam, self.was_moving, self.lam_at_rest, setup.h_dry, j0, j1, i0, i1)


def pore_pressure_process(model: PorePressure | Dilatancy | None, material: Material, shape):
    """The process for this run: the dilatancy model; evolving λ by the paper's closure only with a model and a
    material that is not dry; else none."""
    if isinstance(model, Dilatancy):
        return DilatantPorePressure(model, material, shape)
    if model is None or material.dry:
        return ConstantPorePressure()
    if not isinstance(model, PorePressure):
        raise ValueError(f"pore_pressure must be a PorePressure, a Dilatancy or None, got {type(model).__name__}")
    return EvolvingPorePressure(model, material, shape)
