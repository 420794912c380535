r"""Grid sweeps: one loop per concern, each calling the pointwise kernels of :mod:`solver.riemann`.

These passes run the second-order scheme, and the first-order one in the tests, where they are the independent
reference that :mod:`solver.row_sweep` (the first-order step of ``simulate``) must equal.

One time step of the fractional-step scheme (Denlinger & Iverson 2001, sec. 2.3) is

1. :func:`cell_coefficients` - velocities, the lateral stress coefficient k_ap of every wet cell from the sign
   of div v (active where the flow extends, passive where it compresses, 1 at rest), ``kg = kappa g_z``, and the
   packed primitives ``P`` the other passes read;
2. :func:`x_fluxes`, :func:`y_fluxes` - HLLC fluxes on every face of the active box: a vector pass computes
   every interior face with the select-form :func:`solver.riemann.hllc_select` on contiguous scratch blocks,
   then a scalar pass (:func:`_face_scalar`) redoes walls, edges and faces between cells at rest, with the static Coulomb
   hold of :func:`solver.riemann.face_is_held` and reflective / outflow-only edges; each returns per row the
   largest ``|S| L / A`` that sets the time step.  Which faces are held is decided once per step, from the
   state at its start (``held``), and reused by the second Runge-Kutta stage, so an intermediate stage cannot
   unlock a deposit that the step began with at rest.  A held face acts as a wall on either side: it carries
   no mass, and each cell feels its own hydrostatic pressure (the bed takes up the difference);
3. :func:`update` - the conservative update ``U -= dt/A sum(L F)`` followed by the source step
   ``dU/dt = S``: gravity along the bed, then the resistances (transverse shear, basal Coulomb friction with the
   centripetal load, pore-fluid viscosity) applied as one impulse that brings the speed towards zero and never
   past it: ``|v|+ = max(0, |v|* - dt F_res / h)``.

Every loop covers only the active box ``[j0, j1) x [i0, i1)`` that holds all mass plus a margin: dry terrain
costs nothing.  Loops are written as ``range(m)`` plus an offset (numba keeps a wrap-around test on signed
starts, which blocks vectorisation) and kernels use ``error_model="numpy"``.
"""

import math

import numpy as np
from numba import njit, prange

from .riemann import face_is_held, hllc, hllc_select
from .state import (CXX, CYY, DIST, FH, FJ, FL, FN, FS, FT, FX, GX, GY, GZ, H, HL, HU, HV, INVA, LEN, PH, PINVA,
                    PBAND, PKG, PLAM, PSTRESS, PU, PV, PWALL)

MODE_SWITCHING, MODE_ACTIVE, MODE_PASSIVE, MODE_ISOTROPIC = 0, 1, 2, 3
DIV_TOL = 1e-3

# columns of the per-row statistics returned by update()
ST_HMIN, ST_MOVING, ST_CHANGED, ST_KE, ST_ILO, ST_IHI, ST_CLIPPED = range(7)
NSTAT = 7

_JIT = dict(cache=True, error_model="numpy")
NF = 7


@njit(inline="always", **_JIT)
def _minmod(a, b):
    if a * b <= 0.0:
        return 0.0
    return a if abs(a) < abs(b) else b


