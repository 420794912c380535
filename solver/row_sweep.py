r"""The first-order step as one sweep over the rows of the active box.

The scheme of ``physics.md``: k_ap and the wave coefficients of every cell, HLLC fluxes on every face, the flux
balance and the sources of :mod:`solver.sources`, computed row by row so that each stored field is read once
per step instead of once per pass.  A thread keeps, in scratch blocks of its own, a ring of four rows of
primitives, two rows of coefficients and two rows of y-face fluxes, and per grid row j it

1. gathers the primitives of row j+2 (``h, hu, hv, u, v, 1/h, lambda``, the wall flag, the effective stress
   ``(1 - lambda) g_z h`` and the dead band of the k switch);
2. computes k_ap, ``kg = kappa g_z``, ``c = sqrt(kg h)`` and ``P = kg h^2/2`` of row j+1 (the divergence
   needs rows j and j+2);
3. computes the fluxes through the y faces between rows j and j+1 and through the x faces of row j: a vector
   pass with the select-form HLLC over every face, which decides the static Coulomb hold only in chunks of faces
   that touch a fluid cell at rest, then a scalar pass with :func:`solver.faces.face_flux` over walls, edges and
   faces held with one side moving;
4. updates row j, sources included (three loops over the row: the flux balance with gravity, transverse shear,
   the resistances), and reduces its statistics.

Each row steps only the columns near the mass, and gathers and takes the coefficients of only the columns its
stages read (:func:`_row_ranges`); the other columns of the box are left as they are.

Layout, which is what makes the loops vectorise: the columns are cut into strips of ``TW`` cells, and every
scratch row of a strip, as well as every row of the static fields (gravity, curvature, areas, wall flag, face
lengths and distances, packed once per run by :func:`pack_static` with the neighbouring columns as ghosts), is a
slice of a flat array at a multiple of the compile-time stride ``W``.  All fields of one row then sit at
constant offsets from one pointer, so a loop that reads 30 fields needs a handful of registers and runtime alias
checks instead of 30 (``docs/kernels.md`` has the measurements).  Each strip carries two ghost columns on either
side: the faces at its edge need the k of the first, and that k needs the velocity of the second.  A ghost column
or row outside the domain is a wall, so the box edge needs no special case.

Because the update of row j comes before the fluxes of the rows above it are known, the time step cannot come
from this step's wave speeds: the caller passes ``dt`` chosen from the previous step's, and the sweep returns
this step's ``max |S| L/A`` so that the caller can redo the step if its Courant number came out above 1
(:class:`solver.steppers.FirstOrder`).

Known limits: first order only (the MUSCL reconstruction would need two more rows in the ring; second order
is :mod:`solver.muscl`); the static fields cost 14 doubles per cell on top of the terrain's own.  Results
equal the NumPy twin's (:func:`solver.reference.step`) to rounding.
"""

import math

import numpy as np
from numba import njit, prange

from .faces import face_flux, held_speed, is_contact, mean_pressure, select_hold
from .riemann import face_balance, hllc_select, hllc_wet
from .sources import (basal_coulomb, centripetal_load, dead_band, effective_normal_stress, flux_difference,
                      gravity_along_bed, lateral_stress_k, mobilised_k, normal_momentum_difference,
                      no_penetration, pore_fluid_drag, signal_speed, speed_limit, stopping_impulse, transverse_shear,
                      turbulent_drag, wave_coefficient)
from .state import (CXX, CXY, CYY, DIST, FC, FH, FL, FN, FS, FT, FX, GX, GY, GZ, H, HELD_BOTH, HL, HU, HV, INVA,
                    LEN, MODE_ACTIVE, MODE_PASSIVE, MODE_SWITCHING, NFLUX, NOT_HELD, NSTAT, ST_CHANGED, ST_CLIPPED,
                    ST_HMIN, ST_IHI, ST_ILO, ST_KE, ST_MOVING, ST_MOVING_VOL, ST_OUT, ST_RATE_X)

TW = 256        # columns per strip
W = 264         # stride of a scratch or static row: TW cells and two ghosts on each side, padded to 8

# static fields of a strip row: LENW/DISTW belong to a cell's west face (x face i), LENS/DISTS to its south face
# (y face j); IDX/IDY are 1 / (the bed distance between its two x / y neighbours), AREA = 1/INVA
S_GX, S_GY, S_GZ, S_CXX, S_CYY, S_INVA, S_WALL, S_LENW, S_DISTW, S_LENS, S_DISTS, S_IDX, S_IDY, S_AREA, S_CXY = \
    range(15)
NSTATIC = 15

# ring of primitives, field rows of one slot
R_H, R_HU, R_HV, R_HL, R_U, R_V, R_LAM, R_KAP, R_STRESS, R_BAND, R_WALL, R_IH, R_SIG = range(13)
NRING = 13
# ring of coefficients: k_ap, kappa g_z, c = sqrt(kg h), P = kg h^2 / 2 (both of the depth zeroed below h_dry)
K_K, K_KG, K_C, K_P = range(4)
NK = 4

# what a step runs, in order: step_rows(upto=k) stops each row after stage k, which only the throughput study's
# profile of a step uses (studies.throughput.stage_costs); a step cut short writes no state
UPTO_GATHER, UPTO_COEFFICIENTS, UPTO_Y_FACES, UPTO_X_FACES, UPTO_UPDATE, UPTO_ALL = range(1, 7)

_JIT = dict(cache=True, error_model="numpy")
# Flat offsets are cast to unsigned before indexing: numba adds a negative-index wrap-around to every signed
# index, which makes the address data-dependent and stops the vectoriser ("unsafe indirect dependence").
_u = np.uint64


@njit(fastmath=True, **_JIT)
def _row_max(a):
    """max of a row of finite, non-negative numbers (fastmath lets the reduction vectorise)."""
    m = 0.0
    for n in range(a.shape[0]):
        m = max(m, a[n])
    return m


def n_strips(nx: int) -> int:
    return (nx + TW - 1) // TW


def pack_static(aux: np.ndarray, fx: np.ndarray, fy: np.ndarray, wall: np.ndarray) -> np.ndarray:
    """The static fields of every cell, flat, strip by strip: field f of local column c (grid column
    ``t TW - 2 + c``; 0, 1, TW + 2 and TW + 3 are the ghosts) of grid row j in strip t lies at
    ``((t (ny + 2) + j + 1) NSTATIC + f) W + c``.

    Ghost cells outside the grid are walls with zero gravity and area; the ghost column east of the grid carries
    the lengths of the last x faces (``fx[:, :, nx]``) and the ghost row north of it those of the last y faces.
    """
    ny, nx = wall.shape
    S = np.zeros((ny + 2, NSTATIC, nx + 4))        # cell (j, i) at S[j + 1, :, i + 2]
    rows, cols = slice(1, -1), slice(2, -2)
    for f, src in ((S_GX, aux[GX]), (S_GY, aux[GY]), (S_GZ, aux[GZ]), (S_CXX, aux[CXX]), (S_CYY, aux[CYY]),
                   (S_INVA, aux[INVA]), (S_CXY, aux[CXY])):
        S[rows, f, cols] = src
    S[:, S_WALL, :] = 1.0
    S[rows, S_WALL, cols] = wall != 0
    S[rows, S_LENW, 2:-1] = fx[LEN]
    S[rows, S_DISTW, 2:-1] = fx[DIST]
    S[1:, S_LENS, cols] = fy[LEN]
    S[1:, S_DISTS, cols] = fy[DIST]
    S[rows, S_IDX, cols] = 1.0 / (fx[DIST, :, :-1] + fx[DIST, :, 1:])
    S[rows, S_IDY, cols] = 1.0 / (fy[DIST, :-1, :] + fy[DIST, 1:, :])
    S[rows, S_AREA, cols] = 1.0 / aux[INVA]
    nt = n_strips(nx)
    St = np.zeros((nt, ny + 2, NSTATIC, W))
    St[:, :, S_WALL, :] = 1.0
    for t in range(nt):
        c1 = min(TW + 4, nx + 4 - t * TW)
        St[t, :, :, :c1] = S[:, :, t * TW:t * TW + c1]
    return St.reshape(-1)


