r"""Evolving dilatancy and basal pore pressure (Iverson & George 2014; George & Iverson 2014): the model of D-Claw,
a separate model beside the paper's pore-pressure closure (:mod:`solver.pore_pressure`).

Carried fields
--------------
The solid volume fraction :math:`m` (as :math:`hm`) and the basal pore-fluid pressure :math:`p_b` (as
:math:`h\lambda` with :math:`\lambda = p_b / (\rho g_z h)`), moved with the mass by the step's own face mass fluxes
(upwind by their sign, :func:`transport`), so that :math:`h`, :math:`hm` and :math:`h\lambda` see the same
fluxes and a uniform field stays uniform; :math:`hm` exactly conservatively, λ kept within the values it is made
of.  :math:`\rho = \rho_s m + \rho_f (1 - m)`.

Source step (D-Claw's, frozen coefficients over a step, :func:`source`)
----------------------------------------------------------------------
.. math::
    \frac{dp_b}{dt} = -\zeta \frac{2k}{h\mu} (p_b - \rho_f g_z h) - \frac{3 |v|}{\alpha h} \tan\psi, \qquad
    D = -\frac{2k}{h\mu} (p_b - \rho_f g_z h),

    \frac{dh}{dt} = \frac{\rho - \rho_f}{\rho} D, \qquad \frac{d(hm)}{dt} = -\frac{\rho_f}{\rho} D m
    \quad (\rho h \text{ unchanged}),

with the permeability :math:`k = k_r \exp(-(m - m_r)/s_k)`, the compressibility
:math:`1/\alpha = m (\sigma_e + \sigma_0)/a`, :math:`\sigma_e = \rho g_z h - p_b`,
:math:`\zeta = 3/(2\alpha h) + g_z \rho_f (\rho - \rho_f)/(4\rho)`, and the dilatancy angle

.. math::
    \tan\psi = c_1 (m - m_{eq}) \tanh(\dot\gamma / \dot\gamma_0), \qquad
    m_{eq} = \frac{m_{crit}}{1 + \sqrt{N}}, \qquad N = \frac{\mu \dot\gamma}{\rho_s \dot\gamma^2 \delta^2 + \sigma_e},
    \qquad \dot\gamma = 2 |v| / h.

:math:`p_b` is integrated exactly for frozen coefficients (a linear ODE: relaxation towards hydrostatic at the rate
:math:`r = 2 k \zeta / (h \mu)`, shifted by the dilatancy forcing), so a flow at rest relaxes exactly towards
:math:`\rho_f g_z h`; it is then kept in :math:`[0, \rho g_z h]`.  Dilation moves :math:`hm` by its exact
exponential and :math:`h` so that :math:`\rho h` is unchanged: the mixture's mass (solid and fluid) is conserved
to round-off, and its volume changes by what dilation draws in (:attr:`DilatantPorePressure.volume_change`).

Basal friction is :math:`\sigma_e \tan(\phi_{bed} + \psi)`.  The kernels take one :math:`\tan\phi_{bed}` and a
per-cell λ, so the process hands them the λ that gives exactly that resistance,
:math:`1 - \lambda_k = (1 - \lambda) \tan(\phi_{bed} + \psi) / \tan\phi_{bed}`; it reaches the stopping impulse and
the static hold alike.  The momentum equations are D-Claw's with :math:`\kappa = 1`: isotropic lateral stress and
no transverse shear (:meth:`Dilatancy.kernel_material`), so λ does not enter the wave speed.

Known limits
------------
* :math:`p_b` moves with the mass as λ (the paper's tracer), where D-Claw's :math:`p_b` equation lets a column that
  thins or thickens change :math:`p_b` by :math:`\rho g_z \varrho\, \delta h` with
  :math:`\varrho = (\rho_f + 3\rho)/(4\rho)` instead of :math:`\lambda \rho g_z\, \delta h`.  This is what makes
  :math:`c_1 = 0`, :math:`k = 0` exactly the present model with a constant λ.
* The pore-fluid drag keeps the released :math:`1 - m_0` and :math:`\rho(m_0)`; :math:`m` is transported to first
  order in either scheme.
* No segregation and no entrainment (D-Claw's optional parts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit, prange

from .material import Material, check_parameters, param
from .pore_pressure import record_rest
from .state import GZ, H, HL, HU, HV, INVA, LEN


@dataclass(frozen=True)
class Dilatancy:
    """Parameters of the dilatancy model, from the D-Claw set-up of the USGS flume gate releases (George & Iverson
    2014; repository dlgeorge/flume, ``GateRelease1``: the table ``DClaw_parameters.tex``, "estimated value ...
    used in the included publications", and ``setrun.py``).  The basal friction angle, the pore-fluid density and
    its viscosity are the material's (:attr:`Material.phi_bed`, ``rho_f``, ``viscosity``; the same table gives
    40.7 degrees, 1100 kg/m^3 and 0.01 Pa s); the material's ``rho`` and ``lambda0`` are not used (ρ follows m,
    and p_b starts hydrostatic).

    Every field carries its units, allowed range and meaning; a value outside its range raises ``ValueError``.
    """

    m0: float = param(0.61, "1", 0.0, 1.0, "solid volume fraction at release (setrun.py: 0.61)", lo_open=True,
                      hi_open=True)
    m_crit: float = param(0.64, "1", 0.0, 1.0, "critical-state solid volume fraction (0.64; likely 0.62-0.66)",
                          lo_open=True, hi_open=True)
    c1: float = param(1.0, "1", 0.0, 100.0, "dilatancy coefficient in tan psi = c1 (m - m_eq) (1; 0 switches "
                      "dilatancy off)")
    permeability: float = param(5e-9, "m2", 0.0, 1e-3, "hydraulic permeability k_r at m = m_perm (5e-9; likely "
                                "1e-12-1e-8; 0: no drainage and no dilation)")
    m_perm: float = param(0.60, "1", 0.0, 1.0, "solid fraction at which k = permeability (setrun.py: 0.60)",
                          hi_open=True)
    perm_scale: float = param(0.04, "1", 0.0, 1.0, "solid-fraction scale of k = k_r exp(-(m - m_perm) / "
                              "perm_scale) (D-Claw: 0.04)", lo_open=True)
    compressibility: float = param(0.03, "1", 0.0, 10.0, "compressibility constant a of alpha = a / (m (sigma_e + "
                                   "sigma_0)) (0.03; likely 0.01-0.05)", lo_open=True)
    sigma_0: float = param(1000.0, "Pa", 0.0, 1e7, "reference effective stress of the compressibility (D-Claw: "
                           "1000 Pa)")
    grain_length: float = param(0.00155, "m", 0.0, 1.0, "grain-collision length delta in N (setrun.py: 1.55 mm)")
    rho_s: float = param(2700.0, "kg m-3", 1.0, 1e5, "grain density (D-Claw: 2700)")
    shear_scale: float = param(0.1, "s-1", 0.0, 1e6, "shear rate gamma_0 over which dilatancy is mobilised, tanh("
                               "gamma / gamma_0) (D-Claw: 0.1 1/s)", lo_open=True)
    lambda_initial: float | None = param(None, "1", 0.0, 1.0, "basal pore-pressure ratio p_b / (rho g_z h) at "
                                         "release (None: hydrostatic, rho_f / rho, as D-Claw's flume set-up)",
                                         optional=True)

    def __post_init__(self):
        check_parameters(self)

    def density(self, m: float, rho_f: float) -> float:
        """Mixture density ρ = ρ_s m + ρ_f (1 - m)."""
        return self.rho_s * m + rho_f * (1.0 - m)

    def check_material(self, material: Material) -> None:
        """The material must carry the pore fluid and the friction the model needs."""
        if not material.rho_f > 0.0:
            raise ValueError(f"the dilatancy model needs a pore fluid: material.rho_f must be > 0, got "
                             f"{material.rho_f}")
        if not material.viscosity > 0.0:
            raise ValueError(f"the dilatancy model needs the pore-fluid viscosity: material.viscosity must be > 0 "
                             f"Pa s, got {material.viscosity}")
        if not material.phi_bed > 0.0:
            raise ValueError(f"the dilatancy model needs friction: material.phi_bed must be > 0 degrees, got "
                             f"{material.phi_bed}")
        if not material.rho_f < self.rho_s:
            raise ValueError(f"rho_s must exceed the pore-fluid density rho_f = {material.rho_f}, got {self.rho_s}")

    def kernel_material(self, material: Material) -> Material:
        """What the kernels see: D-Claw's momentum equations (κ = 1: isotropic lateral stress, no internal
        friction terms) and the released mixture's density and fluid fraction for the pore-fluid drag."""
        self.check_material(material)
        rho = self.density(self.m0, material.rho_f)
        lam0 = material.rho_f / rho if self.lambda_initial is None else self.lambda_initial
        return replace(material, phi_int=material.phi_bed, earth_pressure="isotropic", rho=rho,
                       fluid_fraction=1.0 - self.m0, lambda0=lam0, k_strain=0.0)