@njit(parallel=True, **_JIT)
def cell_coefficients(q, aux, wall, lam, k_act, k_pass, mode, h_dry, j0, j1, i0, i1, kap, kg, vel, P,
                      fx, fy, strain_k, dt_prev):
    """k_ap, ``kg = ((1 - lambda) k_ap + lambda) g_z`` and the velocity ``vel = (u, v)`` of every cell of the box
    (zero below the dry threshold), and the packed primitives ``P`` for the vector pass of the sweeps.

    The divergence uses only wet, non-wall neighbours (a dry neighbour has no velocity, and counting it would
    make every spreading front look compressive); its sign alone matters.  A velocity difference across the
    cell below ``DIV_TOL (|u| + |v| + sqrt(g_z h))`` counts as none (k = 1).  Without that dead band, round-off
    and the exponentially small tails of first-order waves flip k between its active and passive values (a
    factor of 4-7 in the pressure), and each flip launches a real pressure wave: a uniform layer ahead of a
    rarefaction was seen to break into oscillations far outside the physical domain of dependence.

    With a mobilisation strain ``strain_k > 0`` (an option beyond the paper), k does not jump to its target but
    relaxes towards it as the material deforms: ``k <- k_t + (k - k_t) exp(-|div v| dt / strain_k)``, with
    ``dt = dt_prev`` the last step (0 in a second Runge-Kutta stage, which keeps the step's k).  Passive resistance
    in a granular mass is mobilised over a finite strain, not instantly; this also removes the chatter of the
    instantaneous switch.  A cell at rest still has k = 1.
    """
    ny, nx = q.shape[1], q.shape[2]
    # velocities first (one division per cell), so that the divergence below divides nothing
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            h = q[H, j, i]
            wet = h > h_dry
            u = q[HU, j, i] / h if wet else 0.0
            v = q[HV, j, i] / h if wet else 0.0
            vel[0, j, i] = u
            vel[1, j, i] = v
            P[j, PH, i] = h
            P[j, PU, i] = u
            P[j, PV, i] = v
            P[j, PINVA, i] = aux[INVA, j, i]
            P[j, PWALL, i] = 1.0 if wall[j, i] != 0 else 0.0
            P[j, PSTRESS, i] = (1.0 - lam[j, i]) * aux[GZ, j, i] * h
            P[j, PBAND, i] = DIV_TOL * (abs(u) + abs(v) + math.sqrt(aux[GZ, j, i] * h))
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            h = q[H, j, i]
            u = vel[0, j, i]
            v = vel[1, j, i]
            k = 1.0
            if mode == MODE_ACTIVE:
                k = k_act
            elif mode == MODE_PASSIVE:
                k = k_pass
            elif mode == MODE_SWITCHING and h > h_dry and (u != 0.0 or v != 0.0):
                ue = u
                uw = u
                vn = v
                vs = v
                if i + 1 < nx and wall[j, i + 1] == 0 and q[H, j, i + 1] > h_dry:
                    ue = vel[0, j, i + 1]
                if i >= 1 and wall[j, i - 1] == 0 and q[H, j, i - 1] > h_dry:
                    uw = vel[0, j, i - 1]
                if j + 1 < ny and wall[j + 1, i] == 0 and q[H, j + 1, i] > h_dry:
                    vn = vel[1, j + 1, i]
                if j >= 1 and wall[j - 1, i] == 0 and q[H, j - 1, i] > h_dry:
                    vs = vel[1, j - 1, i]
                div = (ue - uw) + (vn - vs)
                tol = P[j, PBAND, i]
                k = k_act if div > tol else (k_pass if div < -tol else 1.0)
                if strain_k > 0.0:
                    rate = abs((ue - uw) / (fx[DIST, j, i] + fx[DIST, j, i + 1])
                               + (vn - vs) / (fy[DIST, j, i] + fy[DIST, j + 1, i]))
                    k = k + (kap[j, i] - k) * math.exp(-rate * dt_prev / strain_k)
            kap[j, i] = k
            lm = lam[j, i]
            kgc = ((1.0 - lm) * k + lm) * aux[GZ, j, i]
            kg[j, i] = kgc
            P[j, PLAM, i] = lm
            P[j, PKG, i] = kgc