@njit(inline="always", **_JIT)
def _srow(t, ny, jr):
    """Offset of the static row of grid row jr (-1 .. ny) in strip t."""
    return (t * (ny + 2) + jr + 1) * NSTATIC * W


@njit(inline="always", **_JIT)
def _gather_cell(q, lam, kap, St, sb, j, i, c, h_dry, c_fac, tracer, R, r0):
    """Primitives of grid cell (j, i) into column c of the ring slot at offset r0 (sb: its static row)."""
    i = _u(i)
    h = q[H, j, i]
    hu = q[HU, j, i]
    hv = q[HV, j, i]
    wet = h > h_dry
    ih = 1.0 / (h if wet else 1.0)
    u = hu * ih if wet else 0.0
    v = hv * ih if wet else 0.0
    gz = St[_u(sb + S_GZ * W + c)]
    lm = lam[j, i]
    R[_u(r0 + R_H * W + c)] = h
    R[_u(r0 + R_HU * W + c)] = hu
    R[_u(r0 + R_HV * W + c)] = hv
    R[_u(r0 + R_U * W + c)] = u
    R[_u(r0 + R_V * W + c)] = v
    R[_u(r0 + R_IH * W + c)] = ih
    R[_u(r0 + R_LAM * W + c)] = lm
    R[_u(r0 + R_KAP * W + c)] = kap[j, i]
    R[_u(r0 + R_STRESS * W + c)] = effective_normal_stress(lm, gz, h)
    R[_u(r0 + R_BAND * W + c)] = dead_band(u, v, gz, h)
    R[_u(r0 + R_WALL * W + c)] = St[_u(sb + S_WALL * W + c)]
    R[_u(r0 + R_SIG * W + c)] = signal_speed(u, v, gz, h if wet else 0.0, c_fac)
    if tracer:
        R[_u(r0 + R_HL * W + c)] = q[HL, j, i]


@njit(inline="always", **_JIT)
def _ghost(R, r0, c):
    for f in range(NRING):
        R[_u(r0 + f * W + c)] = 0.0
    R[_u(r0 + R_WALL * W + c)] = 1.0
    R[_u(r0 + R_IH * W + c)] = 1.0


@njit(**_JIT)
def _gather_row(q, lam, kap, St, t, jr, ca, la, mt, h_dry, c_fac, tracer, R, s):
    """Primitives of grid row ``jr`` (a wall row if outside the grid), columns ca .. ca+mt-1 (local la ..) and the
    two ghost columns on either side (the next strip's cells, or walls outside the grid), into ring slot ``s``."""
    ny, nx = q.shape[1], q.shape[2]
    r0 = s * NRING * W
    if jr < 0 or jr >= ny:
        for c in range(la - 2, la + mt + 2):
            _ghost(R, r0, c)
        return
    sb = _srow(t, ny, jr)
    for n in range(mt):
        _gather_cell(q, lam, kap, St, sb, jr, ca + n, la + n, h_dry, c_fac, tracer, R, r0)
    for d in (-2, -1, mt, mt + 1):
        if 0 <= ca + d < nx:
            _gather_cell(q, lam, kap, St, sb, jr, ca + d, la + d, h_dry, c_fac, tracer, R, r0)
        else:
            _ghost(R, r0, la + d)


@njit(inline="always", **_JIT)
def _neighbour(R, r, c, f, own, h_dry):
    """Field f of column c of the ring slot at offset r where that cell is wet fluid, else ``own``.  Both loads
    are made whatever the cell (every column of a slot is readable): a load under a condition is a masked load
    in the vector loop."""
    x = R[_u(r + f * W + c)]
    fluid = (R[_u(r + R_WALL * W + c)] == 0.0) & (R[_u(r + R_H * W + c)] > h_dry)
    return x if fluid else own


@njit(inline="always", **_JIT)
def _unless_wall(R, r, c, f, own):
    """Field f of column c of the ring slot at offset r unless that cell is a wall, else ``own`` (loaded
    whatever the cell, as :func:`_neighbour`)."""
    x = R[_u(r + f * W + c)]
    return x if R[_u(r + R_WALL * W + c)] == 0.0 else own


@njit(inline="always", **_JIT)
def _store_k(R, K, r0, k0, c, k, gz, h_dry):
    h = R[_u(r0 + R_H * W + c)]
    lm = R[_u(r0 + R_LAM * W + c)]
    kg = wave_coefficient(k, lm, gz)
    hw = h if h > h_dry else 0.0
    K[_u(k0 + K_K * W + c)] = k
    K[_u(k0 + K_KG * W + c)] = kg
    K[_u(k0 + K_C * W + c)] = math.sqrt(kg * hw)
    K[_u(k0 + K_P * W + c)] = 0.5 * kg * hw * hw


@njit(**_JIT)
def _coefficients_row(R, K, St, t, ny, s, sS, sN, ks, jr, la, mt, k_act, k_pass, mode, h_dry, strain_k,
                      dt_prev):
    """k_ap and what HLLC needs of each cell (``kg, c, P``) of the box columns of row ``jr`` (ring slot ``s``;
    ``sS``/``sN`` hold the rows below and above) into ``K[ks]``, as :func:`solver.sweep.cell_coefficients`,
    and of the first ghost column on either side, which the faces at the strip's edges need; the outer ghosts
    get the fixed k (never used)."""
    kfix = k_act if mode == MODE_ACTIVE else (k_pass if mode == MODE_PASSIVE else 1.0)
    switching = mode == MODE_SWITCHING
    k0 = ks * NK * W
    if jr < 0 or jr >= ny:
        for c in range(la - 2, la + mt + 2):
            K[_u(k0 + K_K * W + c)] = 1.0
            K[_u(k0 + K_KG * W + c)] = 0.0
            K[_u(k0 + K_C * W + c)] = 0.0
            K[_u(k0 + K_P * W + c)] = 0.0
        return
    r0 = s * NRING * W
    rS = sS * NRING * W
    rN = sN * NRING * W
    sb = _srow(t, ny, jr)
    for n in range(mt + 2):
        c = la - 1 + n
        h = R[_u(r0 + R_H * W + c)]
        u = R[_u(r0 + R_U * W + c)]
        v = R[_u(r0 + R_V * W + c)]
        e = c + 1
        w = c - 1
        ue = _neighbour(R, r0, e, R_U, u, h_dry)
        uw = _neighbour(R, r0, w, R_U, u, h_dry)
        vn = _neighbour(R, rN, c, R_V, v, h_dry)
        vs = _neighbour(R, rS, c, R_V, v, h_dry)
        div = (ue - uw) + (vn - vs)
        tol = R[_u(r0 + R_BAND * W + c)]
        k = lateral_stress_k(div, tol, k_act, k_pass)
        if strain_k > 0.0:
            rate = abs((ue - uw) * St[_u(sb + S_IDX * W + c)] + (vn - vs) * St[_u(sb + S_IDY * W + c)])
            k = mobilised_k(k, R[_u(r0 + R_KAP * W + c)], rate, dt_prev, strain_k)
        # with a mobilisation strain k is a state that only strain changes: a resting cell keeps its k
        k = k if (switching and h > h_dry and (u != 0.0 or v != 0.0 or strain_k > 0.0)) else kfix
        _store_k(R, K, r0, k0, c, k, St[_u(sb + S_GZ * W + c)], h_dry)
    _store_k(R, K, r0, k0, la - 2, kfix, St[_u(sb + S_GZ * W + la - 2)], h_dry)
    _store_k(R, K, r0, k0, la + mt + 1, kfix, St[_u(sb + S_GZ * W + la + mt + 1)], h_dry)


