r"""The second-order step: MUSCL-minmod face states and Heun's two-stage Runge-Kutta, as passes over the box.

One stage of the fractional-step scheme (Denlinger & Iverson 2001, sec. 2.3) is

1. :func:`cell_coefficients` - velocities, the lateral stress coefficient k_ap of every wet cell
   (:func:`solver.sources.lateral_stress_k`), ``kg = kappa g_z``, and the packed primitives ``P`` that the
   transverse-shear source reads;
2. :func:`x_fluxes`, :func:`y_fluxes` - on every face of the active box, the flux of
   :func:`solver.faces.face_flux` with minmod-limited face states: the static Coulomb hold, HLLC, reflective walls
   and outflow-only edges; each returns per row the largest ``|S| L / A`` that sets the time step.  A row of faces
   runs in two passes, as the first-order row sweep does: a vector pass in select form (:func:`_vector_faces_row`,
   reading one array, the packed cells ``P``, into which :func:`_cell_states_row` first writes every cell's face
   states, each cell reconstructed once for both its faces) over the faces with two grid cells on either side, and
   ``face_flux`` itself over what that pass leaves (walls, edges, and faces held with one side moving, whose flux
   :func:`solver.faces.fluid_face_flux` takes from the packed cells and their stored states).  Which faces are
   held is decided once per step, from the state at its start (``held``), and reused by the second stage, so an
   intermediate stage cannot unlock a deposit that the step began with at rest;
3. :func:`update` - the conservative update ``U -= dt/A sum(L F)`` followed, in the last stage, by the sources of
   :mod:`solver.sources` (gravity along the bed, then transverse shear, basal Coulomb friction with the
   centripetal load and pore-fluid viscosity as one impulse that stops the flow and never reverses it).

Heun's step is ``q* = q + dt L(q)`` (no sources), ``q_new = q/2 + (q* + dt L(q*))/2`` followed by the sources.
The first-order step is :mod:`solver.row_sweep`; both equal their NumPy twins in :mod:`solver.reference`.

The same passes make the dimensionally split MUSCL-Hancock step (:class:`solver.steppers.SecondOrder` with
``split``): the fluxes of one direction at a time (``x_fluxes`` or ``y_fluxes`` with ``half_dt > 0``: MC-limited
states advanced half a step, :func:`solver.faces.face_flux`) and an update with that direction's fluxes alone
(``flux_x``/``flux_y``), the sources after the last sweep; k and the holds of both directions are decided once,
at the step's start (:func:`x_holds`, :func:`y_holds` decide those of the second sweep without its fluxes).  It
has no NumPy twin; ``tests/test_twin.py`` holds its vector face pass to ``face_flux`` face by face.

Every loop covers only the active box ``[j0, j1) x [i0, i1)`` that holds all mass plus a margin: dry terrain
costs nothing.  Loops are written as ``range(m)`` plus an offset (numba keeps a wrap-around test on signed
starts, which blocks vectorisation) and kernels use ``error_model="numpy"``.
"""

import math

import numpy as np
from numba import njit, prange

from .faces import (cell_face_states, face_flux, face_hold, fluid_face_flux, held_speed, is_contact, mean_pressure,
                    rest_hold_of, select_hold)
from .riemann import face_balance, hllc_select
from .sources import (basal_coulomb, centripetal_load, dead_band, effective_normal_stress, flux_difference,
                      gravity_along_bed, lateral_stress_k, mobilised_k, normal_momentum_difference,
                      no_penetration, pore_fluid_drag, signal_speed, speed_limit, stopping_impulse, transverse_shear,
                      turbulent_drag, wave_coefficient)
from .state import (CXX, CXY, CYY, DIST, FC, FH, FL, FN, FS, FT, FX, GX, GY, GZ, H, HELD_BOTH, HL, HU, HV, INVA, LEN,
                    MODE_ACTIVE, MODE_PASSIVE, MODE_SWITCHING, NFLUX, NOT_HELD, PAREA, PBAND, PGBED, PGX, PGY, PGZ,
                    PH, PHI_H, PHI_N, PHI_T, PIDX, PIDY, PINVA, PKG, PLAM, PLO_H, PLO_N, PLO_T, PSIG, PSTRESS, PU,
                    PV, PWALL, PWX, PWY, ST_CHANGED, ST_CLIPPED, ST_HMIN, ST_IHI, ST_ILO, ST_KE, ST_MOVING,
                    ST_MOVING_VOL)

_u = np.uint64      # an unsigned index: numba then tests no negative index, which blocks vectorisation
_UNDECIDED = 255     # a hold that needs the face's flux (_rest_holds_row), decided by _vector_holds_row

_JIT = dict(cache=True, error_model="numpy")


@njit(parallel=True, **_JIT)
def cell_coefficients(q, aux, lam, k_act, k_pass, mode, h_dry, j0, j1, i0, i1, kap, kg, vel, P, strain_k, dt_prev,
                      keep_k=False):
    """k_ap, ``kg = ((1 - lambda) k_ap + lambda) g_z`` and the velocity ``vel = (u, v)`` of every cell of the box
    (zero below the dry threshold), and the packed cells ``P`` (:mod:`solver.state`: velocities, effective stress,
    dead band, signal speed, depth, lambda, kg) that the faces and the update read; the velocities and packed
    cells, not k, also of the two cells beyond the box on every side, which the faces at its edges read.  The
    static rows of ``P`` (walls, areas, gravity, inverse distances) are the stepper's, written once.

    The divergence uses only wet, non-wall neighbours (a dry neighbour has no velocity, and counting it would
    make every spreading front look compressive); its sign alone matters, outside the dead band of
    :func:`solver.sources.dead_band`.  With a mobilisation strain ``strain_k > 0`` k relaxes towards its target
    (:func:`solver.sources.mobilised_k`) over ``dt = dt_prev``, the last step (0 in a second Runge-Kutta stage,
    which keeps the step's k).  A cell at rest has k = 1.  ``keep_k``: velocities and ``P`` only, k and kg kept
    as they are (a split step's second sweep keeps those of the step's start).
    """
    ny, nx = q.shape[1], q.shape[2]
    # velocities first (one division per cell), so that the divergence below divides nothing; over the box and two
    # cells beyond it, which the faces at its edges read (those are dry, and must read as dry)
    ja, jb, ia, ib = max(j0 - 2, 0), min(j1 + 2, ny), max(i0 - 2, 0), min(i1 + 2, nx)
    c_fac = max(1.0, k_pass)
    for jj in prange(jb - ja):
        j = np.int64(ja + jj)
        # row views and unsigned columns, so that the loop vectorises (gravity from the static copy in P)
        Pj = P[j]
        hj, mxj, myj, lamj = q[H, j], q[HU, j], q[HV, j], lam[j]
        uj, vj = vel[0, j], vel[1, j]
        for ii in range(ib - ia):
            i = _u(ia + ii)
            h = hj[i]
            wet = h > h_dry
            u = mxj[i] / h if wet else 0.0
            v = myj[i] / h if wet else 0.0
            gz = Pj[PGZ, i]
            lm = lamj[i]
            uj[i] = u
            vj[i] = v
            Pj[PU, i] = u
            Pj[PV, i] = v
            Pj[PSTRESS, i] = effective_normal_stress(lm, gz, h)
            Pj[PBAND, i] = dead_band(u, v, gz, h)
            Pj[PSIG, i] = signal_speed(u, v, gz, h if wet else 0.0, c_fac)
            Pj[PH, i] = h
            Pj[PLAM, i] = lm
    if keep_k:
        return
    kfix = k_act if mode == MODE_ACTIVE else (k_pass if mode == MODE_PASSIVE else 1.0)
    switching = mode == MODE_SWITCHING
    if not switching:
        # a fixed mode gives every cell its k, a strain to relax over or not: no neighbour is read
        for jj in prange(j1 - j0):
            j = np.int64(j0 + jj)
            Pj = P[j]
            for ii in range(i1 - i0):
                i = _u(i0 + ii)
                kap[j, i] = kfix
                kg[j, i] = wave_coefficient(kfix, Pj[PLAM, i], Pj[PGZ, i])
                Pj[PKG, i] = kg[j, i]
        return
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        Pj = P[j]
        PS = P[j - 1] if j >= 1 else Pj     # a row beyond the grid: the cell stands in for its neighbour
        PN = P[j + 1] if j + 1 < ny else Pj
        for start, count, dw, de in _row_parts(i0, i1, nx):
            _k_row(Pj, PS, PN, kap[j], kg[j], h_dry, k_act, k_pass, kfix, strain_k, dt_prev, start, count, dw, de)