@njit(**_JIT)
def _fast_faces(XL, XR, n_un, n_ut, length, h_dry, Y):
    """Vector pass over m faces: HLLC (select form) from packed primitives of the left cells ``XL[:, k]`` and
    right cells ``XR[:, k]`` into ``Y[:, k]``, with ``|S| L/A`` in ``Y[FS, k]`` for ordinary faces (both sides
    fluid, not both at rest; 0 otherwise).  ``n_un, n_ut`` pick the normal and tangential velocity rows.

    All arguments are C-contiguous blocks and the loop holds no reduction: with fewer base pointers than
    LLVM's budget of runtime alias checks, this is the layout that vectorises (4 faces per AVX2 instruction).
    """
    for k in range(Y.shape[1]):
        uL = XL[n_un, k]
        vL = XL[n_ut, k]
        uR = XR[n_un, k]
        vR = XR[n_ut, k]
        hL = XL[PH, k]
        hR = XR[PH, k]
        kgL = XL[PKG, k]
        kgR = XR[PKG, k]
        hwL = hL if hL > h_dry else 0.0
        hwR = hR if hR > h_dry else 0.0
        fh, fn, ft, fl, s = hllc_select(hL, uL, vL, XL[PLAM, k], kgL, math.sqrt(kgL * hwL), 0.5 * kgL * hwL * hwL,
                                        1.0 / (hL if hL > h_dry else 1.0),
                                        hR, uR, vR, XR[PLAM, k], kgR, math.sqrt(kgR * hwR), 0.5 * kgR * hwR * hwR,
                                        1.0 / (hR if hR > h_dry else 1.0), h_dry)
        Y[FH, k] = fh
        Y[FN, k] = fn
        Y[FT, k] = ft
        Y[FL, k] = fl
        Y[FJ, k] = 0.0
        ordinary = (XL[PWALL, k] + XR[PWALL, k] == 0.0) and not (uL == 0.0 and vL == 0.0 and uR == 0.0
                                                                  and vR == 0.0)
        Y[FS, k] = s * length[k] * max(XL[PINVA, k], XR[PINVA, k]) if ordinary else 0.0
        Y[FX, k] = 0.0 if ordinary else 1.0


@njit(inline="always", **_JIT)
def _fast_row(P, jL, jR, lo, kr, m, n_un, n_ut, length, h_dry, Fout, f0):
    """Copy the primitives of m left cells (row jL from column lo) and right cells (row jR from column lo+kr)
    into contiguous scratch blocks, run :func:`_fast_faces`, and copy the fluxes into ``Fout[:, f0:f0+m]``."""
    XL = np.empty((P.shape[1], m))
    XR = np.empty((P.shape[1], m))
    Y = np.empty((NF, m))
    Lb = np.empty(m)
    for r in range(P.shape[1]):
        XL[r, :] = P[jL, r, lo:lo + m]
        XR[r, :] = P[jR, r, lo + kr:lo + kr + m]
    Lb[:] = length
    _fast_faces(XL, XR, n_un, n_ut, Lb, h_dry, Y)
    for r in range(NF):
        Fout[r, f0:f0 + m] = Y[r, :]
    return _row_max(Y[FS])


@njit(fastmath=True, **_JIT)
def _row_max(a):
    """max of a row of finite, non-negative numbers (fastmath lets the reduction vectorise)."""
    m = 0.0
    for k in range(a.shape[0]):
        m = max(m, a[k])
    return m