# faces per chunk of the vector face pass: a chunk where no fluid cell rests takes the loop without the hold
CHUNK = 32


@njit(inline="always", **_JIT)
def _still(R, r, un, ut, c):
    """Whether column c of the ring slot at offset r is a fluid cell at rest (a dry one included): only a face
    with such a cell on a side can be held (:func:`solver.faces.face_hold`)."""
    return (R[_u(r + un + c)] == 0.0) & (R[_u(r + ut + c)] == 0.0) & (R[_u(r + R_WALL * W + c)] == 0.0)


@njit(**_JIT)
def _faces(R, K, St, rl, rr, kl, kr, sbL, sbR, un, ut, lenf, distf, gf, c0, d, n, tanphi, h_dry, Y):
    """Vector pass over n faces: face k lies between column ``c0 + k`` of the ring slot at offset ``rl`` (its
    coefficients at ``kl``, static row ``sbL``) and column ``c0 + k + d`` of the slot at ``rr`` (``kr``,
    ``sbR``); ``un``/``ut`` are the offsets of the normal and tangential velocity rows, ``lenf``, ``distf`` and
    ``gf`` those of the right cell's face length and distance and of the gravity along the face normal.  Fluxes
    go to column ``c0 + k`` of Y; walls and faces held with one side moving, whose flux is that side's wall
    flux, are flagged in ``Y[FX]`` for :func:`_fix_faces`.

    The faces go in chunks of ``CHUNK``: a chunk with a fluid cell at rest on a side of one of its faces takes
    :func:`_holding_faces`, which decides the static hold of each face; any other takes :func:`_moving_faces`,
    which skips it, since a face between two moving cells is never held.  The results are the same bit for bit;
    on a moving grid the pass costs a fifth to a quarter less (``docs/kernels.md``)."""
    for m0 in range(0, n, CHUNK):
        m1 = min(n, m0 + CHUNK)
        # an or-reduction over booleans vectorises; the float sum it replaced could not be reordered
        still = False
        for m in range(m0, m1):
            a = c0 + m
            still |= _still(R, rl, un, ut, a) | _still(R, rr, un, ut, a + d)
        if not still:
            _moving_faces(R, K, St, rl, rr, kl, kr, sbL, sbR, un, ut, lenf, c0, d, m0, m1, h_dry, Y)
        else:
            _holding_faces(R, K, St, rl, rr, kl, kr, sbL, sbR, un, ut, lenf, distf, gf, c0, d, m0, m1, tanphi, h_dry,
                           Y)


@njit(inline="always", **_JIT)
def _hllc_at(R, K, rl, rr, kl, kr, un, ut, a, b, h_dry, both_wet):
    """:func:`solver.riemann.hllc_select` between column a of the slot at ``rl`` and column b of the one at
    ``rr``, or :func:`solver.riemann.hllc_wet` where the caller knows that both are wet (``both_wet``, a
    constant of the loop)."""
    hL, unL, utL, lamL = R[_u(rl + R_H * W + a)], R[_u(rl + un + a)], R[_u(rl + ut + a)], R[_u(rl + R_LAM * W + a)]
    kgL, cL, PL = K[_u(kl + K_KG * W + a)], K[_u(kl + K_C * W + a)], K[_u(kl + K_P * W + a)]
    ihL = R[_u(rl + R_IH * W + a)]
    hR, unR, utR, lamR = R[_u(rr + R_H * W + b)], R[_u(rr + un + b)], R[_u(rr + ut + b)], R[_u(rr + R_LAM * W + b)]
    kgR, cR, PR = K[_u(kr + K_KG * W + b)], K[_u(kr + K_C * W + b)], K[_u(kr + K_P * W + b)]
    ihR = R[_u(rr + R_IH * W + b)]
    if both_wet:
        return hllc_wet(hL, unL, utL, lamL, kgL, cL, PL, ihL, hR, unR, utR, lamR, kgR, cR, PR, ihR)
    return hllc_select(hL, unL, utL, lamL, kgL, cL, PL, ihL, hR, unR, utR, lamR, kgR, cR, PR, ihR, h_dry)


@njit(inline="always", **_JIT)
def _face_rate(R, St, rl, rr, sbL, sbR, lenf, a, b, sp, held_one):
    """``(|S| L/A, 0)`` of face a where it is ordinary, else ``(0, 1)``: the flag for :func:`_fix_faces` (a wall
    on a side, or held with one side moving)."""
    ordinary = (R[_u(rl + R_WALL * W + a)] + R[_u(rr + R_WALL * W + b)] == 0.0) & (not held_one)
    wgt = St[_u(sbR + lenf + b)] * max(St[_u(sbL + S_INVA * W + a)], St[_u(sbR + S_INVA * W + b)])
    return (sp * wgt if ordinary else 0.0), (0.0 if ordinary else 1.0)


@njit(inline="always", **_JIT)
def _put_face(Y, a, fh, fn, ft, fl, fc, fs, fx):
    """The flux, rate and flag of face a into Y.

    Kept apart from :func:`_face_rate`, which reads: a helper inlined by numba that both reads the rows and
    stores into Y leaves the loop that calls it scalar in that loop's own compile, which is the code the process
    that compiles it runs (``docs/kernels.md``)."""
    Y[_u(FH * W + a)] = fh
    Y[_u(FN * W + a)] = fn
    Y[_u(FT * W + a)] = ft
    Y[_u(FL * W + a)] = fl
    Y[_u(FC * W + a)] = fc
    Y[_u(FS * W + a)] = fs
    Y[_u(FX * W + a)] = fx


@njit(**_JIT)
def _moving_faces(R, K, St, rl, rr, kl, kr, sbL, sbR, un, ut, lenf, c0, d, m0, m1, h_dry, Y):
    """Faces m0 .. m1-1 of :func:`_faces` where no side is a fluid cell at rest: the HLLC flux of each.

    A side is then a moving cell, so wet (a dry cell's velocity is 0), or a wall, whose face :func:`_fix_faces`
    computes again; so the flux is :func:`solver.riemann.hllc_wet`, which forms no dry-side states."""
    for k in range(m1 - m0):
        a = c0 + m0 + k
        b = a + d
        fh, fn, ft, fl, sp = _hllc_at(R, K, rl, rr, kl, kr, un, ut, a, b, h_dry, True)
        fs, fx = _face_rate(R, St, rl, rr, sbL, sbR, lenf, a, b, sp, False)
        _put_face(Y, a, fh, fn, ft, fl, 0.0, fs, fx)