@njit(inline="always", **_JIT)
def _wet_or(x, wall, h, own, h_dry):
    """A neighbour's component ``x`` if it is fluid and wet (its ``wall`` flag and depth ``h``), else ``own``."""
    return x if (wall == 0.0) & (h > h_dry) else own


@njit(**_JIT)
def _k_row(Pj, PS, PN, kapj, kgj, h_dry, k_act, k_pass, kfix, strain_k, dt_prev, i0, m, dw, de):
    """Switching k_ap, ``kg`` and ``P[PKG]`` of cells ``i0 .. i0+m-1`` of the packed row ``Pj`` (the rows ``PS``
    and ``PN`` below and above it, the row itself beyond the grid), in select form: the sign of the divergence
    of the wet, fluid neighbours' velocities (:func:`solver.sources.lateral_stress_k`), relaxed by
    :func:`solver.sources.mobilised_k` where ``strain_k > 0``; ``kfix`` in a dry cell and in one at rest without
    mobilisation.  The cells across x are ``i - dw`` and ``i + de`` (0 at the grid's first and last column: the
    cell itself, which stands in for a missing neighbour as a dry or wall one does).  Every load is made before
    the selects (:func:`_cell_states_row`)."""
    for ii in range(m):
        i = _u(i0 + ii)
        iw = i - _u(dw)
        ie = i + _u(de)
        h, u, v, band = Pj[PH, i], Pj[PU, i], Pj[PV, i], Pj[PBAND, i]
        ue = _wet_or(Pj[PU, ie], Pj[PWALL, ie], Pj[PH, ie], u, h_dry)
        uw = _wet_or(Pj[PU, iw], Pj[PWALL, iw], Pj[PH, iw], u, h_dry)
        vn = _wet_or(PN[PV, i], PN[PWALL, i], PN[PH, i], v, h_dry)
        vs = _wet_or(PS[PV, i], PS[PWALL, i], PS[PH, i], v, h_dry)
        idx, idy, k_prev = Pj[PIDX, i], Pj[PIDY, i], kapj[i]
        k = lateral_stress_k((ue - uw) + (vn - vs), band, k_act, k_pass)
        if strain_k > 0.0:
            k = mobilised_k(k, k_prev, abs((ue - uw) * idx + (vn - vs) * idy), dt_prev, strain_k)
        k = k if (h > h_dry) & ((u != 0.0) | (v != 0.0) | (strain_k > 0.0)) else kfix
        kapj[i] = k
        kgj[i] = wave_coefficient(k, Pj[PLAM, i], Pj[PGZ, i])
        Pj[PKG, i] = kgj[i]


@njit(inline="always", **_JIT)
def _cell(q, vel, kg, lam, aux, tanphi, n, g, j, i):
    """What a face reads of the fluid cell (j, i): ``(h, u_n, u_t, lambda, kg, g_n, (1 - lambda) tan(phi_bed)
    g_z)``, ``n`` the index of the normal velocity in ``vel`` and ``g`` that of the gravity along the normal in
    ``aux``."""
    lm = lam[j, i]
    return (q[H, j, i], vel[n, j, i], vel[1 - n, j, i], lm, kg[j, i], aux[g, j, i],
            (1.0 - lm) * tanphi * aux[GZ, j, i])


@njit(inline="always", **_JIT)
def _face_hold(q, vel, kg, lam, aux, tanphi, h_dry, n, g, inL, jL, iL, inR, jR, iR, dist):
    """The hold of the face between cells (jL, iL) and (jR, iR) as :func:`solver.faces.face_hold` decides it;
    arguments as :func:`_face`."""
    if not (inL and inR):
        return NOT_HELD
    hL, unL, utL, lamL, kgL, gnL, fricL = _cell(q, vel, kg, lam, aux, tanphi, n, g, jL, iL)
    hR, unR, utR, lamR, kgR, gnR, fricR = _cell(q, vel, kg, lam, aux, tanphi, n, g, jR, iR)
    return face_hold(hL, unL, utL, lamL, kgL, gnL, fricL, hR, unR, utR, lamR, kgR, gnR, fricR, dist, h_dry)


@njit(inline="always", **_JIT)
def _face(q, vel, kg, lam, aux, tanphi, h_dry, n, g, inL, jL, iL, inR, jR, iR, outL, jLL, iLL, outR, jRR, iRR,
          length, dist, open_lo, open_hi, reuse_held, was_held, half_dt, P, width):
    """The flux through the face between cells (jL, iL) and (jR, iR), by :func:`solver.faces.face_flux` with MUSCL
    face states; ``n`` is the index of the normal velocity in ``vel`` (0: x faces, 1: y faces), ``g`` that of the
    gravity along the normal in ``aux``; ``inL``/``inR``: the cells are fluid; ``outL``/``outR``: their outer
    neighbours (jLL, iLL) / (jRR, iRR) are fluid (else the cells stand in for them).  ``half_dt``: 0 for MUSCL
    face states, > 0 for MUSCL-Hancock states advanced by half_dt, < 0 for first-order states (the cells'); a
    cell's width along the normal is the row ``width`` of the packed cells ``P`` (``PWX``, ``PWY``).
    Returns ``(F_h, F_n, F_t, F_lambda, closed, |S| L/A, held)``."""
    hL = unL = utL = lamL = kgL = gnL = fricL = 0.0
    hR = unR = utR = lamR = kgR = gnR = fricR = 0.0
    w = 0.0
    nuL = nuR = 0.0
    if inL:
        hL, unL, utL, lamL, kgL, gnL, fricL = _cell(q, vel, kg, lam, aux, tanphi, n, g, jL, iL)
        w = aux[INVA, jL, iL]
        nuL = half_dt / P[jL, width, iL] if half_dt > 0.0 else 0.0
    if inR:
        hR, unR, utR, lamR, kgR, gnR, fricR = _cell(q, vel, kg, lam, aux, tanphi, n, g, jR, iR)
        w = max(w, aux[INVA, jR, iR])
        nuR = half_dt / P[jR, width, iR] if half_dt > 0.0 else 0.0
    w *= length
    hLL, uLL, vLL, hRR, uRR, vRR = hL, unL, utL, hR, unR, utR
    if outL:
        hLL, uLL, vLL = q[H, jLL, iLL], vel[n, jLL, iLL], vel[1 - n, jLL, iLL]
    if outR:
        hRR, uRR, vRR = q[H, jRR, iRR], vel[n, jRR, iRR], vel[1 - n, jRR, iRR]
    fh, fn, ft, fl, fc, s, hold = face_flux(
        inL, hL, unL, utL, lamL, kgL, gnL, fricL, hLL, uLL, vLL,
        inR, hR, unR, utR, lamR, kgR, gnR, fricR, hRR, uRR, vRR,
        dist, open_lo, open_hi, half_dt >= 0.0, reuse_held, was_held, h_dry, (nuL, nuR))
    return fh, fn, ft, fl, fc, s * w, hold