@njit(inline="always", **_JIT)
def _face_scalar(inL, hL, unL, utL, lamL, kgL, gnL, muL, hLL, uLL, vLL,
                 inR, hR, unR, utR, lamR, kgR, gnR, muR, hRR, uRR, vRR,
                 dist, open_lo, open_hi, second, reuse_held, was_held, h_dry):
    """Flux through one face, pointwise, in the face's normal (n) / tangential (t) frame.

    Each side is a fluid cell (``inL``, ``inR``) or a wall / the domain edge.  Between two fluid cells: the static
    Coulomb hold (decided from the state at the start of the step unless ``reuse_held``), else HLLC on the cell
    states (first order) or on minmod-limited MUSCL face states (second order; ``hLL``.. and ``hRR``.. are the
    outer neighbours, equal to the cells themselves next to a wall or edge).  Next to a wall: the mirror state;
    at an open edge where the flow leaves: a copy of the cell (outflow only, nothing ever comes in).
    ``mu`` holds ``(1 - lambda) tan(phi_bed) g_z`` and ``gn`` the gravity along the face normal.
    Returns ``(F_h, F_n, F_t, F_lambda, F_jump, s_max, held)``.
    """
    if inL and inR:
        if reuse_held:
            hold = was_held
        else:
            hold = (unL == 0.0 and utL == 0.0 and unR == 0.0 and utR == 0.0 and (hL > 0.0 or hR > 0.0)
                    and face_is_held(hL, kgL, gnL, muL, hR, kgR, gnR, muR, dist))
        if hold:
            PL = 0.5 * kgL * hL * hL
            PR = 0.5 * kgR * hR * hR
            return 0.0, PL, 0.0, 0.0, PR - PL, math.sqrt(max(kgL * hL, kgR * hR)), True
        if second:
            dh = hR - hL
            du = unR - unL
            dv = utR - utL
            fh, fn, ft, fl, s = hllc(hL + 0.5 * _minmod(hL - hLL, dh), unL + 0.5 * _minmod(unL - uLL, du),
                                     utL + 0.5 * _minmod(utL - vLL, dv), lamL, kgL,
                                     hR - 0.5 * _minmod(dh, hRR - hR), unR - 0.5 * _minmod(du, uRR - unR),
                                     utR - 0.5 * _minmod(dv, vRR - utR), lamR, kgR, h_dry)
            return fh, fn, ft, fl, 0.0, s, False
        fh, fn, ft, fl, s = hllc(hL, unL, utL, lamL, kgL, hR, unR, utR, lamR, kgR, h_dry)
        return fh, fn, ft, fl, 0.0, s, False
    if inL:
        ug = unL if open_hi and unL > 0.0 else -unL
        fh, fn, ft, fl, s = hllc(hL, unL, utL, lamL, kgL, hL, ug, utL, lamL, kgL, h_dry)
        return fh, fn, ft, fl, 0.0, s, False
    ug = unR if open_lo and unR < 0.0 else -unR
    fh, fn, ft, fl, s = hllc(hR, ug, utR, lamR, kgR, hR, unR, utR, lamR, kgR, h_dry)
    return fh, fn, ft, fl, 0.0, s, False


@njit(parallel=True, **_JIT)
def x_fluxes(q, vel, P, kg, lam, aux, fx, wall, tanphi, h_dry, open_lo, open_hi, second, reuse_held, j0, j1, i0, i1,
             held, F, rowmax):
    """Fluxes through x faces f = i0 .. i1 of rows j0 .. j1-1 (face f lies between cells f-1 and f)."""
    nx = q.shape[2]
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        smax = 0.0
        lo = max(i0, 1)
        hi = min(i1, nx - 1)
        fast = not second and hi >= lo
        if fast:
            smax = _fast_row(P, j, j, lo - 1, 1, hi + 1 - lo, PU, PV, fx[LEN, j, lo:hi + 1], h_dry, F[j], lo)
        for ff in range(i1 + 1 - i0):
            f = np.int64(i0 + ff)
            if fast and f >= lo and f <= hi and F[j, FX, f] == 0.0:
                continue    # an ordinary interior face: done by the vector pass
            iL = f - 1
            iR = f
            inL = iL >= 0 and wall[j, iL] == 0
            inR = iR < nx and wall[j, iR] == 0
            if not inL and not inR:
                for k in range(NF):
                    F[j, k, f] = 0.0
                continue
            hL = unL = utL = lamL = kgL = gnL = muL = 0.0
            hR = unR = utR = lamR = kgR = gnR = muR = 0.0
            w = 0.0
            if inL:
                hL, unL, utL = q[H, j, iL], vel[0, j, iL], vel[1, j, iL]
                lamL, kgL, gnL = lam[j, iL], kg[j, iL], aux[GX, j, iL]
                muL = (1.0 - lamL) * tanphi * aux[GZ, j, iL]
                w = aux[INVA, j, iL]
            if inR:
                hR, unR, utR = q[H, j, iR], vel[0, j, iR], vel[1, j, iR]
                lamR, kgR, gnR = lam[j, iR], kg[j, iR], aux[GX, j, iR]
                muR = (1.0 - lamR) * tanphi * aux[GZ, j, iR]
                w = max(w, aux[INVA, j, iR])
            w *= fx[LEN, j, f]
            hLL, uLL, vLL, hRR, uRR, vRR = hL, unL, utL, hR, unR, utR
            if second and iL >= 1 and wall[j, iL - 1] == 0:
                hLL, uLL, vLL = q[H, j, iL - 1], vel[0, j, iL - 1], vel[1, j, iL - 1]
            if second and iR + 1 < nx and wall[j, iR + 1] == 0:
                hRR, uRR, vRR = q[H, j, iR + 1], vel[0, j, iR + 1], vel[1, j, iR + 1]
            fh, fn, ft, fl, fj, s, hold = _face_scalar(
                inL, hL, unL, utL, lamL, kgL, gnL, muL, hLL, uLL, vLL,
                inR, hR, unR, utR, lamR, kgR, gnR, muR, hRR, uRR, vRR,
                fx[DIST, j, f], f == 0 and open_lo, f == nx and open_hi, second, reuse_held, held[j, f] != 0,
                h_dry)
            held[j, f] = hold
            F[j, FH, f] = fh
            F[j, FN, f] = fn
            F[j, FT, f] = ft
            F[j, FL, f] = fl
            F[j, FJ, f] = fj
            smax = max(smax, s * w)
        rowmax[j] = smax