@njit(**_JIT)
def _holding_faces(R, K, St, rl, rr, kl, kr, sbL, sbR, un, ut, lenf, distf, gf, c0, d, m0, m1, tanphi, h_dry, Y):
    """Faces m0 .. m1-1 of :func:`_faces` with the static hold of :func:`solver.faces.face_flux` decided in
    select form (:func:`solver.faces.select_hold`): a face held between two resting cells gets its held flux
    (:func:`solver.faces.held_flux`: no mass, the mean pressure, a contact where both are wet); one held with
    one side moving is flagged for :func:`_fix_faces`."""
    for k in range(m1 - m0):
        a = c0 + m0 + k
        b = a + d
        hL = R[_u(rl + R_H * W + a)]
        hR = R[_u(rr + R_H * W + b)]
        uL = R[_u(rl + un + a)]
        vL = R[_u(rl + ut + a)]
        uR = R[_u(rr + un + b)]
        vR = R[_u(rr + ut + b)]
        lamL = R[_u(rl + R_LAM * W + a)]
        lamR = R[_u(rr + R_LAM * W + b)]
        kgL = K[_u(kl + K_KG * W + a)]
        kgR = K[_u(kr + K_KG * W + b)]
        fh, fn, ft, fl, sp = _hllc_at(R, K, rl, rr, kl, kr, un, ut, a, b, h_dry, False)
        restL = (uL == 0.0) & (vL == 0.0)
        restR = (uR == 0.0) & (vR == 0.0)
        drive, resist = face_balance(hL, kgL, St[_u(sbL + gf + a)], (1.0 - lamL) * tanphi * St[_u(sbL + S_GZ * W + a)],
                                     hR, kgR, St[_u(sbR + gf + b)], (1.0 - lamR) * tanphi * St[_u(sbR + S_GZ * W + b)],
                                     St[_u(sbR + distf + b)])
        hold = select_hold(restL, restR, hL, uL, hR, uR, fh, drive, resist, h_dry)
        both = hold == HELD_BOTH
        one = (hold != NOT_HELD) & (hold != HELD_BOTH)
        # held between two resting cells: solver.faces.held_flux, whose other kinds are left to _fix_faces.
        # The selected values are named before the helpers take them: a select written into a helper's
        # arguments leaves this loop scalar in its own compile (docs/kernels.md).
        fh = 0.0 if both else fh
        fn = mean_pressure(hL, kgL, hR, kgR) if both else fn
        ft = 0.0 if both else ft
        fl = 0.0 if both else fl
        fc = 1.0 if both & is_contact(HELD_BOTH, hL, hR, h_dry) else 0.0
        sp = held_speed(hL, kgL, hR, kgR) if both else sp
        fs, fx = _face_rate(R, St, rl, rr, sbL, sbR, lenf, a, b, sp, one)
        _put_face(Y, a, fh, fn, ft, fl, fc, fs, fx)


@njit(**_JIT)
def _fix_faces(R, K, St, rl, rr, kl, kr, sbL, sbR, un, ut, lenf, distf, gf, c0, d, n, open_lo, open_hi,
               whole_row, tanphi, h_dry, Y):
    """Scalar pass over the faces the vector pass left (walls, edges, faces that touch resting material), with
    :func:`solver.faces.face_flux` (first order).  ``open_lo``/``open_hi``: the lower / upper domain edge is
    open; it lies at face 0 / face n-1 (x faces) or at every face (``whole_row``, y faces).  ``distf``, ``gf``:
    offsets of the face distance and of the gravity along the face normal."""
    for m in range(n):
        a = c0 + m
        if Y[_u(FX * W + a)] == 0.0:
            continue
        b = a + d
        inL = R[_u(rl + R_WALL * W + a)] == 0.0
        inR = R[_u(rr + R_WALL * W + b)] == 0.0
        if not inL and not inR:
            for f in range(NFLUX):
                Y[_u(f * W + a)] = 0.0
            continue
        hL, unL, utL, lamL = R[_u(rl + R_H * W + a)], R[_u(rl + un + a)], R[_u(rl + ut + a)], R[_u(rl + R_LAM * W + a)]
        hR, unR, utR, lamR = R[_u(rr + R_H * W + b)], R[_u(rr + un + b)], R[_u(rr + ut + b)], R[_u(rr + R_LAM * W + b)]
        kgL = K[_u(kl + K_KG * W + a)]
        kgR = K[_u(kr + K_KG * W + b)]
        fricL = (1.0 - lamL) * tanphi * St[_u(sbL + S_GZ * W + a)]
        fricR = (1.0 - lamR) * tanphi * St[_u(sbR + S_GZ * W + b)]
        wgt = max(St[_u(sbL + S_INVA * W + a)] if inL else 0.0, St[_u(sbR + S_INVA * W + b)] if inR else 0.0)
        wgt *= St[_u(sbR + lenf + b)]
        fh, fn, ft, fl, fc, sp, _ = face_flux(
            inL, hL, unL, utL, lamL, kgL, St[_u(sbL + gf + a)], fricL, hL, unL, utL,
            inR, hR, unR, utR, lamR, kgR, St[_u(sbR + gf + b)], fricR, hR, unR, utR,
            St[_u(sbR + distf + b)], open_lo and (whole_row or m == 0), open_hi and (whole_row or m == n - 1),
            False, False, 0, h_dry, (0.0, 0.0))
        Y[_u(FH * W + a)] = fh
        Y[_u(FN * W + a)] = fn
        Y[_u(FT * W + a)] = ft
        Y[_u(FL * W + a)] = fl
        Y[_u(FC * W + a)] = fc
        Y[_u(FS * W + a)] = sp * wgt


@njit(**_JIT)
def _y_faces(R, K, St, t, ny, jf, la, mt, open_lo, open_hi, tanphi, h_dry, G, g):
    """Fluxes through the y faces ``jf`` (between grid rows jf-1 and jf) of the box columns into ``G`` at
    offset ``g``; returns their largest ``|S| L/A``."""
    rl = ((jf - 1) % 4) * NRING * W
    rr = (jf % 4) * NRING * W
    kl = ((jf - 1) % 2) * NK * W
    kr = (jf % 2) * NK * W
    sbL = _srow(t, ny, jf - 1)
    sbR = _srow(t, ny, jf)
    Gf = G[g:g + NFLUX * W]
    _faces(R, K, St, rl, rr, kl, kr, sbL, sbR, R_V * W, R_U * W, S_LENS * W, S_DISTS * W, S_GY * W, la, 0, mt,
           tanphi, h_dry, Gf)
    _fix_faces(R, K, St, rl, rr, kl, kr, sbL, sbR, R_V * W, R_U * W, S_LENS * W, S_DISTS * W, S_GY * W, la, 0, mt,
               jf == 0 and open_lo, jf == ny and open_hi, True, tanphi, h_dry, Gf)
    return _row_max(Gf[FS * W + la:FS * W + la + mt])


@njit(**_JIT)
def _update_row(R, K, St, Y, G, gS, gN, sS, sC, sN, ks, sb, sbN, la, mt, dt, tanphi, sin_phi_int, visc, turb,
                h_dry, h_tol, do_y, curvature, transverse, tracer, O):
    """First-order update of the box cells of one row: the flux balance, then the sources of
    :mod:`solver.sources`, into ``O`` rows 0-3 (h, hu, hv, h lambda) and the clipped volume into row 4.
    Written with selects: a wall keeps its state, a dry cell loses its momentum.  ``gS``/``gN``: offsets in G
    of the south and north y faces; ``sb``/``sbN``: static rows of this row and the one above.

    Three loops over the row, in the order of the fractional steps: the balance and gravity
    (:func:`_balance_row`), transverse shear (:func:`_shear_row`), then the contacts, friction, drag and the speed
    limit (:func:`_resist_row`), each reading what the one before left in ``O`` (in L1); a scene without
    transverse shear runs no loop of it.  The results are the same bit for bit as those of the one loop this
    replaces, and the time the same within the noise (docs/kernels.md)."""
    _balance_row(R, K, St, Y, G, gS, gN, sC, ks, sb, sbN, la, mt, dt, h_tol, do_y, tracer, O)
    if transverse:
        _shear_row(R, K, St, sS, sC, sN, ks, sb, la, mt, dt, sin_phi_int, do_y, O)
    _resist_row(R, St, Y, G, gS, gN, sS, sC, sN, sb, la, mt, dt, tanphi, visc, turb, h_dry, do_y, curvature, O)


