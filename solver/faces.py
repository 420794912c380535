"""The flux through one face, pointwise: the static hold, HLLC between two fluid cells, walls and open edges.

Both the first-order row sweep (for the faces its vector pass leaves: walls, edges, faces between cells at rest)
and the second-order MUSCL passes (for every face) call :func:`face_flux`, so a face is treated the same way by
every scheme.
"""

import math

from numba import njit

from .riemann import face_is_held, hllc


@njit(inline="always", cache=True, error_model="numpy")
def minmod(a, b):
    """The smaller slope of the two if they have the same sign, else 0 (the MUSCL limiter)."""
    if a * b <= 0.0:
        return 0.0
    return a if abs(a) < abs(b) else b


@njit(inline="always", cache=True, error_model="numpy")
def face_flux(inL, hL, unL, utL, lamL, kgL, gnL, fricL, hLL, uLL, vLL,
              inR, hR, unR, utR, lamR, kgR, gnR, fricR, hRR, uRR, vRR,
              dist, open_lo, open_hi, second, reuse_held, was_held, h_dry):
    """Flux through one face in the face's normal (n) / tangential (t) frame.

    Each side is a fluid cell (``inL``, ``inR``) or a wall / the domain edge.  Between two fluid cells: the static
    Coulomb hold (decided from the state at the start of the step unless ``reuse_held``), else HLLC on the cell
    states (first order) or on minmod-limited MUSCL face states (``second``; ``hLL``.. and ``hRR``.. are the
    outer neighbours, equal to the cells themselves next to a wall or edge).  Next to a wall: the mirror state;
    at an open edge where the flow leaves: a copy of the cell (outflow only, nothing ever comes in).
    ``fric`` holds ``(1 - lambda) tan(phi_bed) g_z`` and ``gn`` the gravity along the face normal.
    Returns ``(F_h, F_n, F_t, F_lambda, F_jump, s_max, held)``.
    """
    if inL and inR:
        if reuse_held:
            hold = was_held
        else:
            hold = (unL == 0.0 and utL == 0.0 and unR == 0.0 and utR == 0.0 and (hL > 0.0 or hR > 0.0)
                    and face_is_held(hL, kgL, gnL, fricL, hR, kgR, gnR, fricR, dist))
        if hold:
            PL = 0.5 * kgL * hL * hL
            PR = 0.5 * kgR * hR * hR
            return 0.0, PL, 0.0, 0.0, PR - PL, math.sqrt(max(kgL * hL, kgR * hR)), True
        if second:
            dh = hR - hL
            du = unR - unL
            dv = utR - utL
            fh, fn, ft, fl, s = hllc(hL + 0.5 * minmod(hL - hLL, dh), unL + 0.5 * minmod(unL - uLL, du),
                                     utL + 0.5 * minmod(utL - vLL, dv), lamL, kgL,
                                     hR - 0.5 * minmod(dh, hRR - hR), unR - 0.5 * minmod(du, uRR - unR),
                                     utR - 0.5 * minmod(dv, vRR - utR), lamR, kgR, h_dry)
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