@njit(inline="always", cache=True, error_model="numpy")
def m_equilibrium(speed, h, sig_e, m_crit, mu, rho_s, delta):
    """m_eq = m_crit / (1 + sqrt(N)), N = μ γ / (ρ_s γ² δ² + σ_e), γ = 2|v|/h (Boyer et al. 2011)."""
    shear = 2.0 * speed / h
    den = rho_s * shear * shear * delta * delta + sig_e
    n = mu * shear / den if den > 0.0 else 0.0
    return m_crit / (1.0 + math.sqrt(n))


@njit(inline="always", cache=True, error_model="numpy")
def tan_psi(m, m_eq, speed, h, c1, shear0):
    """tan ψ = c1 (m - m_eq) tanh(γ/γ0), γ = 2|v|/h: dilative (> 0) denser than m_eq, none at rest."""
    return c1 * (m - m_eq) * math.tanh(2.0 * speed / h / shear0)


TAN_MAX = math.tan(math.radians(89.9))


@njit(inline="always", cache=True, error_model="numpy")
def kernel_lambda(lam, tanpsi, tanphi):
    """λ_k with (1 - λ_k) tan φ = (1 - λ) tan(φ + ψ): the λ under which the kernels' Coulomb friction is the
    dilatant one.  tan(φ + ψ) = (tan φ + tan ψ) / (1 - tan φ tan ψ), with φ + ψ kept in [0, 89.9] degrees."""
    if tanpsi <= -tanphi:
        t = 0.0
    else:
        den = 1.0 - tanphi * tanpsi
        t = (tanphi + tanpsi) / den if den * TAN_MAX > tanphi + tanpsi else TAN_MAX
    return 1.0 - (1.0 - lam) * t / tanphi


