"""A slow, readable NumPy twin of both schemes, vectorised over whole arrays.

It exists for two reasons: the tests hold the numba kernels equal to it on random valid states (architecture
P5), and the throughput benchmark times it as the plain-NumPy baseline of the same scheme.  It is written from
``physics.md`` independently of the kernels (it shares no code with them beyond the index names of
:mod:`solver.state`) and covers the whole grid (no active box): walls, open edges, the static hold, curvature,
transverse shear, viscous and turbulent (Voellmy) resistance, the λ tracer and k relaxing with strain;
:func:`step` is the first-order step of :mod:`solver.row_sweep`, :func:`step_muscl` the second-order step of
:mod:`solver.muscl`.
"""

from __future__ import annotations

import numpy as np

from .state import (CXX, CXY, CYY, DIST, DIV_TOL, GX, GY, GZ, H, HELD_BOTH, HELD_LEFT, HELD_RIGHT, HL, HU, HV, INVA,
                    LEN, NOT_HELD)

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
        # bounded by the Riemann invariants of the two states
        SL = np.maximum(unL - cL * qL, np.minimum(unR - 2.0 * cR, unL - cL))
        SR = np.minimum(unR + cR * qR, np.maximum(unL + 2.0 * cL, unR + cR))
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
    # next to a dry side: the HLL flux of the fan, carrying the wet side's tangential velocity and lambda
    with np.errstate(divide="ignore", invalid="ignore"):
        fan = SR - SL
        fh_d = (SR * fhL - SL * fhR + SL * SR * (hR - hL)) / fan
        fn_d = (SR * FLx[1] - SL * FRx[1] + SL * SR * (fhR - fhL)) / fan
    ut_w = np.where(dryR, utL, utR)
    lam_w = np.where(dryR, lamL, lamR)
    Fd = np.stack([fh_d, fn_d, fh_d * ut_w, fh_d * lam_w])
    fan_state = np.where(dryR | dryL, Fd, np.where(SM >= 0.0, FsL, FsR))
    out = np.where(SL >= 0.0, FLx, np.where(SR <= 0.0, FRx, fan_state))
    dry = ~wetL & ~wetR
    out = np.where(dry, 0.0, out)
    smax = np.where(dry, 0.0, np.maximum(np.abs(SL), np.abs(SR)))
    return out[0], out[1], out[2], out[3], smax


def _velocities(q, h_dry):
    h = q[H]
    wet = h > h_dry
    return (np.where(wet, q[HU] / np.where(wet, h, 1.0), 0.0), np.where(wet, q[HV] / np.where(wet, h, 1.0), 0.0))


def _neighbour(a, ok, own, axis, shift):
    """``a`` of the neighbour at ``shift`` (+1 / -1) along ``axis`` where ``ok`` there, else ``own``."""
    pad = [(0, 0), (0, 0)]
    pad[axis] = (1, 1)
    ap = np.pad(a, pad)
    okp = np.pad(ok, pad)
    sl = [slice(None), slice(None)]
    sl[axis] = slice(1 + shift, a.shape[axis] + 1 + shift)
    return np.where(okp[tuple(sl)], ap[tuple(sl)], own)


def coefficients(q, aux, wall, lam, k_act, k_pass, mode, h_dry, fx=None, fy=None, kap_prev=None, strain_k=0.0,
                 dt_prev=0.0):
    """k_ap and kappa g_z of every cell: returns (k_ap, kappa g_z).

    k switches by the sign of div v (wet, non-wall neighbours only) outside the dead band
    ``DIV_TOL (|u| + |v| + sqrt(g_z h))``, 1 at rest; with ``strain_k > 0`` it relaxes from ``kap_prev`` towards
    that target over the strain rate times ``dt_prev``.
    """
    h = q[H]
    wet = h > h_dry
    u, v = _velocities(q, h_dry)
    ok = wet & ~wall
    du = _neighbour(u, ok, u, 1, 1) - _neighbour(u, ok, u, 1, -1)
    dv = _neighbour(v, ok, v, 0, 1) - _neighbour(v, ok, v, 0, -1)
    div = du + dv
    moving = wet & ((u != 0.0) | (v != 0.0))
    k = {1: np.full(h.shape, k_act), 2: np.full(h.shape, k_pass), 3: np.ones(h.shape)}.get(mode)
    if k is None:
        tol = DIV_TOL * (np.abs(u) + np.abs(v) + np.sqrt(aux[GZ] * h))
        k = np.where(div > tol, k_act, np.where(div < -tol, k_pass, 1.0))
        if strain_k > 0.0:
            rate = np.abs(du / (fx[DIST][:, :-1] + fx[DIST][:, 1:]) + dv / (fy[DIST][:-1] + fy[DIST][1:]))
            k = k + (kap_prev - k) * np.exp(-rate * dt_prev / strain_k)
        k = np.where(moving | (wet & (strain_k > 0.0)), k, 1.0)
    return k, ((1.0 - lam) * k + lam) * aux[GZ]


