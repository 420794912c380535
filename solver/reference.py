"""A slow, readable NumPy twin of the first-order scheme, vectorised over whole arrays.

It exists for two reasons: the tests hold the numba kernels equal to it on random valid states (architecture
P5), and the throughput benchmark times it as the plain-NumPy baseline of the same scheme.  It covers the
first-order step over the whole grid (no active box), with walls, open edges, the static hold, curvature,
transverse shear and viscous resistance; λ is a per-cell field that it does not transport.
"""

from __future__ import annotations

import numpy as np

from .sweep import DIV_TOL
from .state import CXX, CYY, DIST, GX, GY, GZ, H, HU, HV, INVA, LEN


def hllc(hL, unL, utL, lamL, kgL, hR, unR, utR, lamR, kgR, h_dry):
    """Vectorised twin of :func:`solver.riemann.hllc`; returns (F_h, F_n, F_t, F_lambda, s_max) arrays."""
    hL, unL, utL, lamL, kgL, hR, unR, utR, lamR, kgR = np.broadcast_arrays(
        *[np.asarray(a, float) for a in (hL, unL, utL, lamL, kgL, hR, unR, utR, lamR, kgR)])
    wetL = hL > h_dry
    wetR = hR > h_dry
    hL, unL, utL = np.where(wetL, hL, 0.0), np.where(wetL, unL, 0.0), np.where(wetL, utL, 0.0)
    hR, unR, utR = np.where(wetR, hR, 0.0), np.where(wetR, unR, 0.0), np.where(wetR, utR, 0.0)
    cL = np.sqrt(kgL * hL)
    cR = np.sqrt(kgR * hR)
    PL = 0.5 * kgL * hL ** 2
    PR = 0.5 * kgR * hR ** 2
    c_star = 0.5 * (cL + cR) + 0.25 * (unL - unR)
    h_star = np.where(c_star > 0.0, c_star ** 2 / (0.5 * (kgL + kgR)), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        qL = np.where(h_star > hL, np.sqrt(0.5 * (h_star + hL) * h_star / hL ** 2), 1.0)
        qR = np.where(h_star > hR, np.sqrt(0.5 * (h_star + hR) * h_star / hR ** 2), 1.0)
        SL = unL - cL * qL
        SR = unR + cR * qR
        mL = hL * (SL - unL)
        mR = hR * (SR - unR)
        SM = (PR - PL + mL * unL - mR * unR) / (mL - mR)
    dryR = wetL & ~wetR
    dryL = wetR & ~wetL
    SL = np.where(dryR, unL - cL, np.where(dryL, unR - 2.0 * cR, SL))
    SR = np.where(dryR, unL + 2.0 * cL, np.where(dryL, unR + cR, SR))
    SM = np.where(dryR, SR, np.where(dryL, SL, SM))

    fhL, fhR = hL * unL, hR * unR
    FLx = np.stack([fhL, fhL * unL + PL, fhL * utL, fhL * lamL])
    FRx = np.stack([fhR, fhR * unR + PR, fhR * utR, fhR * lamR])
    with np.errstate(divide="ignore", invalid="ignore"):
        hsL = hL * (SL - unL) / (SL - SM)
        hsR = hR * (SR - unR) / (SR - SM)
    FsL = np.stack([fhL + SL * (hsL - hL), FLx[1] + SL * (hsL * SM - hL * unL), FLx[2] + SL * (hsL - hL) * utL,
                    (fhL + SL * (hsL - hL)) * lamL])
    FsR = np.stack([fhR + SR * (hsR - hR), FRx[1] + SR * (hsR * SM - hR * unR), FRx[2] + SR * (hsR - hR) * utR,
                    (fhR + SR * (hsR - hR)) * lamR])
    out = np.where(SL >= 0.0, FLx, np.where(SR <= 0.0, FRx, np.where(SM >= 0.0, FsL, FsR)))
    dry = ~wetL & ~wetR
    out = np.where(dry, 0.0, out)
    smax = np.where(dry, 0.0, np.maximum(np.abs(SL), np.abs(SR)))
    return out[0], out[1], out[2], out[3], smax


def coefficients(q, aux, wall, lam, k_act, k_pass, mode, h_dry):
    """Twin of :func:`solver.sweep.cell_coefficients` over the whole grid: returns (k_ap, kappa g_z)."""
    h = q[H]
    wet = h > h_dry
    u = np.where(wet, q[HU] / np.where(wet, h, 1.0), 0.0)
    v = np.where(wet, q[HV] / np.where(wet, h, 1.0), 0.0)
    ok = wet & ~wall

    def neighbour(a, own, axis, shift):
        pad = [(0, 0), (0, 0)]
        pad[axis] = (1, 1)
        ap = np.pad(a, pad)
        okp = np.pad(ok, pad)
        sl = [slice(None), slice(None)]
        sl[axis] = slice(1 + shift, a.shape[axis] + 1 + shift)
        return np.where(okp[tuple(sl)], ap[tuple(sl)], own)

    div = (neighbour(u, u, 1, 1) - neighbour(u, u, 1, -1)) + (neighbour(v, v, 0, 1) - neighbour(v, v, 0, -1))
    moving = wet & ((u != 0.0) | (v != 0.0))
    k = {1: np.full(h.shape, k_act), 2: np.full(h.shape, k_pass), 3: np.ones(h.shape)}.get(mode)
    if k is None:
        tol = DIV_TOL * (np.abs(u) + np.abs(v) + np.sqrt(aux[GZ] * h))
        k = np.where(moving & (div > tol), k_act, np.where(moving & (div < -tol), k_pass, 1.0))
    return k, ((1.0 - lam) * k + lam) * aux[GZ]


def face_fluxes(q, kg, lam, aux, geom, wall, tanphi, h_dry, open_lo, open_hi, axis):
    """Fluxes on all faces normal to ``axis`` (1: x faces, shape (ny, nx+1); 0: y faces, (ny+1, nx)).

    Returns (F_h, F_n, F_t, F_lambda, F_jump, s w) as in :func:`solver.sweep.x_fluxes`.
    """
    h = q[H]
    wet = h > h_dry
    u = np.where(wet, q[HU] / np.where(wet, h, 1.0), 0.0)
    v = np.where(wet, q[HV] / np.where(wet, h, 1.0), 0.0)
    un, ut, gn = (u, v, aux[GX]) if axis == 1 else (v, u, aux[GY])
    rest = (q[HU] == 0.0) & (q[HV] == 0.0)
    mu = (1.0 - lam) * tanphi * aux[GZ]
    fields = dict(h=h, un=un, ut=ut, lam=lam, kg=kg, gn=gn, mu=mu, rest=rest, inva=aux[INVA],
                  inside=~wall)

    def side(name, left):
        a = fields[name]
        pad = [(0, 0), (0, 0)]
        pad[axis] = (1, 1)
        ap = np.pad(a, pad)
        sl = [slice(None), slice(None)]
        sl[axis] = slice(0, a.shape[axis] + 1) if left else slice(1, a.shape[axis] + 2)
        return ap[tuple(sl)]

    L = {k: side(k, True) for k in fields}
    R = {k: side(k, False) for k in fields}
    inL, inR = L["inside"], R["inside"]
    n = inL.shape[axis]
    idx = np.arange(n).reshape((1, n) if axis == 1 else (n, 1))
    # ghost states: mirror, or a copy at an open edge where the flow leaves
    ugR = np.where(open_hi & (idx == n - 1) & (L["un"] > 0.0), L["un"], -L["un"])
    ugL = np.where(open_lo & (idx == 0) & (R["un"] < 0.0), R["un"], -R["un"])
    both = inL & inR
    onlyL = inL & ~inR
    onlyR = inR & ~inL
    hL = np.where(onlyR, R["h"], L["h"])
    unL = np.where(onlyR, ugL, L["un"])
    utL = np.where(onlyR, R["ut"], L["ut"])
    lamL = np.where(onlyR, R["lam"], L["lam"])
    kgL = np.where(onlyR, R["kg"], L["kg"])
    hR = np.where(onlyL, L["h"], R["h"])
    unR = np.where(onlyL, ugR, R["un"])
    utR = np.where(onlyL, L["ut"], R["ut"])
    lamR = np.where(onlyL, L["lam"], R["lam"])
    kgR = np.where(onlyL, L["kg"], R["kg"])
    fh, fn, ft, fl, s = hllc(hL, unL, utL, lamL, kgL, hR, unR, utR, lamR, kgR, h_dry)

    dist = geom[DIST]
    drive = 0.5 * (L["kg"] * L["h"] ** 2 - R["kg"] * R["h"] ** 2) + 0.5 * (L["gn"] * L["h"] + R["gn"] * R["h"]) * dist
    resist = 0.5 * (L["mu"] * L["h"] + R["mu"] * R["h"]) * dist
    held = both & L["rest"] & R["rest"] & ((L["h"] > 0.0) | (R["h"] > 0.0)) & (np.abs(drive) <= resist)
    PL, PR = 0.5 * L["kg"] * L["h"] ** 2, 0.5 * R["kg"] * R["h"] ** 2
    fh = np.where(held, 0.0, fh)
    fn = np.where(held, PL, fn)
    ft = np.where(held, 0.0, ft)
    fl = np.where(held, 0.0, fl)
    fj = np.where(held, PR - PL, 0.0)
    s = np.where(held, np.maximum(np.sqrt(L["kg"] * L["h"]), np.sqrt(R["kg"] * R["h"])), s)
    none = ~inL & ~inR
    w = geom[LEN] * np.maximum(np.where(inL, L["inva"], 0.0), np.where(inR, R["inva"], 0.0))
    out = [np.where(none, 0.0, a) for a in (fh, fn, ft, fl, fj)]
    return (*out, np.where(none, 0.0, s * w))


def step(q, aux, fx, fy, wall, lam, material_k, mode, tanphi, sin_phi_int, visc, h_dry, open_x, open_y,
         cfl=None, dt=None, curvature=True, transverse=True):
    """One first-order fractional step.  Give ``dt``, or ``cfl`` to choose it; returns (q_new, dt).

    ``material_k`` is the pair (k_act, k_pass).
    """
    ny, nx = q.shape[1:]
    wall = np.asarray(wall, bool)
    kap, kg = coefficients(q, aux, wall, lam, material_k[0], material_k[1], mode, h_dry)
    F = face_fluxes(q, kg, lam, aux, fx, wall, tanphi, h_dry, open_x[0], open_x[1], axis=1)
    do_y = ny > 1
    rate = F[5].max()
    if do_y:
        G = face_fluxes(q, kg, lam, aux, fy, wall, tanphi, h_dry, open_y[0], open_y[1], axis=0)
        rate = rate + G[5].max()
    if dt is None:
        dt = cfl / rate
    inva = aux[INVA]
    Lw, Le = fx[LEN][:, :-1], fx[LEN][:, 1:]
    P = 0.5 * kg * q[H] ** 2
    dh = Le * F[0][:, 1:] - Lw * F[0][:, :-1]
    dmu = Le * F[1][:, 1:] - Lw * (F[1][:, :-1] + F[4][:, :-1]) - P * (Le - Lw)
    dmv = Le * F[2][:, 1:] - Lw * F[2][:, :-1]
    if do_y:
        Ls, Ln = fy[LEN][:-1], fy[LEN][1:]
        dh = dh + Ln * G[0][1:] - Ls * G[0][:-1]
        dmv = dmv + Ln * G[1][1:] - Ls * (G[1][:-1] + G[4][:-1]) - P * (Ln - Ls)
        dmu = dmu + Ln * G[2][1:] - Ls * G[2][:-1]
    h = q[H] - dt * inva * dh
    mu = q[HU] - dt * inva * dmu
    mv = q[HV] - dt * inva * dmv
    wet = h > h_dry
    mu = np.where(wet, mu + dt * aux[GX] * h, 0.0)
    mv = np.where(wet, mv + dt * aux[GY] * h, 0.0)

    def resist(m, f):
        return np.where(np.abs(m) <= f, 0.0, m - np.sign(m) * f)

    if transverse:
        h0 = q[H]
        wet0 = h0 > h_dry
        u0 = np.where(wet0, q[HU] / np.where(wet0, h0, 1.0), 0.0)
        v0 = np.where(wet0, q[HV] / np.where(wet0, h0, 1.0), 0.0)
        p0 = (1.0 - lam) * aux[GZ] * h0

        def nb(a, axis, shift):
            pad = [(0, 0), (0, 0)]
            pad[axis] = (1, 1)
            ap = np.pad(a, pad)
            okp = np.pad(~wall, pad)
            sl = [slice(None), slice(None)]
            sl[axis] = slice(1 + shift, a.shape[axis] + 1 + shift)
            return np.where(okp[tuple(sl)], ap[tuple(sl)], a)

        sfac = sin_phi_int * kap * h
        if do_y:
            grad = np.abs(nb(p0, 0, 1) - nb(p0, 0, -1)) / (fy[DIST][:-1] + fy[DIST][1:])
            band = DIV_TOL * (np.abs(u0) + np.abs(v0) + np.sqrt(aux[GZ] * h0))
            mu = np.where(wet & (np.abs(nb(u0, 0, 1) - nb(u0, 0, -1)) > band), resist(mu, dt * sfac * grad), mu)
        grad = np.abs(nb(p0, 1, 1) - nb(p0, 1, -1)) / (fx[DIST][:, :-1] + fx[DIST][:, 1:])
        band = DIV_TOL * (np.abs(u0) + np.abs(v0) + np.sqrt(aux[GZ] * h0))
        mv = np.where(wet & (np.abs(nb(v0, 1, 1) - nb(v0, 1, -1)) > band), resist(mv, dt * sfac * grad), mv)

    m = np.hypot(mu, mv)
    hs = np.where(wet, h, 1.0)
    load = aux[GZ]
    if curvature:
        load = load + np.maximum(0.0, aux[CXX] * (mu / hs) ** 2 + aux[CYY] * (mv / hs) ** 2)
    res = (1.0 - lam) * load * h * tanphi + visc * m / hs ** 2
    mnew = m - dt * res
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where((m > 0.0) & (mnew > 0.0), mnew / np.where(m > 0.0, m, 1.0), 0.0)
    mu = np.where(wet & (m > 0.0), mu * r, 0.0)
    mv = np.where(wet & (m > 0.0), mv * r, 0.0)
    qn = q.copy()
    qn[H], qn[HU], qn[HV] = np.where(wall, 0.0, h), np.where(wall, 0.0, mu), np.where(wall, 0.0, mv)
    return qn, dt