@njit(parallel=True, cache=True, error_model="numpy")
def transport(h_new, hm, hl, m, lam, mfx, mfy, fx, fy, inva, wall, dt, do_y, j0, j1, i0, i1, hm_out, hl_out):
    """hm and hλ after a step whose face mass fluxes (per unit face length) were ``mfx``, ``mfy`` and whose depths
    are now ``h_new``: the flux of each is the mass flux times m (λ) of the upwind cell, the values ``m``, ``lam``
    from before the step.  Writes ``hm_out``, ``hl_out`` over the box; walls keep theirs.

    hm is conserved exactly.  λ is kept within the values it was made of (the cell's and its upwind neighbours'):
    where a thin cell loses more than it held within the step and is refilled from upwind, the conservative
    update extrapolates, and p_b (not a conserved quantity) should not jump to 0 or to lithostatic there."""
    ny, nx = wall.shape
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            if wall[j, i] != 0:
                hm_out[j, i] = hm[j, i]
                hl_out[j, i] = hl[j, i]
                continue
            lc = lam[j, i]
            lo = lc
            hi = lc
            fw = mfx[j, i] * fx[LEN, j, i]          # into the cell where > 0
            fe = mfx[j, i + 1] * fx[LEN, j, i + 1]  # out of the cell where > 0
            mw = m[j, i]
            lw = lc
            if fw > 0.0 and i >= 1:
                mw = m[j, i - 1]
                lw = lam[j, i - 1]
            me = m[j, i]
            le = lc
            if fe < 0.0 and i + 1 < nx:
                me = m[j, i + 1]
                le = lam[j, i + 1]
            lo = min(lo, min(lw, le))
            hi = max(hi, max(lw, le))
            dm = fe * me - fw * mw
            dl = fe * le - fw * lw
            if do_y:
                fs = mfy[j, i] * fy[LEN, j, i]
                fn = mfy[j + 1, i] * fy[LEN, j + 1, i]
                ms = m[j, i]
                ls = lc
                if fs > 0.0 and j >= 1:
                    ms = m[j - 1, i]
                    ls = lam[j - 1, i]
                mn = m[j, i]
                ln = lc
                if fn < 0.0 and j + 1 < ny:
                    mn = m[j + 1, i]
                    ln = lam[j + 1, i]
                lo = min(lo, min(ls, ln))
                hi = max(hi, max(ls, ln))
                dm += fn * mn - fs * ms
                dl += fn * ln - fs * ls
            c = dt * inva[j, i]
            hm_out[j, i] = hm[j, i] - c * dm
            v = hl[j, i] - c * dl
            h = h_new[j, i]
            if h > 0.0:
                v = min(max(v, lo * h), hi * h)
            hl_out[j, i] = v