def _minmod(a, b):
    return np.where(a * b <= 0.0, 0.0, np.where(np.abs(a) < np.abs(b), a, b))


def face_fluxes(q, kg, lam, aux, geom, wall, tanphi, h_dry, open_lo, open_hi, axis, muscl=False, held=None):
    """Fluxes on all faces normal to ``axis`` (1: x faces, shape (ny, nx+1); 0: y faces, (ny+1, nx)).

    ``muscl``: HLLC between two fluid cells takes minmod-limited face states of h, v_n and v_t (the outer
    neighbour replaced by the cell itself next to a wall or edge); ``held``: the faces held by static friction,
    given (a second Runge-Kutta stage) instead of decided from this state.
    Returns (F_h, F_n, F_t, F_lambda, closed, s w, held).
    """
    h = q[H]
    u, v = _velocities(q, h_dry)
    un, ut, gn = (u, v, aux[GX]) if axis == 1 else (v, u, aux[GY])
    rest = (u == 0.0) & (v == 0.0)
    fric = (1.0 - lam) * tanphi * aux[GZ]
    if muscl:
        # outer neighbours of each cell along the axis: the cell itself where that neighbour is a wall or outside
        inside = ~wall
        outer = {}
        for name, a in (("h", h), ("un", un), ("ut", ut)):
            outer[name + "_lo"] = _neighbour(a, inside, a, axis, -1)
            outer[name + "_hi"] = _neighbour(a, inside, a, axis, 1)
    fields = dict(h=h, un=un, ut=ut, lam=lam, kg=kg, gn=gn, fric=fric, rest=rest, inva=aux[INVA], inside=~wall)
    if muscl:
        fields.update(outer)

    def side(name, left):
        a = fields[name]
        pad = [(0, 0), (0, 0)]
        pad[axis] = (1, 1)
        ap = np.pad(a, pad)
        sl = [slice(None), slice(None)]
        sl[axis] = slice(0, a.shape[axis] + 1) if left else slice(1, a.shape[axis] + 2)
        return ap[tuple(sl)]

    L = {name: side(name, True) for name in fields}
    R = {name: side(name, False) for name in fields}
    inL, inR = L["inside"], R["inside"]
    n = inL.shape[axis]
    idx = np.arange(n).reshape((1, n) if axis == 1 else (n, 1))
    # ghost states: mirror, or a copy at an open edge where the flow leaves
    ugR = np.where(open_hi & (idx == n - 1) & (L["un"] > 0.0), L["un"], -L["un"])
    ugL = np.where(open_lo & (idx == 0) & (R["un"] < 0.0), R["un"], -R["un"])
    both = inL & inR
    onlyL = inL & ~inR
    onlyR = inR & ~inL
    hL, unL, utL = L["h"], L["un"], L["ut"]
    hR, unR, utR = R["h"], R["un"], R["ut"]
    if muscl:
        dh, du, dv = hR - hL, unR - unL, utR - utL
        hL = np.where(both, hL + 0.5 * _minmod(hL - L["h_lo"], dh), hL)
        unL = np.where(both, unL + 0.5 * _minmod(unL - L["un_lo"], du), unL)
        utL = np.where(both, utL + 0.5 * _minmod(utL - L["ut_lo"], dv), utL)
        hR = np.where(both, hR - 0.5 * _minmod(dh, R["h_hi"] - hR), hR)
        unR = np.where(both, unR - 0.5 * _minmod(du, R["un_hi"] - unR), unR)
        utR = np.where(both, utR - 0.5 * _minmod(dv, R["ut_hi"] - utR), utR)
    hL = np.where(onlyR, R["h"], hL)
    unL = np.where(onlyR, ugL, unL)
    utL = np.where(onlyR, R["ut"], utL)
    lamL = np.where(onlyR, R["lam"], L["lam"])
    kgL = np.where(onlyR, R["kg"], L["kg"])
    hR = np.where(onlyL, L["h"], hR)
    unR = np.where(onlyL, ugR, unR)
    utR = np.where(onlyL, L["ut"], utR)
    lamR = np.where(onlyL, L["lam"], R["lam"])
    kgR = np.where(onlyL, L["kg"], R["kg"])
    fh, fn, ft, fl, s = hllc(hL, unL, utL, lamL, kgL, hR, unR, utR, lamR, kgR, h_dry)

    if held is None:
        dist = geom[DIST]
        drive = 0.5 * (L["kg"] * L["h"] ** 2 - R["kg"] * R["h"] ** 2) + \
            0.5 * (L["gn"] * L["h"] + R["gn"] * R["h"]) * dist
        resist = 0.5 * (L["fric"] * L["h"] + R["fric"] * R["h"]) * dist
        held_both = (both & L["rest"] & R["rest"] & ((L["h"] > 0.0) | (R["h"] > 0.0)) & (np.abs(drive) <= resist)
                     & (resist > 0.0))
        one = both & (L["rest"] != R["rest"])
        held_left = one & L["rest"] & (L["h"] > h_dry) & (fh > 0.0) & (drive <= resist)
        held_right = one & R["rest"] & (R["h"] > h_dry) & (fh < 0.0) & (-drive <= resist)
        # a moving cell's margin on dry bed that neither its velocity nor its pressure and gravity carry forward
        held_right |= one & R["rest"] & (R["h"] <= h_dry) & (fh > 0.0) & (L["un"] <= 0.0) & (drive <= 0.0)
        held_left |= one & L["rest"] & (L["h"] <= h_dry) & (fh < 0.0) & (R["un"] >= 0.0) & (-drive <= 0.0)
        held = np.where(held_both, HELD_BOTH, np.where(held_left, HELD_LEFT,
                                                       np.where(held_right, HELD_RIGHT, NOT_HELD)))
    PL, PR = 0.5 * L["kg"] * L["h"] ** 2, 0.5 * R["kg"] * R["h"] ** 2
    # the larger product first, as the kernel does (faces.held_speed)
    s_held = np.sqrt(np.maximum(L["kg"] * L["h"], R["kg"] * R["h"]))
    # a moving side of a held face meets a wall: the flux of its mirror state
    with np.errstate(invalid="ignore", divide="ignore"):     # walls have kg = 0; their values are not used
        _, fwL, _, _, swL = hllc(L["h"], L["un"], L["ut"], L["lam"], L["kg"], L["h"], -L["un"], L["ut"], L["lam"],
                                 L["kg"], h_dry)
        _, fwR, _, _, swR = hllc(R["h"], -R["un"], R["ut"], R["lam"], R["kg"], R["h"], R["un"], R["ut"], R["lam"],
                                 R["kg"], h_dry)
    is_held = held != NOT_HELD
    fh = np.where(is_held, 0.0, fh)
    fn = np.where(held == HELD_RIGHT, fwL, np.where(held == HELD_LEFT, fwR, np.where(is_held, 0.5 * (PL + PR), fn)))
    ft = np.where(is_held, 0.0, ft)
    fl = np.where(is_held, 0.0, fl)
    # closed faces: walls and held faces, rigid contacts for the step, except a held face with dry bed on one
    # side (an open edge lets out what moves towards it)
    edge = (onlyL & open_hi & (idx == n - 1)) | (onlyR & open_lo & (idx == 0))
    contact = is_held & ((held != HELD_BOTH) | ((L["h"] > h_dry) & (R["h"] > h_dry)))
    wall_face = (onlyL | onlyR) & ~edge
    fc = np.where(contact | wall_face, 1.0, 0.0)
    fh, ft, fl = (np.where(wall_face, 0.0, a) for a in (fh, ft, fl))     # a wall carries no mass
    s = np.where(held == HELD_RIGHT, np.maximum(s_held, swL),
                 np.where(held == HELD_LEFT, np.maximum(s_held, swR), np.where(is_held, s_held, s)))
    none = ~inL & ~inR
    w = geom[LEN] * np.maximum(np.where(inL, L["inva"], 0.0), np.where(inR, R["inva"], 0.0))
    out = [np.where(none, 0.0, a) for a in (fh, fn, ft, fl, fc)]
    return (*out, np.where(none, 0.0, s * w), held)