@njit(inline="always", **_JIT)
def _fluid_face(PL, PR, iL, iR, un, ut, gn, length, dist, tanphi, h_dry, reuse_held, was_held):
    """:func:`_face` between two fluid cells in the vector pass's range (cell ``iL`` of the packed row ``PL``, cell
    ``iR`` of ``PR``, as :func:`_vector_faces_row`), from the packed cells and the MUSCL states that
    :func:`_cell_states_row` stored, which are :func:`_face`'s own: the same flux without reading the grid's
    arrays again or reconstructing the two cells (a face held with one side moving, which the vector pass
    leaves)."""
    hL, unL, utL, lamL, kgL = PL[PH, iL], PL[un, iL], PL[ut, iL], PL[PLAM, iL], PL[PKG, iL]
    hR, unR, utR, lamR, kgR = PR[PH, iR], PR[un, iR], PR[ut, iR], PR[PLAM, iR], PR[PKG, iR]
    fh, fn, ft, fl, fc, s, hold = fluid_face_flux(
        hL, unL, utL, lamL, kgL, PL[gn, iL], (1.0 - lamL) * tanphi * PL[PGZ, iL],
        hR, unR, utR, lamR, kgR, PR[gn, iR], (1.0 - lamR) * tanphi * PR[PGZ, iR],
        PL[PHI_H, iL], PL[PHI_N, iL], PL[PHI_T, iL], PR[PLO_H, iR], PR[PLO_N, iR], PR[PLO_T, iR],
        dist, reuse_held, was_held, h_dry)
    w = max(PL[PINVA, iL], PR[PINVA, iR]) * length
    return fh, fn, ft, fl, fc, s * w, hold


@njit(inline="always", **_JIT)
def _put(Y, k, fh, fn, ft, fl, fc):
    """The flux components of face k into one row of faces ``Y[component, face]``."""
    Y[FH, k] = fh
    Y[FN, k] = fn
    Y[FT, k] = ft
    Y[FL, k] = fl
    Y[FC, k] = fc


@njit(**_JIT)
def _cell_states_row(PW, Pc, PE, dw, de, un, ut, width, half_dt, c0, m):
    """The MUSCL states of cells ``c0 .. c0+m-1`` of the packed row ``Pc`` at their low and high faces along one
    direction (:func:`solver.faces.cell_face_states`) into ``PLO_*``, ``PHI_*``: each cell is reconstructed once
    for both of its faces.  ``un``/``ut`` are the rows of the normal and tangential velocity, ``width`` that of
    the cell's width along the normal, ``half_dt`` as :func:`x_fluxes`; cell ``i``'s neighbours are cell
    ``i - dw`` of ``PW`` and ``i + de`` of ``PE`` (x faces: the row itself, 1 and 1; y faces: the rows beside it,
    0 and 0), a wall replaced by the cell itself.  Every load is made whichever state the selects then pick: a
    load under a condition kept the loop scalar (``tests/test_compiled.py``)."""
    for cc in range(m):
        i = _u(c0 + cc)
        iw = i - _u(dw)
        ie = i + _u(de)
        h, u, v, kg, dx = Pc[PH, i], Pc[un, i], Pc[ut, i], Pc[PKG, i], Pc[width, i]
        inW = PW[PWALL, iw] == 0.0
        inE = PE[PWALL, ie] == 0.0
        hW, uW, vW = PW[PH, iw], PW[un, iw], PW[ut, iw]
        hE, uE, vE = PE[PH, ie], PE[un, ie], PE[ut, ie]
        nu = half_dt / dx if half_dt > 0.0 else 0.0
        lo_h, lo_n, lo_t, hi_h, hi_n, hi_t = cell_face_states(
            hW if inW else h, uW if inW else u, vW if inW else v, h, u, v,
            hE if inE else h, uE if inE else u, vE if inE else v, kg, nu)
        Pc[PLO_H, i] = lo_h
        Pc[PLO_N, i] = lo_n
        Pc[PLO_T, i] = lo_t
        Pc[PHI_H, i] = hi_h
        Pc[PHI_N, i] = hi_n
        Pc[PHI_T, i] = hi_t


@njit(inline="always", **_JIT)
def _hllc_of(hL, unL, utL, lamL, kgL, hR, unR, utR, lamR, kgR, h_dry):
    """:func:`solver.riemann.hllc_select` between two states, each side's ``c``, ``P`` and ``1/h`` formed from its
    depth (0 and 1 where the side is dry).  Scalars only: a helper inlined by numba that takes the rows keeps the
    loop that calls it scalar (``docs/kernels.md``)."""
    hwL = hL if hL > h_dry else 0.0
    hwR = hR if hR > h_dry else 0.0
    return hllc_select(
        hL, unL, utL, lamL, kgL, math.sqrt(kgL * hwL), 0.5 * kgL * hwL * hwL, 1.0 / (hwL if hwL > 0.0 else 1.0),
        hR, unR, utR, lamR, kgR, math.sqrt(kgR * hwR), 0.5 * kgR * hwR * hwR, 1.0 / (hwR if hwR > 0.0 else 1.0),
        h_dry)


@njit(inline="always", **_JIT)
def _rest_balance(hL, unL, utL, kgL, lamL, gnL, gzL, hR, unR, utR, kgR, lamR, gnR, gzR, tanphi, dist):
    """``(rest_L, rest_R, drive, resist)`` of a face: whether each cell is at rest, and the column balance of
    :func:`solver.riemann.face_balance` with each side's basal friction ``(1 - lambda) tan(phi) g_z``."""
    restL = (unL == 0.0) & (utL == 0.0)
    restR = (unR == 0.0) & (utR == 0.0)
    drive, resist = face_balance(hL, kgL, gnL, (1.0 - lamL) * tanphi * gzL,
                                 hR, kgR, gnR, (1.0 - lamR) * tanphi * gzR, dist)
    return restL, restR, drive, resist