@njit(inline="always", cache=True, error_model="numpy")
def _integrate(p0, x, m, rho, gz, h, speed, dt, c1, m_crit, k, mu, rho_s, delta, shear0, a, sigma_0, rho_f):
    """The exact step of dp/dt = -r (p - p_h) - F from p0, with r and F evaluated at pore pressure x:
    ``(p at the end, p averaged over the step, m_eq, r dt)``, both pressures kept in [0, ρ g_z h].

    r = 2 k ζ / (h μ), ζ = 3 / (2 α h) + g_z ρ_f (ρ - ρ_f) / (4 ρ), F = 3 |v| tan ψ / (α h),
    1/α = m (σ_e + σ_0) / a; p(t) = p0 - (r (p0 - p_h) + F) (1 - exp(-r t)) / r."""
    litho = rho * gz * h
    p_h = rho_f * gz * h
    sig_e = max(0.0, litho - x)
    m_eq = m_equilibrium(speed, h, sig_e, m_crit, mu, rho_s, delta)
    tp = tan_psi(m, m_eq, speed, h, c1, shear0)
    inv_alpha = m * (sig_e + sigma_0) / a
    zeta = 1.5 * inv_alpha / h + gz * rho_f * (rho - rho_f) / (4.0 * rho)
    r = 2.0 * k * zeta / (h * mu)
    forcing = 3.0 * speed * tp * inv_alpha / h
    rdt = r * dt
    if rdt > 1e-6:
        phi1 = -math.expm1(-rdt) / r
        g = (dt - phi1) / rdt
    else:
        phi1 = dt * (1.0 - 0.5 * rdt)
        g = dt * (0.5 - rdt / 6.0)
    excess = r * (p0 - p_h) + forcing
    return (min(max(p0 - excess * phi1, 0.0), litho), min(max(p0 - excess * g, 0.0), litho), m_eq, rdt)