def _balance(F, G, kg, hs, fx, fy, do_y):
    """Net outflow per cell of (h, h u, h v, h lambda) through its faces, times its length, and the pressure
    correction of faces of different lengths."""
    Lw, Le = fx[LEN][:, :-1], fx[LEN][:, 1:]
    P = 0.5 * kg * hs ** 2
    dh = Le * F[0][:, 1:] - Lw * F[0][:, :-1]
    dmx = Le * F[1][:, 1:] - Lw * F[1][:, :-1] - P * (Le - Lw)
    dmy = Le * F[2][:, 1:] - Lw * F[2][:, :-1]
    dl = Le * F[3][:, 1:] - Lw * F[3][:, :-1]
    if do_y:
        Ls, Ln = fy[LEN][:-1], fy[LEN][1:]
        dh = dh + Ln * G[0][1:] - Ls * G[0][:-1]
        dmy = dmy + Ln * G[1][1:] - Ls * G[1][:-1] - P * (Ln - Ls)
        dmx = dmx + Ln * G[2][1:] - Ls * G[2][:-1]
        dl = dl + Ln * G[3][1:] - Ls * G[3][:-1]
    return dh, dmx, dmy, dl


def _shear(lo, c, hi, band):
    """|hi - lo|, or 0 where the cell is slower than both neighbours in the direction they move, by more than the
    dead band: both bed-normal faces drag it along and transverse shear, a resistance, has no place
    (physics.md sec. 4, :func:`solver.sources.transverse_shear`)."""
    dragged = (((lo - c > band) & (hi - c > band) & (c >= -band)) | ((c - lo > band) & (c - hi > band) & (c <= band)))
    return np.where(dragged, 0.0, np.abs(hi - lo))


