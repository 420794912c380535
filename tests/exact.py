"""Exact solutions used as independent truth (see the verification notes; formulas re-derived there)."""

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
