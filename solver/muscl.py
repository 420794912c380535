r"""The second-order step: MUSCL-minmod face states and Heun's two-stage Runge-Kutta, as passes over the box.

One stage of the fractional-step scheme (Denlinger & Iverson 2001, sec. 2.3) is

1. :func:`cell_coefficients` - velocities, the lateral stress coefficient k_ap of every wet cell
   (:func:`solver.sources.lateral_stress_k`), ``kg = kappa g_z``, and the packed primitives ``P`` that the
   transverse-shear source reads;
2. :func:`x_fluxes`, :func:`y_fluxes` - on every face of the active box, :func:`solver.faces.face_flux` with
   minmod-limited face states: the static Coulomb hold, HLLC, reflective walls and outflow-only edges; each
   returns per row the largest ``|S| L / A`` that sets the time step.  Which faces are held is decided once per
   step, from the state at its start (``held``), and reused by the second stage, so an intermediate stage cannot
   unlock a deposit that the step began with at rest;
3. :func:`update` - the conservative update ``U -= dt/A sum(L F)`` followed, in the last stage, by the sources of
   :mod:`solver.sources` (gravity along the bed, then transverse shear, basal Coulomb friction with the
   centripetal load and pore-fluid viscosity as one impulse that stops the flow and never reverses it).

Heun's step is ``q* = q + dt L(q)`` (no sources), ``q_new = q/2 + (q* + dt L(q*))/2`` followed by the sources.
The first-order step is :mod:`solver.row_sweep`; both equal their NumPy twins in :mod:`solver.reference`.

The same passes make the dimensionally split MUSCL-Hancock step (:class:`solver.steppers.SecondOrder` with
``split``): the fluxes of one direction at a time (``x_fluxes`` or ``y_fluxes`` with ``half_dt > 0``: MC-limited
states advanced half a step, :func:`solver.faces.face_flux`) and an update with that direction's fluxes alone
(``flux_x``/``flux_y``), the sources after the last sweep.  It has no NumPy twin.

Every loop covers only the active box ``[j0, j1) x [i0, i1)`` that holds all mass plus a margin: dry terrain
costs nothing.  Loops are written as ``range(m)`` plus an offset (numba keeps a wrap-around test on signed
starts, which blocks vectorisation) and kernels use ``error_model="numpy"``.
"""

import math

import numpy as np
from numba import njit, prange

from .faces import face_flux
from .sources import (basal_coulomb, centripetal_load, dead_band, effective_normal_stress, flux_difference,
                      gravity_along_bed, lateral_stress_k, mobilised_k, normal_momentum_difference,
                      no_penetration, pore_fluid_drag, signal_speed, speed_limit, stopping_impulse, transverse_shear,
                      turbulent_drag, wave_coefficient)
from .state import (CXX, CXY, CYY, DIST, FC, FH, FL, FN, FT, GX, GY, GZ, H, HL, HU, HV, INVA, LEN, MODE_ACTIVE,
                    MODE_PASSIVE, MODE_SWITCHING, NFLUX, PBAND, PSIG, PSTRESS, PU, PV, ST_CHANGED, ST_CLIPPED, ST_HMIN,
                    ST_IHI, ST_ILO, ST_KE, ST_MOVING, ST_MOVING_VOL)

_JIT = dict(cache=True, error_model="numpy")