@njit(**_JIT)
def _vector_faces_row(PL, PR, dl, Y, Hr, Lr, Dr, un, ut, gn, tanphi, h_dry, decide, f0, m):
    """The fluxes through faces ``f0 .. f0+m-1`` of a row of faces, in select form, the vector pass of
    :func:`x_fluxes` and :func:`y_fluxes`: face ``f`` lies between cell ``f - dl`` of the packed row ``PL`` and
    cell ``f`` of ``PR`` (x faces: one row, ``dl = 1``; y faces: the rows on either side, 0); ``un``/``ut``/``gn``
    are the rows of the normal and tangential velocity and of the gravity along the normal, ``Lr``/``Dr`` the
    faces' lengths and distances.  Per face: the cells' MUSCL states at the face, which
    :func:`_cell_states_row` wrote, :func:`solver.riemann.hllc_select`, and the hold that
    :func:`solver.faces.face_flux` would decide (``decide``) or the one in ``Hr``; a face held between two
    resting cells gets the held flux of :func:`solver.faces.held_flux`.  Into the row of faces ``Y`` go the
    flux and contact, its ``|S| L/A`` (``FS``) and whether the scalar pass must redo it (``FX``: a wall, or a
    face held with one side moving); into ``Hr`` the hold.  The loads are made before any select, as in
    :func:`_cell_states_row`."""
    for ff in range(m):
        iR = _u(f0 + ff)
        iL = iR - _u(dl)
        inL = PL[PWALL, iL] == 0.0
        inR = PR[PWALL, iR] == 0.0
        hL, unL, utL, kgL, lamL = PL[PH, iL], PL[un, iL], PL[ut, iL], PL[PKG, iL], PL[PLAM, iL]
        hR, unR, utR, kgR, lamR = PR[PH, iR], PR[un, iR], PR[ut, iR], PR[PKG, iR], PR[PLAM, iR]
        hLf, uLf, vLf = PL[PHI_H, iL], PL[PHI_N, iL], PL[PHI_T, iL]
        hRf, uRf, vRf = PR[PLO_H, iR], PR[PLO_N, iR], PR[PLO_T, iR]
        gnL, gzL, iaL = PL[gn, iL], PL[PGZ, iL], PL[PINVA, iL]
        gnR, gzR, iaR = PR[gn, iR], PR[PGZ, iR], PR[PINVA, iR]
        length, dist, was_held = Lr[iR], Dr[iR], Hr[iR]
        fh, fn, ft, fl, spd = _hllc_of(hLf, uLf, vLf, lamL, kgL, hRf, uRf, vRf, lamR, kgR, h_dry)
        restL, restR, drive, resist = _rest_balance(hL, unL, utL, kgL, lamL, gnL, gzL,
                                                    hR, unR, utR, kgR, lamR, gnR, gzR, tanphi, dist)
        decided = select_hold(restL, restR, hL, unL, hR, unR, fh, drive, resist, h_dry)
        hold = decided if decide else np.int64(was_held)
        # held between two resting cells: solver.faces.held_flux of the cells' own states (no mass, their mean
        # pressure, a contact where both are wet); a face held with one side moving is left to the scalar pass
        both = hold == HELD_BOTH
        ordinary = inL & inR & ((hold == NOT_HELD) | both)
        Y[FH, iR] = 0.0 if both else fh
        Y[FN, iR] = mean_pressure(hL, kgL, hR, kgR) if both else fn
        Y[FT, iR] = 0.0 if both else ft
        Y[FL, iR] = 0.0 if both else fl
        Y[FC, iR] = 1.0 if both & is_contact(HELD_BOTH, hL, hR, h_dry) else 0.0
        Y[FS, iR] = (held_speed(hL, kgL, hR, kgR) if both else spd) * (length * max(iaL, iaR))
        Y[FX, iR] = 0.0 if ordinary else 1.0
        Hr[iR] = np.uint8(hold)


@njit(parallel=True, **_JIT)
def x_fluxes(q, vel, kg, lam, aux, fx, wall, tanphi, h_dry, open_lo, open_hi, reuse_held, j0, j1, i0, i1,
             held, F, rowmax, half_dt, P):
    """Fluxes through x faces f = i0 .. i1 of rows j0 .. j1-1 (face f lies between cells f-1 and f); ``half_dt``
    as :func:`_face` (0: MUSCL).  Second order (``half_dt >= 0``) runs in two passes a row: a vector pass
    (:func:`_vector_faces_row`, reading the packed rows ``P``) over the faces with two grid cells on either side,
    after a pass that reconstructs each of their cells once (:func:`_cell_states_row`), then a scalar pass over the
    faces it left: :func:`_fluid_face` over those between two fluid cells (held with one side moving), which reads
    the packed rows too, and :func:`_face` over walls and the faces outside the vector pass's range; first order is
    :func:`_face` alone."""
    nx = q.shape[2]
    vector = half_dt >= 0.0
    lo = max(i0, 2)
    m = min(i1, nx - 2) + 1 - lo if vector else 0
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        Pj = P[j]
        Fj = F[j]
        Hj = held[j]
        Lj = fx[LEN, j]
        Dj = fx[DIST, j]
        if m > 0:
            # the cells lo-1 .. lo+m-1 on either side of the vector pass's faces
            _cell_states_row(Pj, Pj, Pj, 1, 1, PU, PV, PWX, half_dt, lo - 1, m + 1)
            _vector_faces_row(Pj, Pj, 1, Fj, Hj, Lj, Dj, PU, PV, PGX, tanphi, h_dry, not reuse_held, lo, m)
        smax = 0.0
        for ff in range(i1 + 1 - i0):
            f = np.int64(i0 + ff)
            in_pass = f >= lo and f < lo + m
            if in_pass and Fj[FX, f] == 0.0:
                smax = max(smax, Fj[FS, f])
                continue
            iL = f - 1
            iR = f
            if in_pass and Pj[PWALL, iL] == 0.0 and Pj[PWALL, iR] == 0.0:
                fh, fn, ft, fl, fc, sw, hold = _fluid_face(Pj, Pj, iL, iR, PU, PV, PGX, Lj[f], Dj[f], tanphi, h_dry,
                                                           reuse_held, np.int64(Hj[f]))
            else:
                inL = iL >= 0 and wall[j, iL] == 0
                inR = iR < nx and wall[j, iR] == 0
                if not inL and not inR:
                    for c in range(NFLUX):
                        Fj[c, f] = 0.0
                    continue
                fh, fn, ft, fl, fc, sw, hold = _face(
                    q, vel, kg, lam, aux, tanphi, h_dry, 0, GX, inL, j, iL, inR, j, iR,
                    iL >= 1 and wall[j, iL - 1] == 0, j, iL - 1, iR + 1 < nx and wall[j, iR + 1] == 0, j, iR + 1,
                    Lj[f], Dj[f], f == 0 and open_lo, f == nx and open_hi, reuse_held, np.int64(Hj[f]), half_dt, P,
                    PWX)
            Hj[f] = hold
            _put(Fj, f, fh, fn, ft, fl, fc)
            smax = max(smax, sw)
        rowmax[j] = smax


