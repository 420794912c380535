r"""Pointwise Riemann kernels for the debris-flow equations (Iverson & Denlinger 2001).

Along a face normal n the homogeneous system is, per unit bed area,

.. math::

    \partial_t (h,\ h v_n,\ h v_t,\ h\lambda)
      + \partial_n (h v_n,\ h v_n^2 + \tfrac12 \kappa g_z h^2,\ h v_n v_t,\ h v_n \lambda) = 0,
    \qquad \kappa = (1-\lambda) k_{ap} + \lambda,

with eigenvalues :math:`v_n \mp c` and :math:`v_n` (twice), :math:`c = \sqrt{\kappa g_z h}`.  Each cell brings its
own frozen :math:`\kappa g_z` (called ``kg`` here), so the pressure :math:`P = \tfrac12 \kappa g_z h^2` jumps
across a face even where h does not.

:func:`hllc` is Toro's HLLC solver (Toro 2009, ch. 10) with

* two-rarefaction estimate :math:`c_* = \tfrac12(c_L+c_R) + \tfrac14(v_L - v_R)`,
  :math:`h_* = c_*^2 / \overline{\kappa g_z}`;
* wave speeds :math:`S_L = v_L - c_L q_L`, :math:`S_R = v_R + c_R q_R`,
  :math:`q_K = \sqrt{\tfrac12 (h_*+h_K) h_*/h_K^2}` if :math:`h_* > h_K` else 1.  The rarefaction curve lies
  below the shock curve, so :math:`h_*` is never below the exact star depth and these speeds are never slower
  than the exact waves; but into a thin film they overshoot by orders of magnitude (two films of 4 and 1
  micrometres colliding at 2.6 m/s: 47 m/s against the exact 1.7; a dam break onto a film of 0.1 micrometre:
  1770 against 6.1 m/s), which set a needlessly small time step at every dry front.  So they are bounded by
  the Riemann invariants of the two states, :math:`S_R \le \max(v_L + 2 c_L,\ v_R + c_R)` and
  :math:`S_L \ge \min(v_R - 2 c_R,\ v_L - c_L)`: no wave outruns the front of either state into a dry bed
  (the dry-front speeds below are the limit), so the time step follows the physical speeds of the flow;
* the pressure form of the contact speed, which stays consistent when :math:`\kappa` differs across the face,
  :math:`S_M = \dfrac{P_R - P_L + h_L v_L (S_L - v_L) - h_R v_R (S_R - v_R)}{h_L (S_L - v_L) - h_R (S_R - v_R)}`;
* dry neighbours (Denlinger & Iverson 2001, sec. 2.4): the front moves with the Riemann invariant
  :math:`v + 2c` of the wet side, :math:`S_R = v_L + 2 c_L` (right dry) or :math:`S_L = v_R - 2 c_R` (left dry),
  and the fan between the front and the wet side's other wave gets the HLL flux of those two speeds, whose
  momentum-to-mass ratio is the mean velocity of the fan (:math:`v_R - c_R/2` for a left dry side).  Placing the
  HLLC contact on the front instead (:math:`S_M = S_L`) is not consistent with the integral of the fan where the
  wet side moves away from the dry one: on a real DEM a film of 1.6 micrometres behind a layer of 7.7 cm moving
  away at 1.4 m/s received momentum 120 times its mass flux and left the step at 826 m/s.

Tangential velocity and :math:`\lambda` are upwinded by the sign of :math:`S_M` through the star states.

Known limits: where :math:`\kappa` differs across a face the speeds are estimates, not proven bounds, so
positivity of the update is checked by the stepper, which retries a step with a smaller time step if a depth
would go negative (none of the verification cases needs it).
"""

import math