@njit(parallel=True, cache=True, error_model="numpy")
def source(q, hm, hl, m, lam, lam_k, aux, wall, h_dry, dt, m0, c1, m_crit, k_r, m_perm, perm_scale, a, sigma_0,
           delta, rho_s, shear0, rho_f, mu, tanphi, j0, j1, i0, i1, dvol):
    """The dilatancy source step over dt in every wet cell of the box (see the module docstring), then m, λ and
    the kernels' λ_k of the new state.  ``dvol[j]`` gets the volume that dilation added to row j (m^3)."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        added = 0.0
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            if wall[j, i] != 0:
                continue
            h = q[H, j, i]
            gz = aux[GZ, j, i]
            if h <= h_dry:
                # a film: it keeps what it carries, and what it says of m and λ is bounded
                mm = min(1.0, max(0.0, hm[j, i] / h)) if h > 0.0 else m0
                m[j, i] = mm
                lm = min(1.0, max(0.0, hl[j, i] / h)) if h > 0.0 else rho_f / (rho_s * mm + rho_f * (1.0 - mm))
                lam[j, i] = lm
                lam_k[j, i] = lm
                continue
            mm = min(1.0, max(0.0, hm[j, i] / h))
            rho = rho_s * mm + rho_f * (1.0 - mm)
            lm = min(1.0, max(0.0, hl[j, i] / h))
            speed = math.sqrt(q[HU, j, i] ** 2 + q[HV, j, i] ** 2) / h
            p = lm * rho * gz * h
            p_h = rho_f * gz * h
            litho = rho * gz * h
            k = k_r * math.exp(-(mm - m_perm) / perm_scale)
            p1, pm1, meq1, rdt = _integrate(p, p, mm, rho, gz, h, speed, dt, c1, m_crit, k, mu, rho_s, delta, shear0,
                                            a, sigma_0, rho_f)
            p_new, p_mean, m_eq = p1, pm1, meq1
            if rdt > 1.0 or abs(p1 - p) > 1e-3 * litho:
                # stiff: the coefficients (through sigma_e in N and alpha) depend on p itself, and a step with them
                # frozen can overshoot the pressure at which they balance and flip between 0 and lithostatic from
                # one step to the next (a fast layer near the critical state: the dilatancy forcing alone moves p by
                # more than rho g_z h in a step).  Where it does, solve p = G(p) (the exact step with the
                # coefficients at its end) on [p, p1] by the Illinois method (to 1e-6 of rho g_z h, 8 tries at most).
                p2 = _integrate(p, p1, mm, rho, gz, h, speed, dt, c1, m_crit, k, mu, rho_s, delta, shear0, a, sigma_0,
                                rho_f)[0]
                fa = p - p1
                fb = p1 - p2
                if fa * fb < 0.0:
                    xa = p
                    xb = p1
                    for _ in range(8):
                        xc = xb - fb * (xb - xa) / (fb - fa)
                        pc, pmc, meqc, _ = _integrate(p, xc, mm, rho, gz, h, speed, dt, c1, m_crit, k, mu, rho_s,
                                                       delta, shear0, a, sigma_0, rho_f)
                        fc = xc - pc
                        p_new, p_mean, m_eq = pc, pmc, meqc
                        if abs(fc) <= 1e-6 * litho:
                            break
                        if fc * fb < 0.0:
                            xa = xb
                            fa = fb
                        else:
                            fa *= 0.5
                        xb = xc
                        fb = fc
            p = p_new
            d = -2.0 * k / (h * mu) * (p_mean - p_h)
            # dm/dt = -m D / h; m moves towards m_eq and, where the step is longer than that relaxation, stops at
            # it rather than overshooting (thin fast films, where 2|v|/h dt >> 1)
            m_new = mm * math.exp(-d * dt / h)
            if (m_new - m_eq) * (mm - m_eq) < 0.0:
                m_new = m_eq
            m_new = min(max(m_new, 0.0), 1.0)
            if m_new == mm:
                h_new = h
                hm_new = hm[j, i]
            else:
                # ρ h = ρ_f h + (ρ_s - ρ_f) hm is unchanged: the mixture's mass is conserved, its volume follows m
                h_new = (rho_f * h + (rho_s - rho_f) * hm[j, i]) / (rho_s * m_new + rho_f * (1.0 - m_new))
                hm_new = m_new * h_new
            mm = m_new
            rho = rho_s * mm + rho_f * (1.0 - mm)
            lm = min(1.0, max(0.0, p / (rho * gz * h_new)))
            scale = h_new / h
            q[HU, j, i] *= scale
            q[HV, j, i] *= scale
            q[H, j, i] = h_new
            hm[j, i] = hm_new
            hl[j, i] = lm * h_new
            added += (h_new - h) / aux[INVA, j, i]
            m[j, i] = mm
            lam[j, i] = lm
            sig_e = max(0.0, rho * gz * h_new * (1.0 - lm))
            m_eq = m_equilibrium(speed, h_new, sig_e, m_crit, mu, rho_s, delta)
            lam_k[j, i] = kernel_lambda(lm, tan_psi(mm, m_eq, speed, h_new, c1, shear0), tanphi)
        dvol[j] = added


class DilatantPorePressure:
    """The process of the dilatancy model: carries hm and hλ with the step's mass fluxes, applies the source step
    and hands the kernels λ_k (:func:`kernel_lambda`).  :attr:`lam` and :attr:`m` hold the true λ = p_b / (ρ g_z h)
    and the solid fraction; :attr:`volume_change` the volume dilation has added (m^3, negative: contraction)."""

    name = "dilatancy"
    tracer = False              # the stepper does not carry hλ: this process moves hm and hλ itself
    keep_mass_flux = True
    rest_after = 0.0
    snout_share = float("nan")

    def __init__(self, model: Dilatancy, material: Material, shape):
        model.check_material(material)
        self.model = model
        self.rho_f = material.rho_f
        self.mu = material.viscosity
        self.tanphi = math.tan(math.radians(material.phi_bed))
        self.lam_h = material.rho_f / model.density(model.m0, material.rho_f)
        ny, nx = shape
        self.m = np.full(shape, model.m0)
        self.lam = np.full(shape, self.lam_h if model.lambda_initial is None else model.lambda_initial)
        self.hm = np.zeros(shape)
        self.hl = np.zeros(shape)
        self._hm = np.zeros(shape)
        self._hl = np.zeros(shape)
        self.dvol = np.zeros(ny)
        self.volume_change = 0.0
        self.was_moving = np.zeros(shape, np.uint8)
        self.lam_at_rest = np.full(shape, np.nan)

    def lambda_of(self, state) -> np.ndarray:
        """The true λ = p_b / (ρ g_z h) of each cell (the kernels get λ_k in ``state.lam``)."""
        return self.lam

    def start(self, state) -> None:
        h = state.q[H]
        self.hm[:] = self.m * h
        self.hl[:] = self.lam * h
        # at rest ψ = 0, so λ_k = λ; a released mass that already moves has ψ = 0 for its first step
        state.lam[:] = self.lam
        state.q[HL] = self.hl

    def after_step(self, state, setup, t: float, t_new: float, box, stepper=None) -> None:
        d = self.model
        j0, j1, i0, i1 = box
        dt = t_new - t
        q = state.q
        transport(q[H], self.hm, self.hl, self.m, self.lam, stepper.mfx, stepper.mfy, setup.fx, setup.fy,
                  setup.aux[INVA], setup.wall, dt, setup.do_y, j0, j1, i0, i1, self._hm, self._hl)
        self.hm[j0:j1, i0:i1] = self._hm[j0:j1, i0:i1]
        self.hl[j0:j1, i0:i1] = self._hl[j0:j1, i0:i1]
        source(q, self.hm, self.hl, self.m, self.lam, state.lam, setup.aux, setup.wall, setup.h_dry, dt, d.m0, d.c1,
               d.m_crit, d.permeability, d.m_perm, d.perm_scale, d.compressibility, d.sigma_0, d.grain_length,
               d.rho_s, d.shear_scale, self.rho_f, self.mu, self.tanphi, j0, j1, i0, i1, self.dvol)
        self.volume_change += float(self.dvol[j0:j1].sum())
        record_rest(q, self.lam, self.was_moving, self.lam_at_rest, setup.h_dry, j0, j1, i0, i1)

    def mixture_mass(self, q: np.ndarray, cell_area: np.ndarray) -> float:
        """∫ ρ h dA = ∫ (ρ_f h + (ρ_s - ρ_f) hm) dA (kg): solid and fluid together."""
        return float(np.sum((self.rho_f * q[H] + (self.model.rho_s - self.rho_f) * self.hm) * cell_area))