@njit(parallel=True, **_JIT)
def y_fluxes(q, vel, kg, lam, aux, fy, wall, tanphi, h_dry, open_lo, open_hi, reuse_held, j0, j1, i0, i1,
             held, G, rowmax, half_dt, P):
    """Fluxes through y faces f = j0 .. j1 of columns i0 .. i1-1 (face f lies between rows f-1 and f).

    The normal component is v (``HV``) and the tangential one u (``HU``); a row of faces with two grid rows on
    either side has the vector pass of :func:`x_fluxes` at second order; otherwise as :func:`x_fluxes`.
    """
    ny = q.shape[1]
    if half_dt >= 0.0:
        # each cell of the rows on either side of the vector pass's faces (those of rows 2 .. ny-2), reconstructed once
        ra = max(j0, 2) - 1
        nr = min(j1, ny - 2) + 1 - ra
        for rr in prange(max(nr, 0)):
            r = np.int64(ra + rr)
            _cell_states_row(P[r - 1], P[r], P[r + 1], 0, 0, PV, PU, PWY, half_dt, i0, i1 - i0)
    for ff in prange(j1 + 1 - j0):
        f = np.int64(j0 + ff)
        jL = f - 1
        jR = f
        Gf = G[f]
        vector = half_dt >= 0.0 and f >= 2 and f <= ny - 2
        PL = P[max(f - 1, 0)]       # the rows on either side (clamped at the grid's edges, where no vector pass runs)
        PR = P[min(f, ny - 1)]
        if vector:
            _vector_faces_row(PL, PR, 0, Gf, held[f], fy[LEN, f], fy[DIST, f], PV, PU, PGY, tanphi, h_dry,
                              not reuse_held, i0, i1 - i0)
        smax = 0.0
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            if vector and Gf[FX, i] == 0.0:
                smax = max(smax, Gf[FS, i])
                continue
            if vector and PL[PWALL, i] == 0.0 and PR[PWALL, i] == 0.0:
                fh, fn, ft, fl, fc, sw, hold = _fluid_face(PL, PR, i, i, PV, PU, PGY, fy[LEN, f, i], fy[DIST, f, i],
                                                           tanphi, h_dry, reuse_held, np.int64(held[f, i]))
            else:
                inL = jL >= 0 and wall[jL, i] == 0
                inR = jR < ny and wall[jR, i] == 0
                if not inL and not inR:
                    for c in range(NFLUX):
                        Gf[c, i] = 0.0
                    continue
                fh, fn, ft, fl, fc, sw, hold = _face(
                    q, vel, kg, lam, aux, tanphi, h_dry, 1, GY, inL, jL, i, inR, jR, i,
                    jL >= 1 and wall[jL - 1, i] == 0, jL - 1, i, jR + 1 < ny and wall[jR + 1, i] == 0, jR + 1, i,
                    fy[LEN, f, i], fy[DIST, f, i], f == 0 and open_lo, f == ny and open_hi, reuse_held,
                    np.int64(held[f, i]), half_dt, P, PWY)
            held[f, i] = hold
            _put(Gf, i, fh, fn, ft, fl, fc)
            smax = max(smax, sw)
        rowmax[f] = smax


@njit(**_JIT)
def _rest_holds_row(PL, PR, dl, Hr, Dr, un, ut, gn, tanphi, f0, m):
    """The holds of faces ``f0 .. f0+m-1`` that need no flux (cells and arguments as :func:`_vector_faces_row`)
    into ``Hr``: between two resting fluid cells :func:`solver.faces.rest_hold_of`, else ``NOT_HELD``, but a
    face between two fluid cells with one side at rest, whose hold needs the flux, is marked ``_UNDECIDED``.
    Returns how many are (:func:`_holds_row`)."""
    n_one = 0
    for ff in range(m):
        iR = _u(f0 + ff)
        iL = iR - _u(dl)
        fluid = (PL[PWALL, iL] == 0.0) & (PR[PWALL, iR] == 0.0)
        hL, uL, vL, kgL, lamL, gnL, gzL = PL[PH, iL], PL[un, iL], PL[ut, iL], PL[PKG, iL], PL[PLAM, iL], PL[gn, iL], \
            PL[PGZ, iL]
        hR, uR, vR, kgR, lamR, gnR, gzR = PR[PH, iR], PR[un, iR], PR[ut, iR], PR[PKG, iR], PR[PLAM, iR], PR[gn, iR], \
            PR[PGZ, iR]
        restL, restR, drive, resist = _rest_balance(hL, uL, vL, kgL, lamL, gnL, gzL,
                                                    hR, uR, vR, kgR, lamR, gnR, gzR, tanphi, Dr[iR])
        both = rest_hold_of(hL, hR, drive, resist)
        one = fluid & (restL != restR)
        Hr[iR] = np.uint8(_UNDECIDED if one else (both if fluid & restL & restR else NOT_HELD))
        n_one += one
    return n_one


@njit(**_JIT)
def _vector_holds_row(PL, PR, dl, Hr, Dr, un, ut, gn, tanphi, h_dry, f0, m):
    """The holds of faces ``f0 .. f0+m-1`` of a row of faces (cells and arguments as :func:`_vector_faces_row`)
    into ``Hr``, as the first-order row sweep decides them (:func:`solver.faces.select_hold`, in select form):
    between two resting cells from the column balance, with one side at rest also from the mass flux of
    :func:`solver.riemann.hllc_select` between the two cells' states, and never next to a wall.  That flux is
    :func:`solver.faces.face_hold`'s up to rounding (it takes :func:`solver.riemann.hllc`), so a face whose
    flux rounds to zero either way may be decided otherwise than there."""
    for ff in range(m):
        iR = _u(f0 + ff)
        iL = iR - _u(dl)
        inL = PL[PWALL, iL] == 0.0
        inR = PR[PWALL, iR] == 0.0
        hL, uL, vL, kgL, lamL, gnL, gzL = PL[PH, iL], PL[un, iL], PL[ut, iL], PL[PKG, iL], PL[PLAM, iL], PL[gn, iL], \
            PL[PGZ, iL]
        hR, uR, vR, kgR, lamR, gnR, gzR = PR[PH, iR], PR[un, iR], PR[ut, iR], PR[PKG, iR], PR[PLAM, iR], PR[gn, iR], \
            PR[PGZ, iR]
        fh = _hllc_of(hL, uL, vL, lamL, kgL, hR, uR, vR, lamR, kgR, h_dry)[0]
        restL, restR, drive, resist = _rest_balance(hL, uL, vL, kgL, lamL, gnL, gzL,
                                                    hR, uR, vR, kgR, lamR, gnR, gzR, tanphi, Dr[iR])
        hold = select_hold(restL, restR, hL, uL, hR, uR, fh, drive, resist, h_dry)
        Hr[iR] = np.uint8(hold if inL & inR else NOT_HELD)


@njit(**_JIT)
def _holds_row(PL, PR, dl, Hr, Dr, un, ut, gn, tanphi, h_dry, f0, m):
    """The holds of faces ``f0 .. f0+m-1`` of a row of faces (arguments as :func:`_vector_holds_row`), all in
    vector passes: :func:`_rest_holds_row`, then :func:`_vector_holds_row` over the row where many faces have
    one side at rest (a flow and its deposit side by side), or face by face over those few (a front)."""
    n_one = _rest_holds_row(PL, PR, dl, Hr, Dr, un, ut, gn, tanphi, f0, m)
    if 8 * n_one > m:
        _vector_holds_row(PL, PR, dl, Hr, Dr, un, ut, gn, tanphi, h_dry, f0, m)
    elif n_one > 0:
        for ff in range(m):
            f = f0 + ff
            if Hr[f] == _UNDECIDED:
                _vector_holds_row(PL, PR, dl, Hr, Dr, un, ut, gn, tanphi, h_dry, f, 1)


