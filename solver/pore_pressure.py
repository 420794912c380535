r"""Basal pore pressure that rises at release, advects with the flow and relaxes by diffusion (physics.md sec. 7).

Model
-----
* Before release λ is hydrostatic, :math:`\lambda_h = \rho_f/\rho`.  Over ``ramp_time`` after release it rises
  linearly, everywhere, to :math:`\lambda_0`.
* After the ramp, :math:`h\lambda` is advected with the mass flux (the tracer component of the HLLC fluxes) and
  relaxes towards hydrostatic, integrated exactly over a step:
  :math:`\lambda \leftarrow \lambda_h + (\lambda-\lambda_h)\exp(-c_D D \Delta t / h^2)`, with
  :math:`c_D = \pi^2/4` (slowest mode of a layer drained at its surface over an impermeable bed) or 3 (D-Claw).
* :math:`D = D_{snout}` in coarse snouts, where the depth falls in the flow direction (Denlinger & Iverson 2001,
  eqs 24a-d): ``u > 0 and dh/dx < -eps``, ``u < 0 and dh/dx > eps``, ``v > 0 and dh/dy < -eps`` or
  ``v < 0 and dh/dy > eps``; elsewhere :math:`D_{body}`.

Choices made here (also in ``docs/``): the relaxation target is hydrostatic :math:`\lambda_h`, not zero (the
pore fluid stays in the deposit and carries its own weight); gradients are central differences of the bed-normal
depth over bed distance, one-sided next to walls and edges; a cell with no mass keeps no λ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .material import check_parameters, param
from .state import DIST, H, HL, HU, HV


@dataclass(frozen=True)
class PorePressure:
    """Parameters of the evolving basal pore-pressure ratio.

    Every numeric field carries its units, allowed range and meaning in its ``metadata`` (as
    :class:`~solver.material.Material` does); they are checked on construction and a violation raises
    ``ValueError`` naming the field and its range.  ``initial`` (with ``ramp_time = 0`` only) is an (ny, nx) field
    of λ at release, in place of a uniform λ0.  ``drained_snouts=True`` relaxes coarse snouts towards λ = 0 instead
    of hydrostatic (an unsaturated, free-draining front that carries no pore pressure; off by default, as in
    physics.md).
    """

    d_body: float = param(1e-4, "m2 s-1", 0.0, math.inf, "hydraulic diffusivity D of the flow body")
    d_snout: float = param(1e-2, "m2 s-1", 0.0, math.inf, "hydraulic diffusivity D of coarse snouts")
    ramp_time: float = param(1.0, "s", 0.0, math.inf, "time for λ to rise from hydrostatic to lambda0 after "
                             "release")
    snout_threshold: float = param(1e-3, "1", 0.0, math.inf, "bed-normal depth gradient beyond which a cell "
                                   "whose depth falls in the flow direction is a coarse snout (eqs 24a-d)")
    decay_constant: float = param(math.pi ** 2 / 4.0, "1", 0.0, math.inf, "c_D in the relaxation exp(-c_D D dt / "
                                  "h^2): pi^2/4 (slowest mode of a layer drained at its surface) or 3 (D-Claw)")
    lambda_hydrostatic: float | None = param(None, "1", 0.0, 1.0, "pore-pressure ratio λ relaxes towards (None: "
                                             "rho_f / rho, hydrostatic)", optional=True)
    initial: np.ndarray | None = None
    drained_snouts: bool = False

    def __post_init__(self):
        check_parameters(self)
        if self.initial is not None:
            a = np.asarray(self.initial, float)
            if not np.all(np.isfinite(a)) or a.min() < 0.0 or a.max() > 1.0:
                raise ValueError("initial must hold pore-pressure ratios in [0, 1]")
            if self.ramp_time != 0.0:
                raise ValueError(f"initial needs ramp_time = 0 (it replaces the ramp), got ramp_time = {self.ramp_time}")


@njit(inline="always", cache=True, error_model="numpy")
def is_snout(u, v, dhdx, dhdy, eps):
    """Denlinger & Iverson (2001) eqs 24a-d: the depth falls in the direction of flow."""
    return (u > 0.0 and dhdx < -eps) or (u < 0.0 and dhdx > eps) or (v > 0.0 and dhdy < -eps) or \
        (v < 0.0 and dhdy > eps)


@njit(parallel=True, cache=True, error_model="numpy")
def snout_flags(q, wall, fx, fy, h_dry, eps, j0, j1, i0, i1, out):
    """1 where a wet cell is a coarse snout, else 0 (depth gradients from q[H], velocities from q[HU], q[HV])."""
    ny, nx = q.shape[1], q.shape[2]
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            out[j, i] = 0
            h = q[H, j, i]
            if h <= h_dry or wall[j, i] != 0:
                continue
            he = h
            hw = h
            de = 0.0
            dw = 0.0
            if i + 1 < nx and wall[j, i + 1] == 0:
                he = q[H, j, i + 1]
                de = fx[DIST, j, i + 1]
            if i >= 1 and wall[j, i - 1] == 0:
                hw = q[H, j, i - 1]
                dw = fx[DIST, j, i]
            hn = h
            hs = h
            dn = 0.0
            ds = 0.0
            if j + 1 < ny and wall[j + 1, i] == 0:
                hn = q[H, j + 1, i]
                dn = fy[DIST, j + 1, i]
            if j >= 1 and wall[j - 1, i] == 0:
                hs = q[H, j - 1, i]
                ds = fy[DIST, j, i]
            dhdx = (he - hw) / (de + dw) if de + dw > 0.0 else 0.0
            dhdy = (hn - hs) / (dn + ds) if dn + ds > 0.0 else 0.0
            if is_snout(q[HU, j, i] / h, q[HV, j, i] / h, dhdx, dhdy, eps):
                out[j, i] = 1


@njit(parallel=True, cache=True, error_model="numpy")
def relax(q, lam, snout, lam_h, d_body, d_snout, c_d, dt, h_dry, drained, j0, j1, i0, i1):
    """Exact exponential relaxation of λ = hλ/h towards ``lam_h`` over dt; writes λ into ``lam`` and hλ into q."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            h = q[H, j, i]
            if h <= h_dry:
                lam[j, i] = lam_h
                q[HL, j, i] = h * lam_h
                continue
            front = snout[j, i] != 0
            d = d_snout if front else d_body
            target = 0.0 if front and drained else lam_h
            lm = q[HL, j, i] / h
            lm = target + (lm - target) * math.exp(-c_d * d * dt / (h * h))
            lm = min(1.0, max(0.0, lm))
            lam[j, i] = lm
            q[HL, j, i] = h * lm


@njit(parallel=True, cache=True, error_model="numpy")
def set_uniform(q, lam, value, j0, j1, i0, i1):
    """λ = value in every cell of the box (the ramp after release)."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            lam[j, i] = value
            q[HL, j, i] = q[H, j, i] * value


@njit(parallel=True, cache=True, error_model="numpy")
def record_rest(q, lam, was_moving, lam_at_rest, h_dry, j0, j1, i0, i1):
    """λ of each wet cell at the step it came to rest (moving before, at rest now)."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            moving = q[H, j, i] > h_dry and (q[HU, j, i] != 0.0 or q[HV, j, i] != 0.0)
            if was_moving[j, i] != 0 and not moving:
                lam_at_rest[j, i] = lam[j, i]
            was_moving[j, i] = 1 if moving else 0