@njit(**_JIT)
def _balance_row(R, K, St, Y, G, gS, gN, sC, ks, sb, sbN, la, mt, dt, h_tol, do_y, tracer, O):
    """The flux balance of each cell (x faces, then y faces), the clipping of round-off negative depths and the
    impulse of gravity along the bed, into ``O`` (walls not yet restored)."""
    r0 = sC * NRING * W
    k0 = ks * NK * W
    for n in range(mt):
        c = la + n
        w = c - 1
        e = c + 1
        inva = St[_u(sb + S_INVA * W + c)]
        Lw = St[_u(sb + S_LENW * W + c)]
        Le = St[_u(sb + S_LENW * W + e)]
        hs = R[_u(r0 + R_H * W + c)]
        Ps = 0.5 * K[_u(k0 + K_KG * W + c)] * hs * hs
        # flux balance: x faces (u normal), then y faces (v normal)
        dh = flux_difference(Le, Y[_u(FH * W + c)], Lw, Y[_u(FH * W + w)])
        dmx = normal_momentum_difference(Le, Y[_u(FN * W + c)], Lw, Y[_u(FN * W + w)], Ps)
        dmy = flux_difference(Le, Y[_u(FT * W + c)], Lw, Y[_u(FT * W + w)])
        dl = 0.0
        if tracer:
            dl = flux_difference(Le, Y[_u(FL * W + c)], Lw, Y[_u(FL * W + w)])
        if do_y:
            Ls = St[_u(sb + S_LENS * W + c)]
            Ln = St[_u(sbN + S_LENS * W + c)]
            dh += flux_difference(Ln, G[_u(gN + FH * W + c)], Ls, G[_u(gS + FH * W + c)])
            dmy += normal_momentum_difference(Ln, G[_u(gN + FN * W + c)], Ls, G[_u(gS + FN * W + c)], Ps)
            dmx += flux_difference(Ln, G[_u(gN + FT * W + c)], Ls, G[_u(gS + FT * W + c)])
            if tracer:
                dl += flux_difference(Ln, G[_u(gN + FL * W + c)], Ls, G[_u(gS + FL * W + c)])
        cdt = dt * inva
        h = hs - cdt * dh
        mx = R[_u(r0 + R_HU * W + c)] - cdt * dmx
        my = R[_u(r0 + R_HV * W + c)] - cdt * dmy
        hl = 0.0
        if tracer:
            hl = R[_u(r0 + R_HL * W + c)] - cdt * dl
        clip = h < 0.0 and h > -h_tol
        O[_u(4 * W + c)] = -h * St[_u(sb + S_AREA * W + c)] if clip else 0.0
        h = 0.0 if clip else h
        O[_u(c)] = h
        O[_u(W + c)] = gravity_along_bed(mx, St[_u(sb + S_GX * W + c)], h, dt)
        O[_u(2 * W + c)] = gravity_along_bed(my, St[_u(sb + S_GY * W + c)], h, dt)
        O[_u(3 * W + c)] = 0.0 if clip else hl


@njit(**_JIT)
def _shear_row(R, K, St, sS, sC, sN, ks, sb, la, mt, dt, sin_phi_int, do_y, O):
    """Transverse shear (:func:`solver.sources.transverse_shear`) on the momenta in ``O``, from central
    differences of the state the step started from (one-sided next to walls and edges)."""
    r0 = sC * NRING * W
    rS = sS * NRING * W
    rN = sN * NRING * W
    k0 = ks * NK * W
    for n in range(mt):
        c = la + n
        h = O[_u(c)]
        k = K[_u(k0 + K_K * W + c)]
        pc = R[_u(r0 + R_STRESS * W + c)]
        uc = R[_u(r0 + R_U * W + c)]
        vc = R[_u(r0 + R_V * W + c)]
        band = R[_u(r0 + R_BAND * W + c)]
        if do_y:
            pn = _unless_wall(R, rN, c, R_STRESS, pc)
            un = _unless_wall(R, rN, c, R_U, uc)
            ps = _unless_wall(R, rS, c, R_STRESS, pc)
            us = _unless_wall(R, rS, c, R_U, uc)
            O[_u(W + c)] = transverse_shear(O[_u(W + c)], dt, sin_phi_int, k, h,
                                            abs(pn - ps) * St[_u(sb + S_IDY * W + c)], us, uc, un, band)
        pe = _unless_wall(R, r0, c + 1, R_STRESS, pc)
        ve = _unless_wall(R, r0, c + 1, R_V, vc)
        pw = _unless_wall(R, r0, c - 1, R_STRESS, pc)
        vw = _unless_wall(R, r0, c - 1, R_V, vc)
        O[_u(2 * W + c)] = transverse_shear(O[_u(2 * W + c)], dt, sin_phi_int, k, h,
                                            abs(pe - pw) * St[_u(sb + S_IDX * W + c)], vw, vc, ve, band)


@njit(**_JIT)
def _resist_row(R, St, Y, G, gS, gN, sS, sC, sN, sb, la, mt, dt, tanphi, visc, turb, h_dry, do_y, curvature, O):
    """The reaction of walls and held faces, basal friction with the drags, and the speed limit on the momenta
    in ``O``; then the walls get their own state back and dry cells lose their momentum."""
    r0 = sC * NRING * W
    rS = sS * NRING * W
    rN = sN * NRING * W
    for n in range(mt):
        c = la + n
        w = c - 1
        e = c + 1
        h = O[_u(c)]
        mx = O[_u(W + c)]
        my = O[_u(2 * W + c)]
        lm = R[_u(r0 + R_LAM * W + c)]
        # the reaction of walls and held faces first: friction resists only what they leave
        if do_y:
            mx, my = no_penetration(mx, my, Y[_u(FC * W + w)], Y[_u(FC * W + c)], G[_u(gS + FC * W + c)],
                                    G[_u(gN + FC * W + c)])
        else:
            mx, my = no_penetration(mx, my, Y[_u(FC * W + w)], Y[_u(FC * W + c)], 0.0, 0.0)
        m = math.sqrt(mx * mx + my * my)
        hh = h if h > h_dry else 1.0
        load = St[_u(sb + S_GZ * W + c)]
        if curvature:
            load = centripetal_load(load, St[_u(sb + S_CXX * W + c)], St[_u(sb + S_CYY * W + c)],
                                    St[_u(sb + S_CXY * W + c)], mx / hh, my / hh)
        res = basal_coulomb(lm, load, h, tanphi)
        mx, my = stopping_impulse(mx, my, m, dt, res, pore_fluid_drag(visc, hh) if visc > 0.0 else 0.0,
                                  turbulent_drag(turb, hh) if turb > 0.0 else 0.0)
        # no faster than any wave could have brought it (solver.sources.speed_limit)
        sig = max(R[_u(r0 + R_SIG * W + c)], max(R[_u(r0 + R_SIG * W + e)], R[_u(r0 + R_SIG * W + w)]))
        if do_y:
            sig = max(sig, max(R[_u(rN + R_SIG * W + c)], R[_u(rS + R_SIG * W + c)]))
        gx = St[_u(sb + S_GX * W + c)]
        gy = St[_u(sb + S_GY * W + c)]
        mx, my = speed_limit(mx, my, h, sig + dt * math.sqrt(gx * gx + gy * gy))
        wet = h > h_dry
        wall = R[_u(r0 + R_WALL * W + c)] != 0.0
        hs, hus, hvs, hls = R[_u(r0 + R_H * W + c)], R[_u(r0 + R_HU * W + c)], R[_u(r0 + R_HV * W + c)], \
            R[_u(r0 + R_HL * W + c)]
        O[_u(c)] = hs if wall else h
        O[_u(W + c)] = hus if wall else (mx if wet else 0.0)
        O[_u(2 * W + c)] = hvs if wall else (my if wet else 0.0)
        O[_u(3 * W + c)] = hls if wall else O[_u(3 * W + c)]
        O[_u(4 * W + c)] = 0.0 if wall else O[_u(4 * W + c)]