@njit(parallel=True, **_JIT)
def x_holds(q, vel, kg, lam, aux, fx, wall, tanphi, h_dry, j0, j1, i0, i1, held, P):
    """The holds of the x faces f = i0 .. i1 of rows j0 .. j1-1 as the first-order step decides them from ``q``
    (its coefficients and packed cells ``P`` in place), without their fluxes: those a split step's second sweep
    keeps.  The vector passes of :func:`_holds_row` decide every face between two grid cells, the scalar
    :func:`_face_hold` the grid's edges."""
    nx = q.shape[2]
    lo = max(i0, 1)
    m = max(min(i1, nx - 1) + 1 - lo, 0)
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        Pj = P[j]
        Hj = held[j]
        Dj = fx[DIST, j]
        _holds_row(Pj, Pj, 1, Hj, Dj, PU, PV, PGX, tanphi, h_dry, lo, m)
        for ff in range(i1 + 1 - i0):
            f = np.int64(i0 + ff)
            if f >= lo and f < lo + m:
                continue
            Hj[f] = _face_hold(q, vel, kg, lam, aux, tanphi, h_dry, 0, GX, f >= 1 and wall[j, f - 1] == 0,
                               j, f - 1, f < nx and wall[j, f] == 0, j, f, Dj[f])


@njit(parallel=True, **_JIT)
def y_holds(q, vel, kg, lam, aux, fy, wall, tanphi, h_dry, j0, j1, i0, i1, held, P):
    """The holds of the y faces f = j0 .. j1 of columns i0 .. i1-1, as :func:`x_holds` (the vector pass over
    the faces of rows 1 .. ny-1)."""
    ny = q.shape[1]
    for ff in prange(j1 + 1 - j0):
        f = np.int64(j0 + ff)
        Hf = held[f]
        Df = fy[DIST, f]
        vector = f >= 1 and f <= ny - 1
        if vector:
            _holds_row(P[f - 1], P[f], 0, Hf, Df, PV, PU, PGY, tanphi, h_dry, i0, i1 - i0)
            continue
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            Hf[i] = _face_hold(q, vel, kg, lam, aux, tanphi, h_dry, 1, GY, f >= 1 and wall[f - 1, i] == 0,
                               f - 1, i, f < ny and wall[f, i] == 0, f, i, Df[i])


@njit(fastmath={"nnan", "nsz", "reassoc"}, **_JIT)
def _row_stats(hn, mxn, myn, h_start, Pj, i0, m, h_film, clip, out):
    """The statistics of one updated row of cells ``i0 .. i0+m-1`` (the ``ST_*`` columns of :mod:`solver.state`,
    into ``out``; walls left out): least depth, any momentum, any depth changed against ``h_start`` and the
    kinetic energy per unit density (of cells thicker than ``h_film``), the moving volume, first and last column
    with mass, and the volume ``clip`` that the update clipped in each cell.  A loop of sums and one of the
    minimum, which fastmath lets vectorise (the order of the sums is not the cells'), and two scans from the ends
    for the columns with mass."""
    hmin = np.inf
    moving = 0.0
    changed = 0.0
    ke = 0.0
    moving_vol = 0.0
    clipped = 0.0
    for n in range(m):
        i = _u(i0 + n)
        fluid = Pj[PWALL, i] == 0.0
        h = hn[i]
        mx = mxn[i]
        my = myn[i]
        mov = fluid & ((mx != 0.0) | (my != 0.0))
        thick = h > h_film
        area = Pj[PAREA, i]
        h0 = h_start[i]
        moving += 1.0 if mov & thick else 0.0
        changed += 1.0 if fluid & (h != h0) & (thick | (h0 > h_film)) else 0.0
        ke += 0.5 * (mx * mx + my * my) / (h if mov else 1.0) * area if mov & thick else 0.0
        moving_vol += h * area if mov else 0.0
        clipped += clip[i]
    # the minimum in a loop of its own: beside the sums it kept LLVM from vectorising the loop
    for n in range(m):
        i = _u(i0 + n)
        hmin = min(hmin, hn[i] if Pj[PWALL, i] == 0.0 else np.inf)
    lo = 0
    while lo < m and not (hn[_u(i0 + lo)] > 0.0 and Pj[PWALL, _u(i0 + lo)] == 0.0):
        lo += 1
    hi = m - 1
    while hi >= lo and not (hn[_u(i0 + hi)] > 0.0 and Pj[PWALL, _u(i0 + hi)] == 0.0):
        hi -= 1
    out[ST_HMIN] = hmin
    out[ST_MOVING] = moving > 0.0
    out[ST_CHANGED] = changed > 0.0
    out[ST_KE] = ke
    out[ST_MOVING_VOL] = moving_vol
    out[ST_ILO] = i0 + lo if lo < m else len(hn)
    out[ST_IHI] = i0 + hi if lo < m else -1
    out[ST_CLIPPED] = clipped


# the rows of an update's scratch: the cell's depth, momenta and tracer after the flux balance, its clipped volume,
# and the dry-front speed of its state at the start of the step
_OH, _OU, _OV, _OL, _OC, _OS = 0, 1, 2, 3, 4, 5


@njit(**_JIT)
def _balance_row(O, Pj, Fj, Gs, Gn, Lx, Lys, Lyn, q0H, q0U, q0V, q0L, qsH, qsU, qsV, qsL, kgj, a, dt, h_tol,
                 sources, flux_x, fy_on, tracer, i0, m):
    """The flux balance ``sum L F`` of each cell of a row over its x faces (``flux_x``: the row of faces ``Fj``,
    lengths ``Lx``) and its y faces (``fy_on``: the rows ``Gs``/``Gn``, lengths ``Lys``/``Lyn``), the normal
    momenta less the cell pressure times the length difference; Heun's blend with ``q0`` if ``a``; the clipping
    of round-off negative depths and, if ``sources``, the impulse of gravity along the bed, into the scratch rows
    ``O``.  The loads are written out here: a helper inlined with the rows as arguments left reference counting
    in the loop, which then did not vectorise."""
    b = 1.0 - a
    for ii in range(m):
        i = _u(i0 + ii)
        e = i + _u(1)
        fluid = Pj[PWALL, i] == 0.0
        hs = qsH[i]
        ps = 0.5 * kgj[i] * hs * hs
        dh = 0.0
        dmx = 0.0
        dmy = 0.0
        dl = 0.0
        if flux_x:
            Lw = Lx[i]
            Le = Lx[e]
            dh = flux_difference(Le, Fj[FH, e], Lw, Fj[FH, i])
            dmx = normal_momentum_difference(Le, Fj[FN, e], Lw, Fj[FN, i], ps)
            dmy = flux_difference(Le, Fj[FT, e], Lw, Fj[FT, i])
            if tracer:
                dl = flux_difference(Le, Fj[FL, e], Lw, Fj[FL, i])
        if fy_on:
            Ls = Lys[i]
            Ln = Lyn[i]
            dh += flux_difference(Ln, Gn[FH, i], Ls, Gs[FH, i])
            dmy += normal_momentum_difference(Ln, Gn[FN, i], Ls, Gs[FN, i], ps)
            dmx += flux_difference(Ln, Gn[FT, i], Ls, Gs[FT, i])
            if tracer:
                dl += flux_difference(Ln, Gn[FL, i], Ls, Gs[FL, i])
        c = dt * Pj[PINVA, i]
        h = hs - c * dh
        mx = qsU[i] - c * dmx
        my = qsV[i] - c * dmy
        hl = qsL[i] - c * dl if tracer else 0.0
        if a != 0.0:        # Heun's closing stage (a split sweep and Heun's first stage skip the loads)
            h = a * q0H[i] + b * h
            mx = a * q0U[i] + b * mx
            my = a * q0V[i] + b * my
            if tracer:
                hl = a * q0L[i] + b * hl
        clip = (h < 0.0) & (h > -h_tol) & fluid     # round-off of a cell that drained exactly
        O[_OC, i] = -h * Pj[PAREA, i] if clip else 0.0
        h = 0.0 if clip else h
        O[_OH, i] = h
        O[_OL, i] = 0.0 if clip else hl
        if sources:     # computed for dry cells too, and discarded in the last loop
            mx = gravity_along_bed(mx, Pj[PGX, i], h, dt)
            my = gravity_along_bed(my, Pj[PGY, i], h, dt)
        O[_OU, i] = mx
        O[_OV, i] = my