from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def earth_pressure(phi_int_rad, phi_bed_rad):
    """Active and passive lateral stress coefficients (Iverson & Denlinger 2001, eq. 7).

    ``k = 2 [1 -/+ sqrt(1 - cos^2 phi_int (1 + tan^2 phi_bed))] / cos^2 phi_int - 1``.
    Requires ``phi_bed <= phi_int`` (the root is undefined otherwise).
    """
    c2 = math.cos(phi_int_rad) ** 2
    t2 = math.tan(phi_bed_rad) ** 2
    root = math.sqrt(max(0.0, 1.0 - c2 * (1.0 + t2)))
    return 2.0 * (1.0 - root) / c2 - 1.0, 2.0 * (1.0 + root) / c2 - 1.0


@njit(cache=True, error_model="numpy", inline="always")
def hllc(hL, unL, utL, lamL, kgL, hR, unR, utR, lamR, kgR, h_dry):
    """HLLC flux through a face from left/right primitive states.

    Parameters are plain floats: depth, normal and tangential velocity, pore-pressure ratio and
    ``kg = kappa * g_z`` of each side; ``h_dry`` is the depth below which a side counts as dry.

    Returns ``(F_h, F_n, F_t, F_lambda, s_max)``: mass, normal and tangential momentum and tracer
    (``h v_n lambda``) fluxes, and the largest wave speed magnitude.
    """
    wetL = hL > h_dry
    wetR = hR > h_dry
    if not wetL and not wetR:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    if not wetL:
        hL = 0.0
        unL = 0.0
        utL = 0.0
    if not wetR:
        hR = 0.0
        unR = 0.0
        utR = 0.0
    cL = math.sqrt(kgL * hL)
    cR = math.sqrt(kgR * hR)
    PL = 0.5 * kgL * hL * hL
    PR = 0.5 * kgR * hR * hR

    SM = 0.0        # the contact: only between two wet sides
    if not wetR:
        SL = unL - cL
        SR = unL + 2.0 * cL
    elif not wetL:
        SL = unR - 2.0 * cR
        SR = unR + cR
    else:
        c_star = 0.5 * (cL + cR) + 0.25 * (unL - unR)
        h_star = 0.0
        if c_star > 0.0:
            h_star = c_star * c_star / (0.5 * (kgL + kgR))
        qL = 1.0
        if h_star > hL:
            qL = math.sqrt(0.5 * (h_star + hL) * h_star / (hL * hL))
        qR = 1.0
        if h_star > hR:
            qR = math.sqrt(0.5 * (h_star + hR) * h_star / (hR * hR))
        SL = max(unL - cL * qL, min(unR - 2.0 * cR, unL - cL))
        SR = min(unR + cR * qR, max(unL + 2.0 * cL, unR + cR))
        mL = hL * (SL - unL)
        mR = hR * (SR - unR)
        SM = (PR - PL + mL * unL - mR * unR) / (mL - mR)

    smax = max(abs(SL), abs(SR))
    if SL >= 0.0:
        fh = hL * unL
        return fh, fh * unL + PL, fh * utL, fh * lamL, smax
    if SR <= 0.0:
        fh = hR * unR
        return fh, fh * unR + PR, fh * utR, fh * lamR, smax
    if not (wetL and wetR):
        # the HLL flux of the fan SL < 0 < SR next to a dry side, what flows being the wet side's material: with
        # the fan 3c wide it is (front speed) h / 3, carrying the fan's mean velocity v -/+ c/2
        if wetL:
            fh = SR * hL * (1.0 / 3.0)
            return fh, fh * (unL + 0.5 * cL), fh * utL, fh * lamL, smax
        fh = SL * hR * (1.0 / 3.0)
        return fh, fh * (unR - 0.5 * cR), fh * utR, fh * lamR, smax
    if SM >= 0.0:
        fh = hL * unL
        hs = hL * (SL - unL) / (SL - SM)
        return (fh + SL * (hs - hL),
                fh * unL + PL + SL * (hs * SM - hL * unL),
                fh * utL + SL * (hs - hL) * utL,
                (fh + SL * (hs - hL)) * lamL,
                smax)
    fh = hR * unR
    hs = hR * (SR - unR) / (SR - SM)
    return (fh + SR * (hs - hR),
            fh * unR + PR + SR * (hs * SM - hR * unR),
            fh * utR + SR * (hs - hR) * utR,
            (fh + SR * (hs - hR)) * lamR,
            smax)