@njit(fastmath={"nnan", "nsz", "reassoc"}, **_JIT)
def _row_stats(O, R, sC, St, sb, la, mt, ca, h_film, out):
    """Statistics of one updated row (the ``ST_*`` columns of :mod:`solver.state`, into ``out``): least depth,
    any momentum, any depth changed and the kinetic energy per unit density (of cells thicker than ``h_film``),
    the moving volume, first and last column with mass, clipped volume.  A loop of sums and one of the minimum,
    which fastmath lets vectorise (the order of the sums differs from the passes'), and two scans from the ends
    for the columns with mass."""
    r0 = sC * NRING * W
    hmin = np.inf
    moving = 0.0
    changed = 0.0
    ke = 0.0
    moving_vol = 0.0
    clipped = 0.0
    for n in range(mt):
        c = la + n
        h = O[_u(c)]
        mx = O[_u(W + c)]
        my = O[_u(2 * W + c)]
        mov = (mx != 0.0) | (my != 0.0)
        thick = h > h_film
        h_old = R[_u(r0 + R_H * W + c)]
        moving += 1.0 if mov & thick else 0.0
        changed += 1.0 if (h != h_old) & (thick | (h_old > h_film)) else 0.0
        a = St[_u(sb + S_AREA * W + c)]
        ke += 0.5 * (mx * mx + my * my) / (h if mov else 1.0) * a if mov & thick else 0.0
        moving_vol += h * a if mov else 0.0
        clipped += O[_u(4 * W + c)]
    # the minimum in a loop of its own: beside the sums it kept LLVM from vectorising the loop, and the
    # short-circuit `and`/`or` above are written `&`/`|` for the same reason
    for n in range(mt):
        hmin = min(hmin, O[_u(la + n)])
    ilo = 0
    while ilo < mt and not O[_u(la + ilo)] > 0.0:
        ilo += 1
    ihi = mt - 1
    while ihi >= ilo and not O[_u(la + ihi)] > 0.0:
        ihi -= 1
    out[ST_HMIN] = hmin
    out[ST_MOVING] = moving > 0.0
    out[ST_CHANGED] = changed > 0.0
    out[ST_KE] = ke
    out[ST_MOVING_VOL] = moving_vol
    out[ST_ILO] = ca + ilo if ilo < mt else 1 << 62
    out[ST_IHI] = ca + ihi if ilo < mt else -1
    out[ST_CLIPPED] = clipped


@njit(**_JIT)
def _edge_dot(St, sb, la, mt, G, g):
    s = 0.0
    for n in range(mt):
        s += St[_u(sb + S_LENS * W + la + n)] * G[_u(g + FH * W + la + n)]
    return s


@njit(inline="always", **_JIT)
def _keep_y(G, g, la, mt, ca, jf, mfy):
    """The mass fluxes of the y faces ``jf`` of the strip's box columns into ``mfy[jf]``."""
    for n in range(mt):
        mfy[jf, _u(ca + n)] = G[_u(g + FH * W + la + n)]


@njit(inline="always", **_JIT)
def _clip(rng, n, f, ca, cb):
    """Columns ``rng[n, f] .. rng[n, f + 1] - 1`` clipped to the strip's box columns ``ca .. cb - 1``: (first,
    count)."""
    c = min(max(rng[n, f], ca), cb)
    return c, max(min(rng[n, f + 1], cb), c) - c