@njit(**_JIT)
def _shear_row(O, PS, Pj, PN, kapj, okS, okN, dt, sin_phi_int, do_y, i0, m, dw, de):
    """Transverse shear (:func:`solver.sources.transverse_shear`) on the momenta in ``O`` of cells ``i0 ..
    i0+m-1``, from central differences of the stage state packed in ``P``: x momentum feels the shear of u
    across y (the rows ``PS``, ``PN``; ``okS``/``okN`` false where that row is off the grid), y momentum that of
    v across x (the cells ``i - dw`` and ``i + de``, ``dw``/``de`` 0 at the grid's edges).  A wall or a missing
    neighbour is replaced by the cell itself (one-sided)."""
    for ii in range(m):
        i = _u(i0 + ii)
        iw = i - _u(dw)
        ie = i + _u(de)
        h = O[_OH, i]
        band = Pj[PBAND, i]
        k = kapj[i]
        pc = Pj[PSTRESS, i]
        if do_y:
            uc = Pj[PU, i]
            inS = okS & (PS[PWALL, i] == 0.0)
            inN = okN & (PN[PWALL, i] == 0.0)
            ps = PS[PSTRESS, i] if inS else pc
            pn = PN[PSTRESS, i] if inN else pc
            us = PS[PU, i] if inS else uc
            un = PN[PU, i] if inN else uc
            O[_OU, i] = transverse_shear(O[_OU, i], dt, sin_phi_int, k, h, abs(pn - ps) * Pj[PIDY, i], us, uc, un,
                                         band)
        vc = Pj[PV, i]
        inW = (dw != 0) & (Pj[PWALL, iw] == 0.0)
        inE = (de != 0) & (Pj[PWALL, ie] == 0.0)
        pw = Pj[PSTRESS, iw] if inW else pc
        pe = Pj[PSTRESS, ie] if inE else pc
        vw = Pj[PV, iw] if inW else vc
        ve = Pj[PV, ie] if inE else vc
        O[_OV, i] = transverse_shear(O[_OV, i], dt, sin_phi_int, k, h, abs(pe - pw) * Pj[PIDX, i], vw, vc, ve, band)


@njit(**_JIT)
def _contact_row(O, Fj, Gs, Gn, do_y, i0, m):
    """The reaction of walls and held faces (:func:`solver.sources.no_penetration`) on the momenta in ``O`` of
    cells ``i0 .. i0+m-1``: it comes before friction, which resists only what they leave."""
    for ii in range(m):
        i = _u(i0 + ii)
        # a 1-D grid's y rows are its x rows: valid, and not used
        cs = Gs[FC, i] if do_y else 0.0
        cn = Gn[FC, i] if do_y else 0.0
        O[_OU, i], O[_OV, i] = no_penetration(O[_OU, i], O[_OV, i], Fj[FC, i], Fj[FC, i + _u(1)], cs, cn)


@njit(**_JIT)
def _friction_row(O, Pj, cxx, cyy, cxy, lamj, dt, tanphi, visc, turb, curvature, i0, m):
    """Basal friction with the drags (:func:`solver.sources.stopping_impulse`) on the momenta in ``O`` of cells
    ``i0 .. i0+m-1``.  ``cxx``, ``cyy``, ``cxy``: the row's curvatures (used only if ``curvature``).  Every term is
    computed for every cell and the run's switches select: with the loads under the switches, LLVM's cost model
    kept the loop scalar.  With nothing resisting (no friction angle, no drag) the impulse is the identity, bit
    for bit, and :func:`update` does not run this loop."""
    for ii in range(m):
        i = _u(i0 + ii)
        h = O[_OH, i]
        sx = O[_OU, i]
        sy = O[_OV, i]
        mm = math.sqrt(sx * sx + sy * sy)
        bent = centripetal_load(Pj[PGZ, i], cxx[i], cyy[i], cxy[i], sx / h, sy / h)
        load = bent if curvature else Pj[PGZ, i]
        res = basal_coulomb(lamj[i], load, h, tanphi)
        drag = pore_fluid_drag(visc, h) if visc > 0.0 else 0.0
        quad = turbulent_drag(turb, h) if turb > 0.0 else 0.0
        O[_OU, i], O[_OV, i] = stopping_impulse(sx, sy, mm, dt, res, drag, quad)


@njit(**_JIT)
def _start_speed_row(O, Pj, h0H, h0U, h0V, h_dry, c_fac, i0, m):
    """The dry-front speed (:func:`solver.sources.signal_speed`) of each cell's state at the start of the step,
    into ``O[_OS]``, for the speed limit of Heun's closing stage."""
    for ii in range(m):
        i = _u(i0 + ii)
        hh = h0H[i]
        w0 = hh > h_dry
        O[_OS, i] = signal_speed(h0U[i] / hh if w0 else 0.0, h0V[i] / hh if w0 else 0.0, Pj[PGZ, i],
                                 hh if w0 else 0.0, c_fac)


@njit(**_JIT)
def _any_too_fast(O, Pj, dt, i0, m):
    """Whether any cell ``i0 .. i0+m-1`` of the state in ``O`` is faster than its own dry-front speed plus
    ``|g_bed| dt``.  None is in most rows, and then the speed limit, whose bound is at least that, leaves every
    momentum of the row unchanged: :func:`update` skips it there."""
    fast = False
    for ii in range(m):
        i = _u(i0 + ii)
        mx = O[_OU, i]
        my = O[_OV, i]
        fast |= math.sqrt(mx * mx + my * my) > (Pj[PSIG, i] + dt * Pj[PGBED, i]) * O[_OH, i]
    return fast


