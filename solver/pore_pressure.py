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
  ``v < 0 and dh/dy > eps``; elsewhere :math:`D_{body}`.  How large a fall counts is not given by the paper and
  is a stated uncertainty (``snout_criterion``): a gradient ``eps = snout_threshold`` (0.001), a depth step of
  ``snout_step`` across one cell (``eps = snout_step / spacing``), or any fall at all (``eps = 0``).
* Relaxation only dissipates.  Diffusion carries the excess over the target out of the layer; it has nothing to
  raise λ with, so a cell below its target keeps its λ.  Only the release ramp raises λ (and mixing, through
  the advected hλ, averages it).

Readings of the closure (``docs/pore_pressure.md``): snouts relax towards hydrostatic :math:`\lambda_h` (the
default of ``physics.md``), or towards 0 with ``drained_snouts=True`` (the paper's coarse snouts "sustained
little or no positive pore fluid pressure"; the default of the debris-flow studies).  The body relaxes towards
:math:`\lambda_h` in both: its pore fluid stays and carries its own weight.  Gradients are central differences
of the bed-normal depth over bed distance, one-sided next to walls and edges.  A cell with no mass keeps the
target of the reading (``lambda_h``, or 0 when drained) and no pore fluid to speak of (hλ = h λ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .material import check_parameters, choice, param
from .state import DIST, H, HL, HU, HV


SNOUT_CRITERIA = ("gradient", "step", "none")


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
    snout_criterion: str = choice("gradient", SNOUT_CRITERIA, "what fall of depth in the flow direction makes a "
                                  "coarse snout: gradient > snout_threshold, a step > snout_step across one cell, "
                                  "or none (any fall)")
    snout_step: float = param(1e-2, "m", 0.0, math.inf, "depth fall across one cell beyond which a cell is a "
                              "coarse snout (snout_criterion = step); 1 cm, the USGS mixture's grain size")
    decay_constant: float = param(math.pi ** 2 / 4.0, "1", 0.0, math.inf, "c_D in the relaxation exp(-c_D D dt / "
                                  "h^2): pi^2/4 (slowest mode of a layer drained at its surface) or 3 (D-Claw)")
    lambda_hydrostatic: float | None = param(None, "1", 0.0, 1.0, "pore-pressure ratio λ relaxes towards (None: "
                                             "rho_f / rho, hydrostatic)", optional=True)
    initial: np.ndarray | None = None
    drained_snouts: bool = False

    def __post_init__(self):
        check_parameters(self)
        if not isinstance(self.drained_snouts, (bool, np.bool_)):
            raise ValueError(f"drained_snouts must be true or false, got {self.drained_snouts!r}")
        if self.initial is not None:
            a = np.asarray(self.initial, float)
            if not np.all(np.isfinite(a)) or a.min() < 0.0 or a.max() > 1.0:
                raise ValueError("initial must hold pore-pressure ratios in [0, 1]")
            if self.ramp_time != 0.0:
                raise ValueError(f"initial needs ramp_time = 0 (it replaces the ramp), got ramp_time = {self.ramp_time}")

    @property
    def snout_thresholds(self) -> tuple[float, float]:
        """(gradient, step) thresholds of :func:`snout_flags` under ``snout_criterion``."""
        return {"gradient": (self.snout_threshold, 0.0), "step": (0.0, self.snout_step),
                "none": (0.0, 0.0)}[self.snout_criterion]


@njit(inline="always", cache=True, error_model="numpy")
def is_snout(hu, hv, dx, dy, tx, ty):
    """Denlinger & Iverson (2001) eqs 24a-d: the depth falls in the direction of flow.

    Written without a division: ``hu``, ``hv`` carry the sign of the velocity (h > 0), ``dx = h_E - h_W`` and
    ``dy = h_N - h_S`` are the depth differences across the cell, and ``tx``, ``ty`` the thresholds on them
    (a gradient threshold times the distance between the neighbours used, plus a step threshold per cell).
    """
    return (hu > 0.0 and dx < -tx) or (hu < 0.0 and dx > tx) or (hv > 0.0 and dy < -ty) or \
        (hv < 0.0 and dy > ty)


@njit(parallel=True, cache=True, error_model="numpy")
def snout_flags(q, wall, fx, fy, h_dry, eps, step, j0, j1, i0, i1, out):
    """1 where a wet cell is a coarse snout, else 0 (depth differences from q[H], velocity signs from q[HU],
    q[HV]).

    A cell is flagged where the central depth gradient (one-sided next to walls and edges) falls beyond
    ``eps + step / spacing`` in the flow direction: ``eps`` alone is the gradient criterion, ``step`` alone a
    fall of ``step`` metres per cell spacing (``spacing``: the mean distance to the neighbours used).
    Returns (flagged cells, wet cells) in the box.
    """
    flagged = 0
    wet = 0
    for jj in prange(j1 - j0):
        f, w = _snout_row(q, wall, fx, fy, h_dry, eps, step, np.int64(j0 + jj), i0, i1, out)
        flagged += f
        wet += w
    return flagged, wet


# Cells in a chunk of the snout flags' row loop: a chunk with no wet cell is only written 0 (real scenes are mostly dry)
CHUNK = 32


@njit(cache=True, error_model="numpy")
def _snout_row(q, wall, fx, fy, h_dry, eps, step, j, i0, i1, out):
    """:func:`snout_flags` over cells i0 .. i1-1 of row j: (flagged, wet).

    The columns with both x neighbours on the grid go in chunks of ``CHUNK``: one with no wet cell is written 0
    after reading its depths alone, any other goes through :func:`_snout_span`; the two edge columns take
    :func:`_snout_cell`."""
    nx = q.shape[2]
    lo = min(max(i0, 1), i1)
    hi = max(min(i1, nx - 1), lo)
    flagged = 0
    wet = 0
    for i in range(i0, lo):
        f, w = _snout_cell(q, wall, fx, fy, h_dry, eps, step, j, np.int64(i), out)
        flagged += f
        wet += w
    h = q[H, j]
    o = out[j]
    for c0 in range(lo, hi, CHUNK):
        c1 = min(c0 + CHUNK, hi)
        if _any_above(h[c0:c1], h_dry):
            f, w = _snout_span(q, wall, fx, fy, h_dry, eps, step, j, c0, c1, out)
            flagged += f
            wet += w
        else:
            o[c0:c1] = 0
    for i in range(hi, i1):
        f, w = _snout_cell(q, wall, fx, fy, h_dry, eps, step, j, np.int64(i), out)
        flagged += f
        wet += w
    return flagged, wet


@njit(cache=True, error_model="numpy")
def _any_above(h, h_dry):
    """Whether any depth of the row view ``h`` is above ``h_dry`` (an or-reduction, which vectorises)."""
    wet = False
    for i in range(h.shape[0]):
        wet |= h[i] > h_dry
    return wet


@njit(cache=True, error_model="numpy")
def _snout_span(q, wall, fx, fy, h_dry, eps, step, j, lo, hi, out):
    """:func:`snout_flags` over cells lo .. hi-1 of row j, all with both x neighbours on the grid: (flagged, wet).

    One loop in select form over row views indexed from 0, which vectorises: a neighbour that is a wall, or a row
    beyond the grid's edge (read, clamped, but not used), adds nothing, as in :func:`_snout_cell`, and the sums
    run in its order, so the flags are the same."""
    ny = q.shape[1]
    flagged = 0
    wet = 0
    has_n = j + 1 < ny
    has_s = j >= 1
    jn = min(j + 1, ny - 1)
    js = max(j - 1, 0)
    hc, hw, he, hn, hs = q[H, j, lo:hi], q[H, j, lo - 1:hi - 1], q[H, j, lo + 1:hi + 1], q[H, jn, lo:hi], \
        q[H, js, lo:hi]
    mx, my = q[HU, j, lo:hi], q[HV, j, lo:hi]
    wc, ww, we, wn, ws = wall[j, lo:hi], wall[j, lo - 1:hi - 1], wall[j, lo + 1:hi + 1], wall[jn, lo:hi], \
        wall[js, lo:hi]
    de, dw, dn, ds = fx[DIST, j, lo + 1:hi + 1], fx[DIST, j, lo:hi], fy[DIST, j + 1, lo:hi], fy[DIST, j, lo:hi]
    o = out[j, lo:hi]
    for k in range(hi - lo):
        h = hc[k]
        fluid = (h > h_dry) & (wc[k] == 0)
        use_e = we[k] == 0
        use_w = ww[k] == 0
        use_n = has_n & (wn[k] == 0)
        use_s = has_s & (ws[k] == 0)
        dx = 0.0
        tx = 0.0
        dx += (he[k] - h) if use_e else 0.0
        tx += (eps * de[k] + step) if use_e else 0.0
        dx += (h - hw[k]) if use_w else 0.0
        tx += (eps * dw[k] + step) if use_w else 0.0
        dy = 0.0
        ty = 0.0
        dy += (hn[k] - h) if use_n else 0.0
        ty += (eps * dn[k] + step) if use_n else 0.0
        dy += (h - hs[k]) if use_s else 0.0
        ty += (eps * ds[k] + step) if use_s else 0.0
        flag = fluid & is_snout(mx[k], my[k], dx, dy, tx, ty)
        o[k] = np.uint8(1) if flag else np.uint8(0)
        flagged += 1 if flag else 0
        wet += 1 if fluid else 0
    return flagged, wet


@njit(inline="always", cache=True, error_model="numpy")
def _snout_cell(q, wall, fx, fy, h_dry, eps, step, j, i, out):
    """:func:`snout_flags` in cell (j, i), any cell of the grid: (flagged, wet), each 0 or 1."""
    ny, nx = q.shape[1], q.shape[2]
    out[j, i] = 0
    h = q[H, j, i]
    if h <= h_dry or wall[j, i] != 0:
        return 0, 0
    dx = 0.0            # h_E - h_W over the neighbours that are not walls
    tx = 0.0
    if i + 1 < nx and wall[j, i + 1] == 0:
        dx += q[H, j, i + 1] - h
        tx += eps * fx[DIST, j, i + 1] + step
    if i >= 1 and wall[j, i - 1] == 0:
        dx += h - q[H, j, i - 1]
        tx += eps * fx[DIST, j, i] + step
    dy = 0.0
    ty = 0.0
    if j + 1 < ny and wall[j + 1, i] == 0:
        dy += q[H, j + 1, i] - h
        ty += eps * fy[DIST, j + 1, i] + step
    if j >= 1 and wall[j - 1, i] == 0:
        dy += h - q[H, j - 1, i]
        ty += eps * fy[DIST, j, i] + step
    if is_snout(q[HU, j, i], q[HV, j, i], dx, dy, tx, ty):
        out[j, i] = 1
        return 1, 1
    return 0, 1


@njit(parallel=True, cache=True, error_model="numpy")
def relax(q, lam, snout, lam_h, d_body, d_snout, c_d, dt, h_dry, drained, j0, j1, i0, i1):
    """Exact exponential relaxation of λ = hλ/h towards its target over dt, for λ above the target only (a cell
    below it has no source to rise with); writes λ into ``lam`` and hλ into q."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        _relax_row(q[H, j, i0:i1], q[HL, j, i0:i1], lam[j, i0:i1], snout[j, i0:i1], lam_h, d_body, d_snout, c_d,
                   dt, h_dry, drained)


@njit(cache=True, error_model="numpy")
def _relax_row(h_, hl, lam, snout, lam_h, d_body, d_snout, c_d, dt, h_dry, drained):
    """:func:`relax` over one row's views; a dry cell gets the reading's target for no mass.

    Branches, not selects: there is no vector ``exp`` here (numba has no SVML on this platform), and a loop in
    select form calls the scalar ``exp`` in every lane, dry cells included.  That halved the time on a grid wet
    throughout but took 2.5x as long on the USGS flume, whose box is mostly dry (``docs/kernels.md``)."""
    lam_dry = 0.0 if drained else lam_h
    for i in range(h_.shape[0]):
        h = h_[i]
        if h <= h_dry:
            lam[i] = lam_dry
            hl[i] = h * lam_dry
            continue
        front = snout[i] != 0
        d = d_snout if front else d_body
        target = lam_dry if front else lam_h
        lm = min(1.0, max(0.0, hl[i] / h))
        if lm > target:
            lm = target + (lm - target) * math.exp(-c_d * d * dt / (h * h))
        lam[i] = lm
        hl[i] = h * lm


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
    """λ of each wet cell at the step it came to rest (moving before, at rest now).  Selects over row views indexed
    from 0, which vectorise (a signed index ``i0 + ii`` kept the loop scalar)."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        h, mx, my = q[H, j, i0:i1], q[HU, j, i0:i1], q[HV, j, i0:i1]
        lm, was, at_rest = lam[j, i0:i1], was_moving[j, i0:i1], lam_at_rest[j, i0:i1]
        for i in range(i1 - i0):
            moving = (h[i] > h_dry) & ((mx[i] != 0.0) | (my[i] != 0.0))
            at_rest[i] = lm[i] if (was[i] != 0) & (not moving) else at_rest[i]
            was[i] = np.uint8(1) if moving else np.uint8(0)