@njit(**_JIT)
def _strip_rows(q, qn, lam, kap, kap_out, St, t, ca, mt, rng, rbase, ja, jb, first, k_act, k_pass, mode, tanphi,
                sin_phi_int, visc, turb, h_dry, h_tol, h_film, open_x_lo, open_x_hi, open_y_lo, open_y_hi, do_y,
                curvature, transverse, tracer, strain_k, dt_prev, dt, stats_t, rate_y_t, keep_mass_flux, mfx, mfy,
                upto):
    """Rows ja .. jb-1 of the box columns ca .. ca+mt-1 of strip t (``first``: ja is the box's first row); each row
    stops after stage ``upto`` (``UPTO_*``).

    Row r steps the columns ``rng[r - rbase, U0:U0+2]`` and gathers and takes the coefficients of the wider ones
    its neighbours' stages need (:func:`_row_ranges`).  The box columns it does not step hold no mass within two
    cells, so the step would leave them as they are: only the row's statistics read them, copied into its output
    row (:func:`_outside_row`), so that those run over all the box columns, as if they had been stepped; the new
    state and k are written over the stepped columns only."""
    ny, nx = q.shape[1], q.shape[2]
    cb = ca + mt
    la = ca - t * TW + 2
    dl = la - ca                    # local column = grid column + dl
    c_fac = max(1.0, k_pass)
    kfix = k_act if mode == MODE_ACTIVE else (k_pass if mode == MODE_PASSIVE else 1.0)
    R = np.empty(4 * NRING * W)
    K = np.empty(2 * NK * W)
    Y = np.empty(NFLUX * W)
    G = np.zeros(2 * NFLUX * W)
    O = np.empty(5 * W)
    for jr in range(ja - 2, ja + 2):
        gc, gm = _clip(rng, jr - rbase, G0, ca, cb)
        _gather_row(q, lam, kap, St, t, jr, gc, gc + dl, gm, h_dry, c_fac, tracer, R, jr % 4)
    for jr in range(ja - 1, ja + 1):
        kc, km = _clip(rng, jr - rbase, K0, ca, cb)
        _coefficients_row(R, K, St, t, ny, jr % 4, (jr - 1) % 4, (jr + 1) % 4, jr % 2, jr, kc + dl, km, k_act,
                          k_pass, mode, h_dry, strain_k, dt_prev)
    if do_y:
        yc, ym = _clip(rng, ja - rbase, Y0, ca, cb)
        r = _y_faces(R, K, St, t, ny, ja, yc + dl, ym, open_y_lo, open_y_hi, tanphi, h_dry, G, (ja % 2) * NFLUX * W)
        if first:
            rate_y_t[t, ja] = r
        if keep_mass_flux:
            _keep_y(G, (ja % 2) * NFLUX * W, yc + dl, ym, yc, ja, mfy)
    for j in range(ja, jb):
        gc, gm = _clip(rng, j + 2 - rbase, G0, ca, cb)
        _gather_row(q, lam, kap, St, t, j + 2, gc, gc + dl, gm, h_dry, c_fac, tracer, R, (j + 2) % 4)
        if upto < UPTO_COEFFICIENTS:
            continue
        kc, km = _clip(rng, j + 1 - rbase, K0, ca, cb)
        _coefficients_row(R, K, St, t, ny, (j + 1) % 4, j % 4, (j + 2) % 4, (j + 1) % 2, j + 1, kc + dl, km, k_act,
                          k_pass, mode, h_dry, strain_k, dt_prev)
        gS = (j % 2) * NFLUX * W
        gN = ((j + 1) % 2) * NFLUX * W
        if upto < UPTO_Y_FACES:
            continue
        if do_y:
            yc, ym = _clip(rng, j + 1 - rbase, Y0, ca, cb)
            rate_y_t[t, j + 1] = _y_faces(R, K, St, t, ny, j + 1, yc + dl, ym, open_y_lo, open_y_hi, tanphi, h_dry,
                                          G, gN)
            if keep_mass_flux:
                _keep_y(G, gN, yc + dl, ym, yc, j + 1, mfy)
        sC = j % 4
        kC = j % 2
        r0 = sC * NRING * W
        k0 = kC * NK * W
        sb = _srow(t, ny, j)
        if upto < UPTO_X_FACES:
            continue
        cc, mc = _clip(rng, j - rbase, U0, ca, cb)
        lc = cc + dl
        # a row that steps nothing has no face of its own to compute: its faces are dry on both sides
        x_lo = mc > 0 and cc == 0 and open_x_lo
        x_hi = mc > 0 and cc + mc == nx and open_x_hi
        st = stats_t[t, j]
        st[ST_RATE_X] = 0.0
        if mc > 0:
            _faces(R, K, St, r0, r0, k0, k0, sb, sb, R_U * W, R_V * W, S_LENW * W, S_DISTW * W, S_GX * W, lc - 1, 1,
                   mc + 1, tanphi, h_dry, Y)
            _fix_faces(R, K, St, r0, r0, k0, k0, sb, sb, R_U * W, R_V * W, S_LENW * W, S_DISTW * W, S_GX * W,
                       lc - 1, 1, mc + 1, x_lo, x_hi, False, tanphi, h_dry, Y)
            st[ST_RATE_X] = _row_max(Y[FS * W + lc - 1:FS * W + lc + mc])
            if keep_mass_flux:
                for n in range(mc + 1):         # local face lc - 1 + n is grid x face cc + n
                    mfx[j, _u(cc + n)] = Y[_u(FH * W + lc - 1 + n)]
        if upto < UPTO_UPDATE:
            continue
        _update_row(R, K, St, Y, G, gS, gN, (j - 1) % 4, sC, (j + 1) % 4, kC, sb, _srow(t, ny, j + 1), lc, mc, dt,
                    tanphi, sin_phi_int, visc, turb, h_dry, h_tol, do_y, curvature, transverse, tracer, O)
        if upto < UPTO_ALL:
            continue
        if mc < mt:
            _outside_row(q, j, ca, la, lc - la, R, r0, O, K, k0, kfix)
            _outside_row(q, j, cc + mc, lc + mc, la + mt - lc - mc, R, r0, O, K, k0, kfix)
        _row_stats(O, R, sC, St, sb, la, mt, ca, h_film, st)
        out = 0.0
        if x_lo:
            out -= St[_u(sb + S_LENW * W + lc)] * Y[_u(FH * W + lc - 1)]
        if x_hi:
            out += St[_u(sb + S_LENW * W + lc + mc)] * Y[_u(FH * W + lc + mc - 1)]
        if do_y and j == 0 and open_y_lo:
            out -= _edge_dot(St, sb, lc, mc, G, gS)
        if do_y and j == ny - 1 and open_y_hi:
            out += _edge_dot(St, _srow(t, ny, ny), lc, mc, G, gN)
        st[ST_OUT] = out
        # only the stepped columns: the others are the state's already in qn and kap_out, and the caller copies
        # only these (writing and copying the whole box moved several MB a step on the USGS flume, docs/kernels.md)
        for f in range(4 if tracer else 3):
            for n in range(mc):
                qn[f, j, _u(cc + n)] = O[_u(f * W + lc + n)]
        if strain_k > 0.0:
            for n in range(mc):
                kap_out[j, _u(cc + n)] = K[_u(k0 + K_K * W + lc + n)]


@njit(**_JIT)
def _outside_row(q, j, c0, l0, n, R, r0, O, K, k0, kfix):
    """Columns c0 .. c0+n-1 of row j (local l0 ..), which the step leaves as they are: their state into ``O``,
    their depth into the ring slot at ``r0`` (the statistics compare the two) and k = ``kfix``, a dry cell's."""
    for m in range(n):
        c = _u(l0 + m)
        i = _u(c0 + m)
        h = q[H, j, i]
        O[c] = h
        O[_u(W) + c] = q[HU, j, i]
        O[_u(2 * W) + c] = q[HV, j, i]
        O[_u(3 * W) + c] = q[HL, j, i]           # the state always has the row; only a tracer run reads it
        O[_u(4 * W) + c] = 0.0
        R[_u(r0 + R_H * W) + c] = h
        K[_u(k0 + K_K * W) + c] = kfix


# how far a row's stepped columns reach around the mass: the columns within REACH cells of the mass of the rows
# within REACH rows
REACH = 2
# columns of a row's entry in the ranges of _row_ranges: what it steps (U), the core of its coefficients (K) and
# of its gather (G), and the y faces below it (Y), each a pair (first, end)
U0, K0, G0, Y0 = 0, 2, 4, 6
# what a row costs beside its stepped columns, in columns, when the rows are shared out among threads
ROW_COST = 16