def _sources(h, mx, my, dt, qs, kap, lam, aux, fx, fy, wall, tanphi, sin_phi_int, visc, h_dry, curvature,
             transverse, do_y, F, G, turb=0.0):
    """Gravity along the bed, then transverse shear (gradients of the state ``qs``), basal Coulomb friction with
    the centripetal load as one impulse that never reverses the flow, the pore-fluid drag implicitly, and last
    no momentum into the faces that carry no mass (``F[4]``, ``G[4]`` of the fluxes)."""
    wet = h > h_dry
    mx = np.where(wet, mx + dt * aux[GX] * h, 0.0)
    my = np.where(wet, my + dt * aux[GY] * h, 0.0)

    def resist(m, f):
        return np.where(np.abs(m) <= f, 0.0, m - np.sign(m) * f)

    if transverse:
        h0 = qs[H]
        u0, v0 = _velocities(qs, h_dry)
        p0 = (1.0 - lam) * aux[GZ] * h0
        inside = ~wall
        band = DIV_TOL * (np.abs(u0) + np.abs(v0) + np.sqrt(aux[GZ] * h0))
        sfac = sin_phi_int * kap * h
        if do_y:
            grad = np.abs(_neighbour(p0, inside, p0, 0, 1) - _neighbour(p0, inside, p0, 0, -1)) / \
                (fy[DIST][:-1] + fy[DIST][1:])
            shear = _shear(_neighbour(u0, inside, u0, 0, -1), u0, _neighbour(u0, inside, u0, 0, 1), band)
            mx = np.where(wet & (shear > band), resist(mx, dt * sfac * grad), mx)
        grad = np.abs(_neighbour(p0, inside, p0, 1, 1) - _neighbour(p0, inside, p0, 1, -1)) / \
            (fx[DIST][:, :-1] + fx[DIST][:, 1:])
        shear = _shear(_neighbour(v0, inside, v0, 1, -1), v0, _neighbour(v0, inside, v0, 1, 1), band)
        my = np.where(wet & (shear > band), resist(my, dt * sfac * grad), my)

    # the reaction of walls and held faces first, so that friction resists only what they leave
    closed_w, closed_e = F[4][:, :-1] != 0.0, F[4][:, 1:] != 0.0
    mx = np.where(((mx > 0.0) & closed_e) | ((mx < 0.0) & closed_w), 0.0, mx)
    if do_y:
        closed_s, closed_n = G[4][:-1] != 0.0, G[4][1:] != 0.0
        my = np.where(((my > 0.0) & closed_n) | ((my < 0.0) & closed_s), 0.0, my)
    m = np.hypot(mx, my)
    hs = np.where(wet, h, 1.0)
    load = aux[GZ]
    if curvature:
        load = load + np.maximum(0.0, aux[CXX] * (mx / hs) ** 2 + 2.0 * aux[CXY] * (mx / hs) * (my / hs) +
                                 aux[CYY] * (my / hs) ** 2)
    res = (1.0 - lam) * load * h * tanphi
    m_c = m - dt * res
    mnew = m_c / (1.0 + dt * (visc + turb * np.maximum(m_c, 0.0)) / hs ** 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where((m > 0.0) & (mnew > 0.0), mnew / np.where(m > 0.0, m, 1.0), 0.0)
    mx = np.where(wet & (m > 0.0), mx * r, 0.0)
    my = np.where(wet & (m > 0.0), my * r, 0.0)
    return mx, my


def _signal(q, aux, h_dry, c_fac):
    """|v| + 2 sqrt(c_fac g_z h) of every cell (0 where dry): solver.sources.signal_speed."""
    u, v = _velocities(q, h_dry)
    hw = np.where(q[H] > h_dry, q[H], 0.0)
    return np.sqrt(u * u + v * v) + 2.0 * np.sqrt(c_fac * aux[GZ] * hw)


def _speed_limit(h, mx, my, sig, aux, dt, do_y, h_dry, own=None):
    """solver.sources.speed_limit: |m| / h held to the largest ``sig`` of the cell and its four neighbours (and
    ``own``, the cell's alone), plus |g_bed| dt."""
    ok = np.ones(sig.shape, bool)
    b = np.maximum(sig, np.maximum(_neighbour(sig, ok, sig, 1, 1), _neighbour(sig, ok, sig, 1, -1)))
    if do_y:
        b = np.maximum(b, np.maximum(_neighbour(sig, ok, sig, 0, 1), _neighbour(sig, ok, sig, 0, -1)))
    if own is not None:
        b = np.maximum(b, own)
    lim = (b + dt * np.hypot(aux[GX], aux[GY])) * h
    m = np.hypot(mx, my)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(m > lim, lim / np.where(m > 0.0, m, 1.0), 1.0)
    wet = h > h_dry
    return np.where(wet, mx * r, mx), np.where(wet, my * r, my)


def _clip(h, hl, h_tol):
    clip = (h < 0.0) & (h > -h_tol)
    return np.where(clip, 0.0, h), np.where(clip, 0.0, hl)


def _updated(q, wall, h, mx, my, hl, tracer):
    """A copy of q with the new h, h u, h v (and h lambda with the tracer) outside the walls."""
    qn = q.copy()
    qn[H], qn[HU], qn[HV] = np.where(wall, q[H], h), np.where(wall, q[HU], mx), np.where(wall, q[HV], my)
    if tracer:
        qn[HL] = np.where(wall, q[HL], hl)
    return qn


def step(q, aux, fx, fy, wall, lam, material_k, mode, tanphi, sin_phi_int, visc, h_dry, open_x, open_y,
         cfl=None, dt=None, curvature=True, transverse=True, tracer=False, kap_prev=None, strain_k=0.0,
         dt_prev=0.0, h_tol=0.0, details=False, turb=0.0):
    """One first-order fractional step.  Give ``dt``, or ``cfl`` to choose it; returns ``(q_new, dt)``, or
    with ``details`` ``(q_new, dt, rate, k_ap)``.

    ``material_k`` is the pair (k_act, k_pass); ``tracer``: advect h lambda (``q[HL]``); ``kap_prev``,
    ``strain_k``, ``dt_prev``: k relaxing with strain from the previous step's k; ``turb = g / xi``: the Voellmy
    turbulent resistance (0: none).
    """
    ny = q.shape[1]
    wall = np.asarray(wall, bool)
    kap, kg = coefficients(q, aux, wall, lam, material_k[0], material_k[1], mode, h_dry, fx, fy, kap_prev,
                           strain_k, dt_prev)
    F = face_fluxes(q, kg, lam, aux, fx, wall, tanphi, h_dry, open_x[0], open_x[1], axis=1)
    do_y = ny > 1
    rate = F[5].max()
    G = None
    if do_y:
        G = face_fluxes(q, kg, lam, aux, fy, wall, tanphi, h_dry, open_y[0], open_y[1], axis=0)
        rate = rate + G[5].max()
    if dt is None:
        dt = cfl / rate if rate > 0.0 else 0.0   # an all-dry grid: nothing moves
    c = dt * aux[INVA]
    dh, dmx, dmy, dl = _balance(F, G, kg, q[H], fx, fy, do_y)
    h, hl = _clip(q[H] - c * dh, q[HL] - c * dl, h_tol)
    mx, my = _sources(h, q[HU] - c * dmx, q[HV] - c * dmy, dt, q, kap, lam, aux, fx, fy, wall, tanphi,
                      sin_phi_int, visc, h_dry, curvature, transverse, do_y, F, G, turb)
    mx, my = _speed_limit(h, mx, my, _signal(q, aux, h_dry, max(1.0, material_k[1])), aux, dt, do_y, h_dry)
    qn = _updated(q, wall, h, mx, my, hl, tracer)
    return (qn, dt, rate, kap) if details else (qn, dt)


def step_muscl(q, aux, fx, fy, wall, lam, material_k, mode, tanphi, sin_phi_int, visc, h_dry, open_x, open_y,
               cfl=None, dt=None, curvature=True, transverse=True, tracer=False, kap_prev=None, strain_k=0.0,
               dt_prev=0.0, h_tol=0.0, turb=0.0):
    """One second-order step: MUSCL-minmod face states, Heun's two stages (the faces held at the start of the
    step stay held in the second), the sources after the second stage with the gradients of the first-stage
    state.  Arguments as :func:`step`; returns ``(q_new, dt, rate)``."""
    ny = q.shape[1]
    do_y = ny > 1
    wall = np.asarray(wall, bool)
    k_act, k_pass = material_k

    def fluxes(qq, kap_in, dt_relax, held=(None, None)):
        kap, kg = coefficients(qq, aux, wall, lam, k_act, k_pass, mode, h_dry, fx, fy, kap_in, strain_k, dt_relax)
        F = face_fluxes(qq, kg, lam, aux, fx, wall, tanphi, h_dry, open_x[0], open_x[1], 1, True, held[0])
        G = face_fluxes(qq, kg, lam, aux, fy, wall, tanphi, h_dry, open_y[0], open_y[1], 0, True, held[1]) \
            if do_y else None
        rate = F[5].max() + (G[5].max() if do_y else 0.0)
        return kap, kg, F, G, rate

    kap1, kg1, F, G, rate = fluxes(q, kap_prev, dt_prev)
    if dt is None:
        dt = cfl / rate if rate > 0.0 else 0.0   # an all-dry grid: nothing moves
    c = dt * aux[INVA]
    dh, dmx, dmy, dl = _balance(F, G, kg1, q[H], fx, fy, do_y)
    h, hl = _clip(q[H] - c * dh, q[HL] - c * dl, h_tol)
    wet = h > h_dry
    c_fac = max(1.0, k_pass)
    sig0 = _signal(q, aux, h_dry, c_fac)
    mx, my = _speed_limit(h, np.where(wet, q[HU] - c * dmx, 0.0), np.where(wet, q[HV] - c * dmy, 0.0), sig0, aux, dt,
                          do_y, h_dry)
    qs = _updated(q, wall, h, mx, my, hl, tracer)
    kap2, kg2, F2, G2, _ = fluxes(qs, kap1, 0.0, (F[6], G[6] if do_y else None))
    dh, dmx, dmy, dl = _balance(F2, G2, kg2, qs[H], fx, fy, do_y)
    h, hl = _clip(0.5 * q[H] + 0.5 * (qs[H] - c * dh), 0.5 * q[HL] + 0.5 * (qs[HL] - c * dl), h_tol)
    mx, my = _sources(h, 0.5 * q[HU] + 0.5 * (qs[HU] - c * dmx), 0.5 * q[HV] + 0.5 * (qs[HV] - c * dmy), dt, qs,
                      kap2, lam, aux, fx, fy, wall, tanphi, sin_phi_int, visc, h_dry, curvature, transverse, do_y,
                      F2, G2, turb)
    mx, my = _speed_limit(h, mx, my, _signal(qs, aux, h_dry, c_fac), aux, dt, do_y, h_dry, own=sig0)
    qn = _updated(q, wall, h, mx, my, hl, tracer)
    return qn, dt, rate
