"""Exact solutions used as independent truth by the tests and the work-precision study (formulas re-derived in the
verification notes; nothing here calls the solver).

Ritter's dam break on a dry frictionless bed, Mangeney et al. (2000) on a rough incline, the Savage-Hutter
parabolic cap, the exact star depth and wave speeds of a shallow-water Riemann problem (Toro 2001, ch. 5), and
the 1-D radial reference of a circular dam break (:func:`radial_dam_break`).
"""

import math

import numpy as np
from scipy.optimize import brentq

G = 9.81


def cell_average(f, x, dx, n=8):
    """Gauss-Legendre average of f over cells centred at x with width dx."""
    s, w = np.polynomial.legendre.leggauss(n)
    pts = x[:, None] + 0.5 * dx * s[None, :]
    return (f(pts) * w[None, :]).sum(axis=1) / 2.0


def ritter(x, t, x0, h0, gk):
    """Dam break on a dry frictionless bed; gk = K g_z."""
    c0 = math.sqrt(gk * h0)
    xi = (x - x0) / t
    return np.where(xi <= -c0, h0, np.where(xi < 2 * c0, (2 * c0 - xi) ** 2 / (9 * gk), 0.0))


def mangeney(x, t, x0, h0, theta_deg, delta_deg, K, g=G):
    """Mangeney et al. (2000): dam break on a rough incline (the Ritter solution in the accelerating frame)."""
    th = math.radians(theta_deg)
    gz = g * math.cos(th)
    m = g * math.sin(th) - gz * math.tan(math.radians(delta_deg))
    return ritter(x - 0.5 * m * t * t, t, x0, h0, K * gz)


def mangeney_front(t, h0, theta_deg, delta_deg, K, g=G):
    th = math.radians(theta_deg)
    gz = g * math.cos(th)
    m = g * math.sin(th) - gz * math.tan(math.radians(delta_deg))
    return 2 * math.sqrt(K * gz * h0) * t + 0.5 * m * t * t


def parabolic_cap(x, t, H, L, zeta_deg, delta_deg, K, g=G):
    """Savage-Hutter similarity solution of a parabolic cap released from rest on a plane."""
    z = math.radians(zeta_deg)
    a = g * math.sin(z) - g * math.cos(z) * math.tan(math.radians(delta_deg))
    beta = math.sqrt(4 * K * g * math.cos(z) * H / L ** 2)

    def tau(Gs):
        return (math.sqrt(Gs * (Gs - 1)) + math.acosh(math.sqrt(Gs))) / beta - t

    Gt = 1.0 if t == 0 else brentq(tau, 1.0, 1e6, xtol=1e-15, rtol=1e-15)
    xc = 0.5 * a * t * t
    return (H / Gt) * np.clip(1 - ((x - xc) / (L * Gt)) ** 2, 0.0, None)


def rel_l1(h, exact_avg):
    return float(np.abs(h - exact_avg).sum() / np.abs(exact_avg).sum())