@njit(parallel=True, **_JIT)
def y_fluxes(q, vel, P, kg, lam, aux, fy, wall, tanphi, h_dry, open_lo, open_hi, second, reuse_held, j0, j1, i0, i1,
             held, G, rowmax):
    """Fluxes through y faces f = j0 .. j1 of columns i0 .. i1-1 (face f lies between rows f-1 and f).

    The normal component is v (``HV``) and the tangential one u (``HU``); otherwise as :func:`x_fluxes`.
    """
    ny = q.shape[1]
    for ff in prange(j1 + 1 - j0):
        f = np.int64(j0 + ff)
        jL = f - 1
        jR = f
        smax = 0.0
        fast = not second and jL >= 0 and jR < ny and i1 > i0
        if fast:
            smax = _fast_row(P, jL, jR, i0, 0, i1 - i0, PV, PU, fy[LEN, f, i0:i1], h_dry, G[f], i0)
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            if fast and G[f, FX, i] == 0.0:
                continue
            inL = jL >= 0 and wall[jL, i] == 0
            inR = jR < ny and wall[jR, i] == 0
            if not inL and not inR:
                for k in range(NF):
                    G[f, k, i] = 0.0
                continue
            hL = unL = utL = lamL = kgL = gnL = muL = 0.0
            hR = unR = utR = lamR = kgR = gnR = muR = 0.0
            w = 0.0
            if inL:
                hL, utL, unL = q[H, jL, i], vel[0, jL, i], vel[1, jL, i]
                lamL, kgL, gnL = lam[jL, i], kg[jL, i], aux[GY, jL, i]
                muL = (1.0 - lamL) * tanphi * aux[GZ, jL, i]
                w = aux[INVA, jL, i]
            if inR:
                hR, utR, unR = q[H, jR, i], vel[0, jR, i], vel[1, jR, i]
                lamR, kgR, gnR = lam[jR, i], kg[jR, i], aux[GY, jR, i]
                muR = (1.0 - lamR) * tanphi * aux[GZ, jR, i]
                w = max(w, aux[INVA, jR, i])
            w *= fy[LEN, f, i]
            hLL, uLL, vLL, hRR, uRR, vRR = hL, unL, utL, hR, unR, utR
            if second and jL >= 1 and wall[jL - 1, i] == 0:
                hLL, vLL, uLL = q[H, jL - 1, i], vel[0, jL - 1, i], vel[1, jL - 1, i]
            if second and jR + 1 < ny and wall[jR + 1, i] == 0:
                hRR, vRR, uRR = q[H, jR + 1, i], vel[0, jR + 1, i], vel[1, jR + 1, i]
            fh, fn, ft, fl, fj, s, hold = _face_scalar(
                inL, hL, unL, utL, lamL, kgL, gnL, muL, hLL, uLL, vLL,
                inR, hR, unR, utR, lamR, kgR, gnR, muR, hRR, uRR, vRR,
                fy[DIST, f, i], f == 0 and open_lo, f == ny and open_hi, second, reuse_held, held[f, i] != 0,
                h_dry)
            held[f, i] = hold
            G[f, FH, i] = fh
            G[f, FN, i] = fn
            G[f, FT, i] = ft
            G[f, FL, i] = fl
            G[f, FJ, i] = fj
            smax = max(smax, s * w)
        rowmax[f] = smax