@njit(parallel=True, **_JIT)
def cell_coefficients(q, aux, wall, lam, k_act, k_pass, mode, h_dry, j0, j1, i0, i1, kap, kg, vel, P,
                      fx, fy, strain_k, dt_prev):
    """k_ap, ``kg = ((1 - lambda) k_ap + lambda) g_z`` and the velocity ``vel = (u, v)`` of every cell of the box
    (zero below the dry threshold), and the packed primitives ``P`` (u, v, effective stress, dead band) that the
    transverse shear of :func:`update` reads.

    The divergence uses only wet, non-wall neighbours (a dry neighbour has no velocity, and counting it would
    make every spreading front look compressive); its sign alone matters, outside the dead band of
    :func:`solver.sources.dead_band`.  With a mobilisation strain ``strain_k > 0`` k relaxes towards its target
    (:func:`solver.sources.mobilised_k`) over ``dt = dt_prev``, the last step (0 in a second Runge-Kutta stage,
    which keeps the step's k).  A cell at rest has k = 1.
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
            P[j, PU, i] = u
            P[j, PV, i] = v
            P[j, PSTRESS, i] = effective_normal_stress(lam[j, i], aux[GZ, j, i], h)
            P[j, PBAND, i] = dead_band(u, v, aux[GZ, j, i], h)
            P[j, PSIG, i] = signal_speed(u, v, aux[GZ, j, i], h if wet else 0.0, max(1.0, k_pass))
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
            elif mode == MODE_SWITCHING and h > h_dry and (u != 0.0 or v != 0.0 or strain_k > 0.0):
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
                k = lateral_stress_k((ue - uw) + (vn - vs), P[j, PBAND, i], k_act, k_pass)
                if strain_k > 0.0:
                    rate = abs((ue - uw) / (fx[DIST, j, i] + fx[DIST, j, i + 1])
                               + (vn - vs) / (fy[DIST, j, i] + fy[DIST, j + 1, i]))
                    k = mobilised_k(k, kap[j, i], rate, dt_prev, strain_k)
            kap[j, i] = k
            kg[j, i] = wave_coefficient(k, lam[j, i], aux[GZ, j, i])


@njit(inline="always", **_JIT)
def _face(q, vel, kg, lam, aux, tanphi, h_dry, n, g, inL, jL, iL, inR, jR, iR, outL, jLL, iLL, outR, jRR, iRR,
          length, dist, open_lo, open_hi, reuse_held, was_held, half_dt):
    """The flux through the face between cells (jL, iL) and (jR, iR), by :func:`solver.faces.face_flux` with MUSCL
    face states; ``n`` is the index of the normal velocity in ``vel`` (0: x faces, 1: y faces), ``g`` that of the
    gravity along the normal in ``aux``; ``inL``/``inR``: the cells are fluid; ``outL``/``outR``: their outer
    neighbours (jLL, iLL) / (jRR, iRR) are fluid (else the cells stand in for them).  ``half_dt``: 0 for MUSCL
    face states, > 0 for MUSCL-Hancock states advanced by half_dt, < 0 for first-order states (the cells').
    Returns ``(F_h, F_n, F_t, F_lambda, closed, |S| L/A, held)``."""
    hL = unL = utL = lamL = kgL = gnL = fricL = 0.0
    hR = unR = utR = lamR = kgR = gnR = fricR = 0.0
    w = 0.0
    if inL:
        hL, unL, utL = q[H, jL, iL], vel[n, jL, iL], vel[1 - n, jL, iL]
        lamL, kgL, gnL = lam[jL, iL], kg[jL, iL], aux[g, jL, iL]
        fricL = (1.0 - lamL) * tanphi * aux[GZ, jL, iL]
        w = aux[INVA, jL, iL]
    if inR:
        hR, unR, utR = q[H, jR, iR], vel[n, jR, iR], vel[1 - n, jR, iR]
        lamR, kgR, gnR = lam[jR, iR], kg[jR, iR], aux[g, jR, iR]
        fricR = (1.0 - lamR) * tanphi * aux[GZ, jR, iR]
        w = max(w, aux[INVA, jR, iR])
    w *= length
    hLL, uLL, vLL, hRR, uRR, vRR = hL, unL, utL, hR, unR, utR
    if outL:
        hLL, uLL, vLL = q[H, jLL, iLL], vel[n, jLL, iLL], vel[1 - n, jLL, iLL]
    if outR:
        hRR, uRR, vRR = q[H, jRR, iRR], vel[n, jRR, iRR], vel[1 - n, jRR, iRR]
    fh, fn, ft, fl, fc, s, hold = face_flux(
        inL, hL, unL, utL, lamL, kgL, gnL, fricL, hLL, uLL, vLL,
        inR, hR, unR, utR, lamR, kgR, gnR, fricR, hRR, uRR, vRR,
        dist, open_lo, open_hi, half_dt >= 0.0, reuse_held, was_held, h_dry,
        half_dt / dist if half_dt > 0.0 else 0.0)
    return fh, fn, ft, fl, fc, s * w, hold


@njit(inline="always", **_JIT)
def _put(Y, k, fh, fn, ft, fl, fc):
    """The flux components of face k into one row of faces ``Y[component, face]``."""
    Y[FH, k] = fh
    Y[FN, k] = fn
    Y[FT, k] = ft
    Y[FL, k] = fl
    Y[FC, k] = fc


@njit(parallel=True, **_JIT)
def x_fluxes(q, vel, kg, lam, aux, fx, wall, tanphi, h_dry, open_lo, open_hi, reuse_held, j0, j1, i0, i1,
             held, F, rowmax, half_dt=0.0):
    """Fluxes through x faces f = i0 .. i1 of rows j0 .. j1-1 (face f lies between cells f-1 and f); ``half_dt``
    as :func:`_face` (0: MUSCL)."""
    nx = q.shape[2]
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        smax = 0.0
        for ff in range(i1 + 1 - i0):
            f = np.int64(i0 + ff)
            iL = f - 1
            iR = f
            inL = iL >= 0 and wall[j, iL] == 0
            inR = iR < nx and wall[j, iR] == 0
            if not inL and not inR:
                for c in range(NFLUX):
                    F[j, c, f] = 0.0
                continue
            fh, fn, ft, fl, fc, sw, hold = _face(
                q, vel, kg, lam, aux, tanphi, h_dry, 0, GX, inL, j, iL, inR, j, iR,
                iL >= 1 and wall[j, iL - 1] == 0, j, iL - 1, iR + 1 < nx and wall[j, iR + 1] == 0, j, iR + 1,
                fx[LEN, j, f], fx[DIST, j, f], f == 0 and open_lo, f == nx and open_hi, reuse_held,
                np.int64(held[j, f]), half_dt)
            held[j, f] = hold
            _put(F[j], f, fh, fn, ft, fl, fc)
            smax = max(smax, sw)
        rowmax[j] = smax


@njit(parallel=True, **_JIT)
def y_fluxes(q, vel, kg, lam, aux, fy, wall, tanphi, h_dry, open_lo, open_hi, reuse_held, j0, j1, i0, i1,
             held, G, rowmax, half_dt=0.0):
    """Fluxes through y faces f = j0 .. j1 of columns i0 .. i1-1 (face f lies between rows f-1 and f).

    The normal component is v (``HV``) and the tangential one u (``HU``); otherwise as :func:`x_fluxes`.
    """
    ny = q.shape[1]
    for ff in prange(j1 + 1 - j0):
        f = np.int64(j0 + ff)
        jL = f - 1
        jR = f
        smax = 0.0
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            inL = jL >= 0 and wall[jL, i] == 0
            inR = jR < ny and wall[jR, i] == 0
            if not inL and not inR:
                for c in range(NFLUX):
                    G[f, c, i] = 0.0
                continue
            fh, fn, ft, fl, fc, sw, hold = _face(
                q, vel, kg, lam, aux, tanphi, h_dry, 1, GY, inL, jL, i, inR, jR, i,
                jL >= 1 and wall[jL - 1, i] == 0, jL - 1, i, jR + 1 < ny and wall[jR + 1, i] == 0, jR + 1, i,
                fy[LEN, f, i], fy[DIST, f, i], f == 0 and open_lo, f == ny and open_hi, reuse_held,
                np.int64(held[f, i]), half_dt)
            held[f, i] = hold
            _put(G[f], i, fh, fn, ft, fl, fc)
            smax = max(smax, sw)
        rowmax[f] = smax


@njit(parallel=True, **_JIT)
def update(q0, qs, qn, q_start, a, dt, F, G, aux, fx, fy, wall, lam, kap, kg, P, tanphi, sin_phi_int, visc, turb,
           h_dry, h_tol, h_film, sources, do_y, curvature, transverse, tracer, c_fac, j0, j1, i0, i1, stats,
           flux_x=True, flux_y=True):
    r"""``qn = a q0 + (1-a) (qs - dt/A sum L F(qs))``, then (if ``sources``) the source step on qn.
    ``q_start`` is the state the whole step began from (``q0`` but in the second sweep of a split step): the
    statistics count a depth as changed against it, and the closing stage's speed limit takes its signal speed.

    ``flux_x``/``flux_y``: which faces' fluxes enter the balance (both, or one for a sweep of the dimensionally
    split step, :class:`solver.steppers.SecondOrder`); ``do_y`` says the grid is 2-D, for the sources and the
    speed limit, whichever fluxes enter.

    ``a = 0, qs = q0`` without sources is Heun's first stage; ``a = 1/2, qs = q0 + dt L(q0)`` with sources
    closes the step.  Each stage ends with the speed limit of :func:`solver.sources.speed_limit`: the dry-front
    speeds |v| + 2c of the stage state's cell and neighbours (``P[PSIG]``, ``c_fac = max(1, k_pass)``) and, in
    the closing stage, the cell's own at the start of the step, plus ``|g_bed| dt``.  The sources are those of :mod:`solver.sources`; transverse shear takes the gradients of the
    stage state ``qs`` (packed in ``P`` by :func:`cell_coefficients`).

    Writes per-row statistics into ``stats`` (the ``ST_*`` columns of :mod:`solver.state`).  Depths within
    ``h_tol`` below zero (round-off of a cell that drains exactly) are set to zero and their volume recorded.
    """
    ny, nx = q0.shape[1], q0.shape[2]
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        hmin = np.inf
        moving = 0.0
        changed = 0.0
        ke = 0.0
        moving_vol = 0.0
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
            dh = 0.0
            dmx = 0.0
            dmy = 0.0
            dl = 0.0
            if flux_x:
                dh = flux_difference(Le, F[j, FH, i + 1], Lw, F[j, FH, i])
                dmx = normal_momentum_difference(Le, F[j, FN, i + 1], Lw, F[j, FN, i], Ps)
                dmy = flux_difference(Le, F[j, FT, i + 1], Lw, F[j, FT, i])
                if tracer:
                    dl = flux_difference(Le, F[j, FL, i + 1], Lw, F[j, FL, i])
            if do_y and flux_y:
                Ls = fy[LEN, j, i]
                Ln = fy[LEN, j + 1, i]
                dh += flux_difference(Ln, G[j + 1, FH, i], Ls, G[j, FH, i])
                dmy += normal_momentum_difference(Ln, G[j + 1, FN, i], Ls, G[j, FN, i], Ps)
                dmx += flux_difference(Ln, G[j + 1, FT, i], Ls, G[j, FT, i])
                if tracer:
                    dl += flux_difference(Ln, G[j + 1, FL, i], Ls, G[j, FL, i])
            c = dt * inva
            b = 1.0 - a
            h = a * q0[H, j, i] + b * (hs - c * dh)
            mx = a * q0[HU, j, i] + b * (qs[HU, j, i] - c * dmx)
            my = a * q0[HV, j, i] + b * (qs[HV, j, i] - c * dmy)
            hl = 0.0
            if tracer:
                hl = a * q0[HL, j, i] + b * (qs[HL, j, i] - c * dl)
            if h < 0.0 and h > -h_tol:
                clipped -= h / inva
                h = 0.0
                hl = 0.0
            hmin = min(hmin, h)
            if h <= h_dry:
                mx = 0.0
                my = 0.0
            elif sources:
                mx = gravity_along_bed(mx, aux[GX, j, i], h, dt)
                my = gravity_along_bed(my, aux[GY, j, i], h, dt)
                lm = lam[j, i]
                if transverse:
                    # central differences of the stage state (one-sided next to walls and edges)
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
                        mx = transverse_shear(mx, dt, sin_phi_int, kap[j, i], h,
                                              abs(pn - ps) / (fy[DIST, j, i] + fy[DIST, j + 1, i]), un - us, band)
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
                    my = transverse_shear(my, dt, sin_phi_int, kap[j, i], h,
                                          abs(pe - pw) / (fx[DIST, j, i] + fx[DIST, j, i + 1]), ve - vw, band)
                # the reaction of walls and held faces first: friction resists only what they leave
                mx, my = no_penetration(mx, my, F[j, FC, i], F[j, FC, i + 1], G[j, FC, i] if do_y else 0.0,
                                        G[j + 1, FC, i] if do_y else 0.0)
                m = math.sqrt(mx * mx + my * my)
                load = aux[GZ, j, i]
                if curvature:
                    load = centripetal_load(load, aux[CXX, j, i], aux[CYY, j, i], aux[CXY, j, i], mx / h, my / h)
                res = basal_coulomb(lm, load, h, tanphi)
                mx, my = stopping_impulse(mx, my, m, dt, res, pore_fluid_drag(visc, h) if visc > 0.0 else 0.0,
                                          turbulent_drag(turb, h) if turb > 0.0 else 0.0)
            if h > h_dry:
                sig = P[j, PSIG, i]
                if i + 1 < nx:
                    sig = max(sig, P[j, PSIG, i + 1])
                if i >= 1:
                    sig = max(sig, P[j, PSIG, i - 1])
                if do_y:
                    if j + 1 < ny:
                        sig = max(sig, P[j + 1, PSIG, i])
                    if j >= 1:
                        sig = max(sig, P[j - 1, PSIG, i])
                if a > 0.0:
                    h0 = q_start[H, j, i]
                    w0 = h0 > h_dry
                    sig = max(sig, signal_speed(q_start[HU, j, i] / h0 if w0 else 0.0,
                                                q_start[HV, j, i] / h0 if w0 else 0.0,
                                                aux[GZ, j, i], h0 if w0 else 0.0, c_fac))
                mx, my = speed_limit(mx, my, h, sig + dt * math.sqrt(aux[GX, j, i] ** 2 + aux[GY, j, i] ** 2))
            qn[H, j, i] = h
            qn[HU, j, i] = mx
            qn[HV, j, i] = my
            if tracer:
                qn[HL, j, i] = hl
            thick = h > h_film
            if mx != 0.0 or my != 0.0:
                moving_vol += h / inva
                if thick:
                    moving = 1.0
                    ke += 0.5 * (mx * mx + my * my) / h / inva
            if h != q_start[H, j, i] and (thick or q_start[H, j, i] > h_film):
                changed = 1.0
            if h > 0.0:
                ilo = min(ilo, i)
                ihi = max(ihi, i)
        stats[j, ST_HMIN] = hmin
        stats[j, ST_MOVING] = moving
        stats[j, ST_CHANGED] = changed
        stats[j, ST_KE] = ke
        stats[j, ST_MOVING_VOL] = moving_vol
        stats[j, ST_ILO] = ilo
        stats[j, ST_IHI] = ihi
        stats[j, ST_CLIPPED] = clipped