def observed_orders(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


def star_depth(hL, uL, hR, uR, g=G):
    """Exact depth between the two waves of a shallow-water Riemann problem with two wet sides (Toro 2001, ch. 5):
    the root of f_L(h) + f_R(h) + u_R - u_L = 0, with the shock branch where h > h_K and the rarefaction branch
    elsewhere."""
    def f(h, hk):
        if h > hk:
            return (h - hk) * math.sqrt(0.5 * g * (h + hk) / (h * hk))
        return 2.0 * (math.sqrt(g * h) - math.sqrt(g * hk))
    return brentq(lambda h: f(h, hL) + f(h, hR) + uR - uL, 1e-300, 1e3 * max(hL, hR) + (uL - uR) ** 2 / g,
                  xtol=1e-300, rtol=1e-14)


def shock_speeds(hL, uL, hR, uR, g=G):
    """Exact speeds of the left and right waves' fastest edges (shock speed, or rarefaction head)."""
    hs = star_depth(hL, uL, hR, uR, g)
    sL = uL - math.sqrt(g * hL) * (math.sqrt(0.5 * (hs + hL) * hs / hL ** 2) if hs > hL else 1.0)
    sR = uR + math.sqrt(g * hR) * (math.sqrt(0.5 * (hs + hR) * hs / hR ** 2) if hs > hR else 1.0)
    return sL, sR


def radial_dam_break(h_in, r0, h_out, t_end, r_max, n=4000, g=G, cfl=0.4):
    """Reference depth of a circular dam break on a flat frictionless bed (shallow water): ``h_in`` inside
    ``r < r0``, ``h_out`` (0: dry) outside, at ``t_end``, from the 1-D radial equations

        (r h)_t + (r h u)_r = 0,    (r h u)_t + (r (h u^2 + g h^2 / 2))_r = g h^2 / 2,

    solved on ``n`` cells of ``[0, r_max]`` (a wall at the axis, an open edge outside) with MUSCL-minmod on (h, u),
    HLL fluxes with Toro's dry-front speeds and Heun's step.  The pressure source is the one that balances the
    face-area difference exactly, so a lake at rest stays at rest.  Returns ``(r, h)`` at the cell centres; with
    ``n = 4000`` it is second order at a cell 10-20 times finer than the 2-D grids it judges.
    """
    dr = r_max / n
    rf = np.arange(n + 1) * dr                       # faces
    rc = 0.5 * (rf[:-1] + rf[1:])
    h = np.where(rc < r0, h_in, h_out).astype(float)
    m = np.zeros(n)
    eps = 1e-12 * max(h_in, 1e-300)

    def minmod(a, b):
        return np.where(a * b > 0.0, np.sign(a) * np.minimum(np.abs(a), np.abs(b)), 0.0)

    def rhs(h, m):
        u = np.where(h > eps, m / np.where(h > eps, h, 1.0), 0.0)
        hp = np.concatenate([[h[0]], h, [h[-1]]])    # wall at the axis: mirror; open outside: extrapolate
        up = np.concatenate([[-u[0]], u, [u[-1]]])
        sh = minmod(hp[1:-1] - hp[:-2], hp[2:] - hp[1:-1])
        su = minmod(up[1:-1] - up[:-2], up[2:] - up[1:-1])
        hL = np.concatenate([[h[0] - 0.5 * sh[0]], h + 0.5 * sh])        # left state at each face
        uL = np.concatenate([[-(u[0] - 0.5 * su[0])], u + 0.5 * su])
        hR = np.concatenate([h - 0.5 * sh, [h[-1] + 0.5 * sh[-1]]])
        uR = np.concatenate([u - 0.5 * su, [u[-1] + 0.5 * su[-1]]])
        hL, hR = np.maximum(hL, 0.0), np.maximum(hR, 0.0)
        uL, uR = np.where(hL > eps, uL, 0.0), np.where(hR > eps, uR, 0.0)
        cL, cR = np.sqrt(g * hL), np.sqrt(g * hR)
        sL = np.where(hL > eps, np.where(hR > eps, np.minimum(uL - cL, uR - cR), uL - cL), uR - 2.0 * cR)
        sR = np.where(hR > eps, np.where(hL > eps, np.maximum(uL + cL, uR + cR), uR + cR), uL + 2.0 * cL)
        fL = np.array([hL * uL, hL * uL * uL + 0.5 * g * hL * hL])
        fR = np.array([hR * uR, hR * uR * uR + 0.5 * g * hR * hR])
        qL, qR = np.array([hL, hL * uL]), np.array([hR, hR * uR])
        den = np.where(sR - sL > 0.0, sR - sL, 1.0)
        hll = (sR * fL - sL * fR + sL * sR * (qR - qL)) / den
        F = np.where(sL >= 0.0, fL, np.where(sR <= 0.0, fR, hll))
        F[:, 0] = 0.0                                 # nothing crosses the axis
        vol = rc * dr
        dh = -(rf[1:] * F[0, 1:] - rf[:-1] * F[0, :-1]) / vol
        dm = -(rf[1:] * F[1, 1:] - rf[:-1] * F[1, :-1]) / vol + 0.5 * g * h * h * (rf[1:] - rf[:-1]) / vol
        smax = float(np.max(np.maximum(np.abs(sL), np.abs(sR))))
        return dh, dm, smax

    t = 0.0
    while t < t_end:
        dh, dm, smax = rhs(h, m)
        dt = min(cfl * dr / max(smax, 1e-300), t_end - t)
        h1, m1 = np.maximum(h + dt * dh, 0.0), m + dt * dm
        m1 = np.where(h1 > eps, m1, 0.0)
        dh1, dm1, _ = rhs(h1, m1)
        h = np.maximum(0.5 * (h + h1 + dt * dh1), 0.0)
        m = np.where(h > eps, 0.5 * (m + m1 + dt * dm1), 0.0)
        t += dt
    return rc, h