@njit(inline="always", **_JIT)
def _resist(m, dt_force):
    """Impulse that reduces |m| by dt_force and never past zero."""
    return 0.0 if abs(m) <= dt_force else (m - dt_force if m > 0.0 else m + dt_force)


@njit(parallel=True, **_JIT)
def update(q0, qs, qn, a, dt, F, G, aux, fx, fy, wall, lam, kap, kg, P, tanphi, sin_phi_int, visc, h_dry, h_tol,
           sources, do_y, curvature, transverse, tracer, j0, j1, i0, i1, stats):
    r"""``qn = a q0 + (1-a) (qs - dt/A sum L F(qs))``, then (if ``sources``) the source step on qn.

    With ``a = 0, qs = q0`` this is the first-order step; ``a = 1/2, qs = q0 + dt L(q0)`` closes Heun's
    second-order Runge-Kutta step.  Resistances use gradients of the stage state ``qs`` (velocities in ``vel``):

    * transverse shear (x equation) ``h k_ap |d/dy[(1-lambda) g_z h]| sin(phi_int)`` wherever
      ``du/dy != 0`` (beyond the same dead band as the k switch), opposing u (the paper's ``-sgn(du/dy)`` factor makes it resist the shear of a flow that
      is faster where it is deeper; we apply its magnitude as a resistance so it can stop but never drive);
    * basal Coulomb ``(1-lambda) (g_z + a_n) h tan(phi_bed)`` along the velocity, with the centripetal load
      ``a_n = max(0, C_xx u^2 + C_yy v^2)``;
    * pore-fluid viscosity ``2 v_f mu |v| / (rho h)``.

    Writes per-row statistics into ``stats`` (see the ``ST_*`` columns).  Depths within ``h_tol`` below zero
    (round-off of a cell that drains exactly) are set to zero and their volume recorded.
    """
    ny, nx = q0.shape[1], q0.shape[2]
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        hmin = np.inf
        moving = 0.0
        changed = 0.0
        ke = 0.0
        ilo = nx
        ihi = -1
        clipped = 0.0
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            if wall[j, i] != 0:
                continue
            inva = aux[INVA, j, i]
            Lw = fx[LEN, j, i]
            Le = fx[LEN, j, i + 1]
            hs = qs[H, j, i]
            Ps = 0.5 * kg[j, i] * hs * hs
            dh = Le * F[j, FH, i + 1] - Lw * F[j, FH, i]
            dmu = Le * F[j, FN, i + 1] - Lw * (F[j, FN, i] + F[j, FJ, i]) - Ps * (Le - Lw)
            dmv = Le * F[j, FT, i + 1] - Lw * F[j, FT, i]
            dl = 0.0
            if tracer:
                dl = Le * F[j, FL, i + 1] - Lw * F[j, FL, i]
            if do_y:
                Ls = fy[LEN, j, i]
                Ln = fy[LEN, j + 1, i]
                dh += Ln * G[j + 1, FH, i] - Ls * G[j, FH, i]
                dmv += Ln * G[j + 1, FN, i] - Ls * (G[j, FN, i] + G[j, FJ, i]) - Ps * (Ln - Ls)
                dmu += Ln * G[j + 1, FT, i] - Ls * G[j, FT, i]
                if tracer:
                    dl += Ln * G[j + 1, FL, i] - Ls * G[j, FL, i]
            c = dt * inva
            b = 1.0 - a
            h = a * q0[H, j, i] + b * (hs - c * dh)
            mu_ = a * q0[HU, j, i] + b * (qs[HU, j, i] - c * dmu)
            mv_ = a * q0[HV, j, i] + b * (qs[HV, j, i] - c * dmv)
            hl = 0.0
            if tracer:
                hl = a * q0[HL, j, i] + b * (qs[HL, j, i] - c * dl)
            if h < 0.0 and h > -h_tol:
                clipped -= h / inva
                h = 0.0
                hl = 0.0
            hmin = min(hmin, h)
            if h <= h_dry:
                mu_ = 0.0
                mv_ = 0.0
            elif sources:
                mu_ += dt * aux[GX, j, i] * h
                mv_ += dt * aux[GY, j, i] * h
                lm = lam[j, i]
                if transverse:
                    # transverse shear on bed-normal planes, from central (or, at walls and edges, one-sided)
                    # differences of the stage state; the per-cell ingredients come packed in P
                    sfac = dt * sin_phi_int * kap[j, i] * h
                    pc = P[j, PSTRESS, i]
                    uc = P[j, PU, i]
                    vc = P[j, PV, i]
                    band = P[j, PBAND, i]
                    if do_y:
                        pn = pc
                        ps = pc
                        un = uc
                        us = uc
                        if j + 1 < ny and wall[j + 1, i] == 0:
                            pn = P[j + 1, PSTRESS, i]
                            un = P[j + 1, PU, i]
                        if j >= 1 and wall[j - 1, i] == 0:
                            ps = P[j - 1, PSTRESS, i]
                            us = P[j - 1, PU, i]
                        grad = abs(pn - ps) / (fy[DIST, j, i] + fy[DIST, j + 1, i])
                        mu_ = _resist(mu_, sfac * grad if abs(un - us) > band else 0.0)
                    pe = pc
                    pw = pc
                    ve = vc
                    vw = vc
                    if i + 1 < nx and wall[j, i + 1] == 0:
                        pe = P[j, PSTRESS, i + 1]
                        ve = P[j, PV, i + 1]
                    if i >= 1 and wall[j, i - 1] == 0:
                        pw = P[j, PSTRESS, i - 1]
                        vw = P[j, PV, i - 1]
                    grad = abs(pe - pw) / (fx[DIST, j, i] + fx[DIST, j, i + 1])
                    mv_ = _resist(mv_, sfac * grad if abs(ve - vw) > band else 0.0)
                m = math.sqrt(mu_ * mu_ + mv_ * mv_)
                if m > 0.0:
                    load = aux[GZ, j, i]
                    if curvature:
                        u = mu_ / h
                        v = mv_ / h
                        load += max(0.0, aux[CXX, j, i] * u * u + aux[CYY, j, i] * v * v)
                    res = (1.0 - lm) * load * h * tanphi
                    if visc > 0.0:
                        res += visc * m / (h * h)
                    mnew = m - dt * res
                    if mnew <= 0.0:
                        mu_ = 0.0
                        mv_ = 0.0
                    else:
                        r = mnew / m
                        mu_ *= r
                        mv_ *= r
            qn[H, j, i] = h
            qn[HU, j, i] = mu_
            qn[HV, j, i] = mv_
            if tracer:
                qn[HL, j, i] = hl
            if mu_ != 0.0 or mv_ != 0.0:
                moving = 1.0
                ke += 0.5 * (mu_ * mu_ + mv_ * mv_) / h / inva
            if h != q0[H, j, i]:
                changed = 1.0
            if h > 0.0:
                ilo = min(ilo, i)
                ihi = max(ihi, i)
        stats[j, ST_HMIN] = hmin
        stats[j, ST_MOVING] = moving
        stats[j, ST_CHANGED] = changed
        stats[j, ST_KE] = ke
        stats[j, ST_ILO] = ilo
        stats[j, ST_IHI] = ihi
        stats[j, ST_CLIPPED] = clipped


@njit(parallel=True, **_JIT)
def copy_box(src, dst, j0, j1, i0, i1, nfield):
    """``dst[:nfield]`` = ``src[:nfield]`` over the box."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        for k in range(nfield):
            for ii in range(i1 - i0):
                dst[k, j, i0 + ii] = src[k, j, i0 + ii]


@njit(parallel=True, **_JIT)
def track(q, h_dry, t, arrival_depth, j0, j1, i0, i1, max_h, max_speed, arrival):
    """Running maxima of depth and speed, and first arrival time of depth above ``arrival_depth``."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            h = q[H, j, i]
            if h > max_h[j, i]:
                max_h[j, i] = h
            if h > h_dry:
                s = math.sqrt(q[HU, j, i] ** 2 + q[HV, j, i] ** 2) / h
                if s > max_speed[j, i]:
                    max_speed[j, i] = s
            if h > arrival_depth and math.isnan(arrival[j, i]):
                arrival[j, i] = t