@njit(**_JIT)
def _limit_row(O, PS, Pj, PN, S0, dt, do_y, i0, m, dw, de):
    """The speed limit (:func:`solver.sources.speed_limit`) on the state in ``O`` of cells ``i0 .. i0+m-1``:
    the largest dry-front speed of the cell, its neighbours across x (``i - dw``, ``i + de``, ``dw``/``de`` 0 at
    the grid's edges) and across y (the rows ``PS``, ``PN``) and ``S0`` (the start of the step's, or the cell's
    own again), plus ``|g_bed| dt``, the limited momenta back into ``O``.  A cell no faster than its own
    dry-front speed is untouched, bit for bit."""
    for ii in range(m):
        i = _u(i0 + ii)
        iw = i - _u(dw)
        ie = i + _u(de)
        h = O[_OH, i]
        sig = max(Pj[PSIG, i], max(Pj[PSIG, ie], Pj[PSIG, iw]))
        sig = max(sig, max(PN[PSIG, i], PS[PSIG, i])) if do_y else sig
        sig = max(sig, S0[i])
        O[_OU, i], O[_OV, i] = speed_limit(O[_OU, i], O[_OV, i], h, sig + dt * Pj[PGBED, i])


@njit(**_JIT)
def _store_row(O, Pj, qnH, qnU, qnV, h_dry, i0, m):
    """The state in ``O`` of cells ``i0 .. i0+m-1`` into the row of ``qn``: a wall keeps its state there and a
    dry cell loses its momentum.  Selects and moves only: LLVM's cost model keeps it scalar."""
    for ii in range(m):
        i = _u(i0 + ii)
        h = O[_OH, i]
        mx = O[_OU, i]
        my = O[_OV, i]
        wall_h, wall_u, wall_v = qnH[i], qnU[i], qnV[i]
        wet = h > h_dry
        fluid = Pj[PWALL, i] == 0.0
        qnH[i] = h if fluid else wall_h
        qnU[i] = (mx if wet else 0.0) if fluid else wall_u
        qnV[i] = (my if wet else 0.0) if fluid else wall_v


@njit(inline="always", **_JIT)
def _row_parts(i0, i1, nx):
    """The cells ``i0 .. i1-1`` of a row in three parts, as ``(start, count, dw, de)``: the grid's first column
    (no west neighbour), the interior, and the last column (no east one), so that the loops over the interior
    read their neighbours at fixed offsets and vectorise.  A part that is empty has count 0."""
    first = 1 if (i0 == 0) & (i1 > 0) else 0
    last = 1 if (i1 == nx) & (nx - 1 >= max(i0, first)) else 0
    lo = i0 + first
    return ((i0, first, 0, 1 if nx > 1 else 0), (lo, max(i1 - last - lo, 0), 1, 1), (nx - 1, last, 1, 0))


@njit(parallel=True, **_JIT)
def update(q0, qs, qn, q_start, a, dt, F, G, aux, fx, fy, lam, kap, kg, P, tanphi, sin_phi_int, visc, turb,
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
    the closing stage, the cell's own at the start of the step, plus ``|g_bed| dt``.  The sources are those of
    :mod:`solver.sources`; transverse shear takes the gradients of the stage state ``qs`` (packed in ``P`` by
    :func:`cell_coefficients`).  Walls are read from ``P[PWALL]`` and keep their state.

    Each row runs in loops over its cells in the order of the fractional steps, as the first-order row sweep's
    update does: the flux balance and gravity (:func:`_balance_row`), transverse shear (:func:`_shear_row`, only
    where the scene has it), the contacts (:func:`_contact_row`), friction and drag (:func:`_friction_row`, where
    anything resists), all in the stages with sources, then the speed limit (:func:`_limit_row`, only in a row
    with a cell faster than its own dry-front speed, :func:`_any_too_fast`) and the store (:func:`_store_row`),
    each reading what the one before left in a scratch of six rows; then the row's statistics
    (:func:`_row_stats`).  The loops over the interior of a row read their neighbours at fixed offsets, and the
    grid's first and last columns run as parts of their own (:func:`_row_parts`).  Each loop but the store
    vectorises (``tests/test_compiled.py``).  The friction and the speed limit are computed for every cell they
    run over, and where nothing resists, or a cell is no faster than its own dry-front speed, they return its
    momentum bit for bit, so the results are those of the one branchy, scalar loop this replaces; with the
    sources it takes about half that loop's time, without them as much (``docs/kernels.md``).

    Writes per-row statistics into ``stats`` (the ``ST_*`` columns of :mod:`solver.state`).  Depths within
    ``h_tol`` below zero (round-off of a cell that drains exactly) are set to zero and their volume recorded.
    """
    ny, nx = q0.shape[1], q0.shape[2]
    fy_on = do_y and flux_y
    m = i1 - i0
    resists = (tanphi > 0.0) | (visc > 0.0) | (turb > 0.0)      # else the stopping impulse is the identity
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        hasS = j >= 1
        hasN = j + 1 < ny
        Pj = P[j]
        PS = P[j - 1] if hasS else Pj
        PN = P[j + 1] if hasN else Pj
        Fj = F[j]
        Gs = G[j] if do_y else F[j]         # on a 1-D grid the y rows stand in for views never read
        Gn = G[j + 1] if do_y else F[j]
        Lx = fx[LEN, j]
        Lys = fy[LEN, j] if do_y else fx[LEN, j]
        Lyn = fy[LEN, j + 1] if do_y else fx[LEN, j]
        lt = HL if tracer else H
        qnH, qnU, qnV, qnL = qn[H, j], qn[HU, j], qn[HV, j], qn[lt, j]
        h0H = q_start[H, j]
        O = np.empty((6, nx))
        _balance_row(O, Pj, Fj, Gs, Gn, Lx, Lys, Lyn, q0[H, j], q0[HU, j], q0[HV, j], q0[lt, j], qs[H, j],
                     qs[HU, j], qs[HV, j], qs[lt, j], kg[j], a, dt, h_tol, sources, flux_x, fy_on, tracer, i0, m)
        if sources and transverse:
            for start, count, dw, de in _row_parts(i0, i1, nx):
                _shear_row(O, PS, Pj, PN, kap[j], hasS, hasN, dt, sin_phi_int, do_y, start, count, dw, de)
        if sources:
            _contact_row(O, Fj, Gs, Gn, do_y, i0, m)
        if sources and resists:
            _friction_row(O, Pj, aux[CXX, j], aux[CYY, j], aux[CXY, j], lam[j], dt, tanphi, visc, turb, curvature,
                          i0, m)
        if _any_too_fast(O, Pj, dt, i0, m):
            if a > 0.0:
                _start_speed_row(O, Pj, h0H, q_start[HU, j], q_start[HV, j], h_dry, c_fac, i0, m)
            # max(sig, the cell's own) is sig: a stage that does not close Heun's step passes the cell's own
            S0 = O[_OS] if a > 0.0 else Pj[PSIG]
            for start, count, dw, de in _row_parts(i0, i1, nx):
                _limit_row(O, PS, Pj, PN, S0, dt, do_y, start, count, dw, de)
        _store_row(O, Pj, qnH, qnU, qnV, h_dry, i0, m)
        if tracer:      # no source acts on the tracer
            for ii in range(m):
                i = _u(i0 + ii)
                qnL[i] = O[_OL, i] if Pj[PWALL, i] == 0.0 else qnL[i]
        _row_stats(qnH, qnU, qnV, h0H, Pj, i0, m, h_film, O[_OC], stats[j])