@njit(parallel=True, **_JIT)
def _row_extents(q, j0, j1, i0, i1, lo, hi):
    """First and last column of [i0, i1) with mass (h > 0) of each row j0 .. j1-1 into ``lo[j]``, ``hi[j]``
    (``i1`` and an index below ``lo[j]`` where there is none)."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        h = q[H, j]
        a = i0
        while a < i1 and not h[a] > 0.0:
            a += 1
        b = i1 - 1
        while b >= a and not h[b] > 0.0:
            b -= 1
        lo[j] = a
        hi[j] = b


@njit(inline="always", **_JIT)
def _hull(rng, n, f, m, lo, hi):
    """The union (first, end) of the range ``(lo, hi)`` and that at column f of row n of ``rng`` (m rows; an
    empty range has first >= end and adds nothing; a row outside 0 .. m-1 is empty)."""
    if 0 <= n < m and rng[n, f] < rng[n, f + 1]:
        if lo < hi:
            return min(lo, rng[n, f]), max(hi, rng[n, f + 1])
        return rng[n, f], rng[n, f + 1]
    return lo, hi


@njit(**_JIT)
def _row_ranges(q, j0, j1, i0, i1, trim):
    """The columns that each row of the box steps, and the wider ones its stages need: row ``j0 - 2 + n`` (from
    j0 - 2 to j1 + 1, the rows the sweep gathers) in ``rng[n]``, as pairs (first, end) at

    - ``U0``: the columns it steps, those within ``REACH`` cells of the mass of the rows within ``REACH`` rows
      (none outside the box; every box column with ``trim`` False).  A cell farther from mass than one cell cannot
      change in a step whose Courant number is at most 1, nor does a flux pass through its faces;
    - ``Y0``: the y faces below it, the union of the rows' U on either side of them;
    - ``K0``: the core of its coefficients, the union of U of the rows r-1 .. r+1: they are computed one column
      further out, which the x faces of U need, and the y faces on either side lie inside;
    - ``G0``: the core of its gather, the union of K of the rows r-1 .. r+1: the gather reads two columns further
      out, which the coefficients of K need, and the rows above and below need the velocities of their K.

    An empty range is ``(i0, i0)``.  A grid wet throughout steps every column of every row, as with ``trim``
    False."""
    m = j1 - j0 + 4
    rng = np.empty((m, 8), np.int64)
    lo = np.empty(q.shape[1], np.int64)
    hi = np.empty(q.shape[1], np.int64)
    if trim:
        _row_extents(q, j0, j1, i0, i1, lo, hi)
    for n in range(m):
        r = j0 - 2 + n
        a, b = i1, i0
        if j0 <= r < j1:
            if not trim:
                a, b = i0, i1
            else:
                for s in range(max(j0, r - REACH), min(j1, r + REACH + 1)):
                    if hi[s] >= lo[s]:
                        a = min(a, lo[s])
                        b = max(b, hi[s] + 1)
                if a < b:
                    a, b = max(i0, a - REACH), min(i1, b + REACH)
        rng[n, U0], rng[n, U0 + 1] = a, b
    for n in range(m):
        a, b = _hull(rng, n - 1, U0, m, rng[n, U0], rng[n, U0 + 1])
        rng[n, Y0], rng[n, Y0 + 1] = a, b
        a, b = _hull(rng, n + 1, U0, m, a, b)
        rng[n, K0], rng[n, K0 + 1] = a, b
    for n in range(m):
        a, b = _hull(rng, n - 1, K0, m, rng[n, K0], rng[n, K0 + 1])
        a, b = _hull(rng, n + 1, K0, m, a, b)
        rng[n, G0], rng[n, G0 + 1] = a, b
    for n in range(m):
        for f in (U0, Y0, K0, G0):
            if rng[n, f] >= rng[n, f + 1]:
                rng[n, f], rng[n, f + 1] = i0, i0
    return rng


@njit(**_JIT)
def _row_chunks(rng, j0, j1, nchunk):
    """Row bounds of up to ``nchunk`` chunks of the box's rows, one a thread, that cost about the same: a row
    costs its stepped columns and ``ROW_COST`` more."""
    total = 0
    for j in range(j0, j1):
        total += rng[j - j0 + 2, U0 + 1] - rng[j - j0 + 2, U0] + ROW_COST
    bounds = np.empty(nchunk + 1, np.int64)
    bounds[0] = j0
    k = 1
    acc = 0
    for j in range(j0, j1):
        acc += rng[j - j0 + 2, U0 + 1] - rng[j - j0 + 2, U0] + ROW_COST
        if k < nchunk and acc * nchunk >= k * total and j + 1 < j1:
            bounds[k] = j + 1
            k += 1
    bounds[k] = j1
    return bounds[:k + 1]


@njit(parallel=True, **_JIT)
def step_rows(q, qn, lam, kap, kap_out, St, k_act, k_pass, mode, tanphi, sin_phi_int, visc, turb, h_dry, h_tol,
              h_film, open_x_lo, open_x_hi, open_y_lo, open_y_hi, do_y, curvature, transverse, tracer, strain_k,
              dt_prev, dt, j0, j1, i0, i1, nthreads, stats_t, rate_y_t, stats, rate_y, keep_mass_flux, mfx, mfy,
              cols, upto=UPTO_ALL):
    """One first-order step ``qn = q + dt L(q)`` with sources over the box ``[j0, j1) x [i0, i1)``.

    Each row steps only the columns near the mass (:func:`_row_ranges`); the box's rows go in up to ``nthreads``
    chunks of about equal cost (:func:`_row_chunks`) and the columns in strips of TW, one task a chunk and strip.
    On the USGS flume and the Kot avalanche the rows step under half of the box's cells (``docs/kernels.md``); a
    grid wet throughout steps every cell.  Writes the per-row statistics (the ``ST_*`` columns of
    :mod:`solver.state`, reduced over the strips into ``stats``) and the per-y-face ``max |S| L/A`` into
    ``rate_y[j0 .. j1]``; with ``strain_k > 0`` the new k into ``kap_out``; with ``keep_mass_flux`` the mass flux
    h v_n of every x face of the box into ``mfx[j, f]`` (face f between columns f-1 and f) and of every y face
    into ``mfy[f, i]``, for what carries its own fields with the flow (:mod:`solver.dilatancy`).  ``qn`` and
    ``kap_out`` are written only over the columns each row steps, which go into ``cols[j]`` as (first, end): the
    caller copies those into the state (:func:`solver.box.copy_rows`); elsewhere in the box the step leaves the
    state as it is, and ``qn`` and ``kap_out`` already hold it from the last step that stepped them.  (So k stays
    as it was in a cell no step has stepped, where the whole box made it a dry cell's; a cell is always stepped
    while dry before mass reaches it.)  ``dt = 0`` computes only the rates (and ``qn = q`` where it steps).
    ``upto < UPTO_ALL`` stops every row after that stage, to time the stages (then nothing of the step's output is
    a result)."""
    t0 = i0 // TW
    nt = (i1 - 1) // TW + 1 - t0
    rng = _row_ranges(q, j0, j1, i0, i1, not keep_mass_flux)
    for j in range(j0, j1):
        cols[j, 0], cols[j, 1] = rng[j - j0 + 2, U0], rng[j - j0 + 2, U0 + 1]
    bounds = _row_chunks(rng, j0, j1, max(1, min(nthreads, j1 - j0)))
    nchunk = bounds.shape[0] - 1
    for k in prange(nchunk * nt):
        ch, tt = k // nt, k % nt
        t = t0 + tt
        ca = max(i0, t * TW)
        cb = min(i1, (t + 1) * TW)
        ja, jb = bounds[ch], bounds[ch + 1]
        _strip_rows(q, qn, lam, kap, kap_out, St, t, ca, cb - ca, rng, j0 - 2, ja, jb, ja == j0, k_act, k_pass, mode,
                    tanphi, sin_phi_int, visc, turb, h_dry, h_tol, h_film, open_x_lo, open_x_hi, open_y_lo, open_y_hi,
                    do_y, curvature, transverse, tracer, strain_k, dt_prev, dt, stats_t, rate_y_t, keep_mass_flux,
                    mfx, mfy, upto)
    _reduce_strips(stats_t, rate_y_t, t0, t0 + nt, j0, j1, do_y, stats, rate_y)


@njit(**_JIT)
def _reduce_strips(stats_t, rate_y_t, ta, tb, j0, j1, do_y, stats, rate_y):
    """Per-row statistics of the whole box from those of its strips."""
    for j in range(j0, j1):
        a = stats_t[ta, j]
        s = stats[j]
        for f in range(NSTAT):
            s[f] = a[f]
        for t in range(ta + 1, tb):
            b = stats_t[t, j]
            s[ST_HMIN] = min(s[ST_HMIN], b[ST_HMIN])
            s[ST_MOVING] = max(s[ST_MOVING], b[ST_MOVING])
            s[ST_CHANGED] = max(s[ST_CHANGED], b[ST_CHANGED])
            s[ST_KE] += b[ST_KE]
            s[ST_MOVING_VOL] += b[ST_MOVING_VOL]
            s[ST_ILO] = min(s[ST_ILO], b[ST_ILO])
            s[ST_IHI] = max(s[ST_IHI], b[ST_IHI])
            s[ST_CLIPPED] += b[ST_CLIPPED]
            s[ST_OUT] += b[ST_OUT]
            s[ST_RATE_X] = max(s[ST_RATE_X], b[ST_RATE_X])
    if do_y:
        for f in range(j0, j1 + 1):
            m = rate_y_t[ta, f]
            for t in range(ta + 1, tb):
                m = max(m, rate_y_t[t, f])
            rate_y[f] = m