@njit(cache=True, error_model="numpy", inline="always")
def face_balance(hL, kgL, gnL, fricL, hR, kgR, gnR, fricR, dist):
    """Static Coulomb balance of the column between two cell centres: ``(drive, resist)``.

    The column feels the pressure difference ``P_L - P_R`` and the along-normal gravity ``g_n h`` over the bed
    distance ``dist``; ``drive > 0`` pushes it from L towards R.  The bed resists with at most ``(1 - lambda)
    tan(phi_bed) g_z h`` per unit area (``fric`` passed in holds ``(1 - lambda) tan(phi_bed) g_z``), ``resist``
    in total.  Resting material is held if the drive towards where it would go does not exceed ``resist``.
    """
    drive = 0.5 * (kgL * hL * hL - kgR * hR * hR) + 0.5 * (gnL * hL + gnR * hR) * dist
    resist = 0.5 * (fricL * hL + fricR * hR) * dist
    return drive, resist


@njit(cache=True, error_model="numpy", inline="always")
def face_is_held(drive, resist):
    """A face between two cells at rest is held, and carries no mass, if the drive of :func:`face_balance` in
    either direction does not exceed the resistance, and there is a resistance: without friction (phi_bed = 0 or
    lambda = 1) a face is never held between resting cells.  There is nothing to hold there (between equal
    states at rest HLLC carries no mass either), and a held face is a rigid contact for the whole step, which took
    the momentum of every cell a wave entered within the step: on the frictionless circular dam break that was
    most of the second-order error at a Courant number of 0.8 (docs/benchmarks.md)."""
    return (abs(drive) <= resist) & (resist > 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def _wave_speeds(hL, unL, kgL, cL, ihL, hR, unR, kgR, cR, ihR):
    """``(S_L, S_R)`` of two wet sides (see the module docstring): the two-rarefaction star depth, the shock
    factors ``q_K``, and the bounds by the Riemann invariants of the two states."""
    c_star = max(0.0, 0.5 * (cL + cR) + 0.25 * (unL - unR))
    h_star = c_star * c_star / (0.5 * (kgL + kgR))
    qL = math.sqrt(0.5 * (h_star + hL) * h_star) * ihL if h_star > hL else 1.0
    qR = math.sqrt(0.5 * (h_star + hR) * h_star) * ihR if h_star > hR else 1.0
    return (max(unL - cL * qL, min(unR - 2.0 * cR, unL - cL)), min(unR + cR * qR, max(unL + 2.0 * cL, unR + cR)))


@njit(cache=True, error_model="numpy", inline="always")
def _contact_speed(hL, unL, PL, hR, unR, PR, SL, SR):
    """``S_M`` in the pressure form (see the module docstring); 0 where its denominator vanishes."""
    mL = hL * (SL - unL)
    mR = hR * (SR - unR)
    den = mL - mR
    return (PR - PL + mL * unL - mR * unR) / (den if den != 0.0 else 1.0)


@njit(cache=True, error_model="numpy", inline="always")
def _upwind_flux(hL, unL, utL, lamL, PL, hR, unR, utR, lamR, PR, SL, SR, SM, dry, dryR, fh_d, fn_d):
    """The flux of the region the face sees: the left or right state, the HLLC star state on the side of the
    contact, or, next to a dry side (``dry``; ``dryR``: the right one), the fan's flux ``(fh_d, fn_d)``;
    tangential velocity and lambda upwinded with it.  Returns ``(F_h, F_n, F_t, F_lambda, |S|max)``."""
    fhL = hL * unL
    fhR = hR * unR
    left = SL >= 0.0
    right = SR <= 0.0
    starL = SM >= 0.0
    # the star state on the side of the contact that the face sees
    Sx = SL if starL else SR
    hx = hL if starL else hR
    ux = unL if starL else unR
    dx = Sx - SM
    hs = hx * (Sx - ux) / (dx if dx != 0.0 else 1.0)
    fhx = fhL if starL else fhR
    fh_s = fhx + Sx * (hs - hx)
    fn_s = fhx * ux + (PL if starL else PR) + Sx * (hs * SM - hx * ux)
    fh = fhL if left else (fhR if right else (fh_d if dry else fh_s))
    fn = fhL * unL + PL if left else (fhR * unR + PR if right else (fn_d if dry else fn_s))
    upL = left or (not right and (dryR if dry else starL))
    return fh, fn, fh * (utL if upL else utR), fh * (lamL if upL else lamR), max(abs(SL), abs(SR))


@njit(cache=True, error_model="numpy", inline="always")
def hllc_wet(hL, unL, utL, lamL, kgL, cL, PL, ihL, hR, unR, utR, lamR, kgR, cR, PR, ihR):
    """:func:`hllc` between two wet sides, written with selects only (no early return) so that a loop over faces
    can vectorise: :func:`hllc_select` less its dry sides, a quarter to a half cheaper over a contiguous row on
    the 2-core development machine (``python -m studies.throughput``, ``docs/kernels.md``).  Arguments as
    :func:`hllc_select`, less ``h_dry``.  Where a side is dry the result is meaningless and must not be used."""
    SL, SR = _wave_speeds(hL, unL, kgL, cL, ihL, hR, unR, kgR, cR, ihR)
    SM = _contact_speed(hL, unL, PL, hR, unR, PR, SL, SR)
    return _upwind_flux(hL, unL, utL, lamL, PL, hR, unR, utR, lamR, PR, SL, SR, SM, False, False, 0.0, 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def hllc_select(hL, unL, utL, lamL, kgL, cL, PL, ihL, hR, unR, utR, lamR, kgR, cR, PR, ihR, h_dry):
    """:func:`hllc` written with selects only (no early return), so that a loop over faces can vectorise.

    Besides the arguments of :func:`hllc` it takes what each cell can compute once for all of its faces: the
    gravity-wave speed ``c = sqrt(kg h)``, the pressure ``P = kg h^2 / 2`` (both 0 for a dry cell) and ``ih = 1/h``
    (any finite number for a dry cell).  Only the star state of the side that is used is formed, so a face costs
    three divisions and two square roots.  Same results as :func:`hllc` up to rounding (``q_K`` is evaluated as
    ``sqrt((h_* + h_K) h_* / 2) / h_K``); the dry-dry face gives zeros.  Denominators that vanish in branches
    that are not selected are replaced by 1 so that no NaN is ever formed.  Between two wet sides it is
    :func:`hllc_wet`, bit for bit.
    """
    wetL = hL > h_dry
    wetR = hR > h_dry
    hL = hL if wetL else 0.0
    unL = unL if wetL else 0.0
    utL = utL if wetL else 0.0
    hR = hR if wetR else 0.0
    unR = unR if wetR else 0.0
    utR = utR if wetR else 0.0
    SL, SR = _wave_speeds(hL, unL, kgL, cL, ihL, hR, unR, kgR, cR, ihR)
    SM = _contact_speed(hL, unL, PL, hR, unR, PR, SL, SR)
    # next to a dry side the front moves with the wet side's Riemann invariant, and the fan between it and the
    # wet side's other wave gets the HLL flux of those two speeds (see hllc); its material is the wet side's
    dryR = wetL and not wetR
    dryL = wetR and not wetL
    SL = unL - cL if dryR else (unR - 2.0 * cR if dryL else SL)
    SR = unL + 2.0 * cL if dryR else (unR + cR if dryL else SR)
    fh_d = (SR * hL if dryR else SL * hR) * (1.0 / 3.0)
    fn_d = fh_d * (unL + 0.5 * cL if dryR else unR - 0.5 * cR)
    dry = dryL or dryR
    fh, fn, ft, fl, smax = _upwind_flux(hL, unL, utL, lamL, PL, hR, unR, utR, lamR, PR, SL, SR, SM, dry, dryR, fh_d,
                                        fn_d)
    wet = wetL or wetR
    return (fh if wet else 0.0, fn if wet else 0.0, ft if wet else 0.0, fl if wet else 0.0, smax if wet else 0.0)
