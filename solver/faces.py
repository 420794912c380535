"""The flux through one face, pointwise: the static hold, HLLC between two fluid cells, walls and open edges.

Both the first-order row sweep and the second-order MUSCL passes run a vector pass in select form over the
ordinary faces (HLLC between two fluid cells, :func:`solver.riemann.hllc_select`) and call :func:`face_flux` for
the faces it leaves (walls, edges, faces that touch a cell at rest or are held), so a face is treated the same
way by every scheme; the hold decision is written once (:func:`rest_hold_of`, :func:`one_side_hold`, brought
together by :func:`select_hold`, in select form, so that the vector passes decide with it too), and so is the
held flux (:func:`held_flux`, from :func:`mean_pressure`, :func:`held_speed` and :func:`is_contact`).

The static hold (``physics.md`` sec. 6, extended here to every face that touches resting material)
    HLLC knows the pressure jump across a face but not the gravity along the bed or the Coulomb resistance, which
    the source step applies afterwards; between a deep resting cell and a thin or moving one it therefore sends
    mass out of the resting cell (a dam break), even where friction holds that cell in place, and a deposit on a
    slope creeps uphill at its margins.  So a face is *held* where resting material would be driven across it by
    no more than the Coulomb resistance can take (:func:`solver.riemann.face_is_held`, the balance of the column
    between the two cell centres):

    * both cells at rest (``HELD_BOTH``): no mass crosses; both feel the mean of their pressures (:func:`held_flux`);
    * one cell at rest and wet, the other moving, and HLLC would carry mass *out of* the resting cell
      (``HELD_LEFT`` / ``HELD_RIGHT``, the resting side): the face is a wall for the moving side (the mirror
      state, so that a film running into a deposit is stopped against it and accretes) and both sides feel that
      wall stress.  Mass flowing *into* resting material is never held back;
    * a moving cell next to dry bed whose velocity does not point at the face, where HLLC would still send mass
      across (the rarefaction fan of a dry front, ``u_n - 2c < 0``) but the pressure push ``kappa g_z h / dist``
      does not exceed the gravity against it: the margin of a flow cannot climb a slope its own weight holds it
      below.  Friction is not counted here: a sliding cell spends it along its velocity.  Without this a rear
      margin fed from the side of a passing flow climbed 2-3 cells up a 31.4 deg slope, where the exact fan
      travels ``2 kappa h cos(theta) / (sin(theta) + mu cos(theta))``, a few millimetres.

    Every held face between wet cells is a rigid contact for the step (``closed``): the cells beside it lose their
    momentum into it (:func:`solver.sources.no_penetration`), so a resting cell held on every side by resting
    material stays at rest.  Dry bed is no contact: a held face between a resting cell and a dry one stays open
    to momentum, else a cell that a front has just wetted (at rest at the start of its first wet step) could
    never be pushed on, and the front stalled (a sliding slab lost 3 % of its run).
    Each face checks its own 1-D column balance between two cell centres, while the source step weighs the cell's
    centred pressure gradient, x and y together, against the cell's own friction; without the contact a cell all
    of whose faces held could still be set moving (by the vector sum of its x and y drives, up to sqrt(2) times
    the friction on a diagonal, or by a deeper neighbour whose column friction is larger than its own), and a
    resting axisymmetric sand deposit flickered at speeds below 1e-3 m/s for as long as it ran, so that no rest
    rule ever fired.

    This is the discrete analogue of the hydrostatic reconstruction of Audusse et al. (2004) with a Coulomb
    threshold (Mangeney-Castelnau et al. 2003; D-Claw decides the same inside its Riemann solver, George &
    Iverson 2014): a state at rest that friction can hold is a fixed point of the scheme, bit for bit.
"""

import math

from numba import njit

from .riemann import face_balance, face_is_held, hllc
from .state import HELD_BOTH, HELD_LEFT, HELD_RIGHT, NOT_HELD


@njit(inline="always", cache=True, error_model="numpy")
def minmod(a, b):
    """The smaller slope of the two if they have the same sign, else 0 (the MUSCL limiter)."""
    if a * b <= 0.0:
        return 0.0
    return a if abs(a) < abs(b) else b


@njit(inline="always", cache=True, error_model="numpy")
def mc(a, b):
    """The monotonised central slope: the smallest of 2a, 2b and (a + b)/2 if a and b have the same sign, else 0
    (van Leer 1977)."""
    if a * b <= 0.0:
        return 0.0
    c = 0.5 * (a + b)
    m = min(2.0 * abs(a), 2.0 * abs(b), abs(c))
    return m if c > 0.0 else -m


@njit(inline="always", cache=True, error_model="numpy")
def limited(a, b, sharp):
    """The limited slope of a cell from its two one-sided differences: MC if ``sharp``, else minmod."""
    return mc(a, b) if sharp else minmod(a, b)


@njit(inline="always", cache=True, error_model="numpy")
def hancock(h, un, ut, sh, su, sv, kg, nu):
    """The cell's state advanced half a step by the primitive 1-D equations along the normal (``nu = dt / (2
    dx)``, slopes ``sh, su, sv``),

        h* = h - nu (u_n dh + h du_n),   u_n* = u_n - nu (u_n du_n + kappa g_z dh),   u_t* = u_t - nu u_n du_t,

    or the cell's own state where ``h* - |dh|/2``, the lower of its two face depths, would be negative (a dry
    front)."""
    ph = h - nu * (un * sh + h * su)
    if ph >= 0.5 * abs(sh):
        return ph, un - nu * (un * su + kg * sh), ut - nu * un * sv
    return h, un, ut


@njit(inline="always", cache=True, error_model="numpy")
def cell_face_states(hW, uW, vW, h, un, ut, hE, uE, vE, kg, nu):
    """The MUSCL states ``(h, u_n, u_t)`` of one cell at its low face, then at its high face, from its neighbours
    below (W) and above (E) along the normal (the cell itself standing in for one beyond a wall or edge): its
    slopes limited by minmod, or with ``nu = dt / (2 dx) > 0`` (``dx`` the cell's own width) by MC and the cell
    advanced half a step (:func:`hancock`), the states being the cell's ``-+`` half its slopes."""
    sharp = nu > 0.0
    sh = limited(h - hW, hE - h, sharp)
    su = limited(un - uW, uE - un, sharp)
    sv = limited(ut - vW, vE - ut, sharp)
    hs, us, vs = h, un, ut
    if sharp:
        hs, us, vs = hancock(h, un, ut, sh, su, sv, kg, nu)
    return hs - 0.5 * sh, us - 0.5 * su, vs - 0.5 * sv, hs + 0.5 * sh, us + 0.5 * su, vs + 0.5 * sv


@njit(inline="always", cache=True, error_model="numpy")
def face_states(hLL, uLL, vLL, hL, unL, utL, kgL, hR, unR, utR, kgR, hRR, uRR, vRR, nuL, nuR):
    """The MUSCL states ``(h, u_n, u_t)`` on either side of the face between cells L and R (their outer
    neighbours LL and RR, or the cells themselves next to a wall or edge), each cell's by
    :func:`cell_face_states` with its own ``nu``: ``(h, u_n, u_t)`` of L's right face, then of R's left face."""
    _, _, _, hLf, uLf, vLf = cell_face_states(hLL, uLL, vLL, hL, unL, utL, hR, unR, utR, kgL, nuL)
    hRf, uRf, vRf, _, _, _ = cell_face_states(hL, unL, utL, hR, unR, utR, hRR, uRR, vRR, kgR, nuR)
    return hLf, uLf, vLf, hRf, uRf, vRf


@njit(inline="always", cache=True, error_model="numpy")
def rest_hold(hL, kgL, gnL, fricL, hR, kgR, gnR, fricR, dist):
    """The hold of a face between two cells at rest: ``HELD_BOTH`` where there is mass and friction holds it
    (:func:`solver.riemann.face_is_held`), else ``NOT_HELD``."""
    drive, resist = face_balance(hL, kgL, gnL, fricL, hR, kgR, gnR, fricR, dist)
    return rest_hold_of(hL, hR, drive, resist)


@njit(inline="always", cache=True, error_model="numpy")
def rest_hold_of(hL, hR, drive, resist):
    """:func:`rest_hold` from the column balance ``(drive, resist)``."""
    return HELD_BOTH if ((hL > 0.0) | (hR > 0.0)) & face_is_held(drive, resist) else NOT_HELD


@njit(inline="always", cache=True, error_model="numpy")
def one_side_hold(restL, restR, hL, unL, hR, unR, fh, drive, resist, h_dry):
    """The hold of a face with one side at rest, from the mass flux ``fh`` the face would carry and the column
    balance ``(drive, resist)`` of :func:`solver.riemann.face_balance`: the resting side is held where the flux
    would drain it by less force than friction can resist, and a moving margin on dry bed where neither its
    velocity nor its pressure and gravity carry it forward."""
    # in select form (no short-circuit), so that the vector pass of solver.muscl can use it
    right = (restR & (hR > h_dry) & (fh < 0.0) & (-drive <= resist)
             | restR & (hR <= h_dry) & (fh > 0.0) & (unL <= 0.0) & (drive <= 0.0))
    left = (restL & (hL > h_dry) & (fh > 0.0) & (drive <= resist)
            | restL & (hL <= h_dry) & (fh < 0.0) & (unR >= 0.0) & (-drive <= 0.0))
    return HELD_RIGHT if right else (HELD_LEFT if left else NOT_HELD)


@njit(inline="always", cache=True, error_model="numpy")
def select_hold(restL, restR, hL, unL, hR, unR, fh, drive, resist, h_dry):
    """The hold that :func:`face_flux` decides for a face between two fluid cells at the start of a step, in
    select form for the vector passes (the row sweep's and :mod:`solver.muscl`'s): :func:`rest_hold_of` where
    both sides rest, :func:`one_side_hold` where one does (``fh``: the face's HLLC mass flux), else
    ``NOT_HELD``."""
    both = rest_hold_of(hL, hR, drive, resist)
    one = one_side_hold(restL, restR, hL, unL, hR, unR, fh, drive, resist, h_dry)
    return both if (restL & restR) else (one if restL != restR else NOT_HELD)


@njit(inline="always", cache=True, error_model="numpy")
def face_hold(hL, unL, utL, lamL, kgL, gnL, fricL, hR, unR, utR, lamR, kgR, gnR, fricR, dist, h_dry):
    """The hold of a face between two fluid cells as the first-order step decides it from the cell states
    (arguments as :func:`face_flux`; walls and edges are never held), without the face's flux where it is not
    needed: a face between two moving cells is never held, and only one with a side at rest needs the HLLC mass
    flux."""
    restL = unL == 0.0 and utL == 0.0
    restR = unR == 0.0 and utR == 0.0
    if restL and restR:
        return rest_hold(hL, kgL, gnL, fricL, hR, kgR, gnR, fricR, dist)
    if not (restL or restR):
        return NOT_HELD
    fh = hllc(hL, unL, utL, lamL, kgL, hR, unR, utR, lamR, kgR, h_dry)[0]
    drive, resist = face_balance(hL, kgL, gnL, fricL, hR, kgR, gnR, fricR, dist)
    return one_side_hold(restL, restR, hL, unL, hR, unR, fh, drive, resist, h_dry)


@njit(inline="always", cache=True, error_model="numpy")
def mean_pressure(hL, kgL, hR, kgR):
    """``(P_L + P_R) / 2`` with ``P = kappa g_z h^2 / 2``: the normal stress through a face held between two
    resting cells (:func:`held_flux`)."""
    return 0.25 * (kgL * hL * hL + kgR * hR * hR)


@njit(inline="always", cache=True, error_model="numpy")
def held_speed(hL, kgL, hR, kgR):
    """``sqrt(max(kappa g_z h))`` of the two sides: the wave speed a held face reports for the time step."""
    return math.sqrt(max(kgL * hL, kgR * hR))


@njit(inline="always", cache=True, error_model="numpy")
def is_contact(hold, hL, hR, h_dry):
    """Whether a held face is a rigid contact for the step (``closed``, :func:`solver.sources.no_penetration`):
    every face held with one side moving, and a face held between resting cells where both are wet (dry bed is
    no contact: a front cell at rest is pushed on by the flow behind it)."""
    return (hold != HELD_BOTH) | ((hL > h_dry) & (hR > h_dry))


@njit(inline="always", cache=True, error_model="numpy")
def held_flux(kind, hL, unL, utL, lamL, kgL, hR, unR, utR, lamR, kgR, h_dry):
    """Flux of a held face (``kind`` one of the ``HELD_*``): no mass crosses, and both sides feel the same normal
    stress, so that resting material leans on its neighbours (a pile on a slope steeper than phi_bed is held by
    the pressure gradient, not by the bed alone):

    * between two resting cells the mean of their pressures ``P = kappa g_z h^2 / 2``, whose difference across
      a cell is the centred gradient ``(P_{i+1} - P_{i-1}) / 2``;
    * with one side moving, the stress that side exerts on a wall (its mirror-state flux, pressure and impact),
      which is all the resting side can lean on: against a thin film, next to nothing.

    Returns ``(F_h, F_n, F_t, F_lambda, s_max)``."""
    s = held_speed(hL, kgL, hR, kgR)
    if kind == HELD_RIGHT:          # left side moving: it meets a wall
        _, fw, _, _, sw = hllc(hL, unL, utL, lamL, kgL, hL, -unL, utL, lamL, kgL, h_dry)
        return 0.0, fw, 0.0, 0.0, max(s, sw)
    if kind == HELD_LEFT:           # right side moving
        _, fw, _, _, sw = hllc(hR, -unR, utR, lamR, kgR, hR, unR, utR, lamR, kgR, h_dry)
        return 0.0, fw, 0.0, 0.0, max(s, sw)
    return 0.0, mean_pressure(hL, kgL, hR, kgR), 0.0, 0.0, s


@njit(inline="always", cache=True, error_model="numpy")
def fluid_face_flux(hL, unL, utL, lamL, kgL, gnL, fricL, hR, unR, utR, lamR, kgR, gnR, fricR,
                    hLf, uLf, vLf, hRf, uRf, vRf, dist, reuse_held, was_held, h_dry):
    """:func:`face_flux` between two fluid cells, given the states at the face (``hLf, uLf, vLf`` of the left
    cell, ``hRf, uRf, vRf`` of the right one): the MUSCL states at second order, the cells' own at first order.
    The hold and the held flux read the cells' own states.  Returns as :func:`face_flux`."""
    restL = unL == 0.0 and utL == 0.0
    restR = unR == 0.0 and utR == 0.0
    if reuse_held:
        hold = was_held
    elif restL and restR:
        hold = rest_hold(hL, kgL, gnL, fricL, hR, kgR, gnR, fricR, dist)
    else:
        hold = NOT_HELD
    if hold != NOT_HELD:
        fh, fn, ft, fl, s = held_flux(hold, hL, unL, utL, lamL, kgL, hR, unR, utR, lamR, kgR, h_dry)
        return fh, fn, ft, fl, 1.0 if is_contact(hold, hL, hR, h_dry) else 0.0, s, hold
    fh, fn, ft, fl, s = hllc(hLf, uLf, vLf, lamL, kgL, hRf, uRf, vRf, lamR, kgR, h_dry)
    if not reuse_held and restL != restR:
        drive, resist = face_balance(hL, kgL, gnL, fricL, hR, kgR, gnR, fricR, dist)
        hold = one_side_hold(restL, restR, hL, unL, hR, unR, fh, drive, resist, h_dry)
        if hold != NOT_HELD:
            fh, fn, ft, fl, s = held_flux(hold, hL, unL, utL, lamL, kgL, hR, unR, utR, lamR, kgR, h_dry)
            return fh, fn, ft, fl, 1.0, s, hold
    return fh, fn, ft, fl, 0.0, s, NOT_HELD


@njit(inline="always", cache=True, error_model="numpy")
def face_flux(inL, hL, unL, utL, lamL, kgL, gnL, fricL, hLL, uLL, vLL,
              inR, hR, unR, utR, lamR, kgR, gnR, fricR, hRR, uRR, vRR,
              dist, open_lo, open_hi, second, reuse_held, was_held, h_dry, nu):
    """Flux through one face in the face's normal (n) / tangential (t) frame.

    Each side is a fluid cell (``inL``, ``inR``) or a wall / the domain edge.  Between two fluid cells: the static
    hold (decided from the state at the start of the step, or ``was_held`` if ``reuse_held``), else HLLC on the
    cell states (first order) or on minmod-limited MUSCL face states (``second``; ``hLL``.. and ``hRR``.. are the
    outer neighbours, equal to the cells themselves next to a wall or edge).  Next to a wall: the mirror state;
    at an open edge where the flow leaves: a copy of the cell (outflow only, nothing ever comes in).
    ``fric`` holds ``(1 - lambda) tan(phi_bed) g_z`` and ``gn`` the gravity along the face normal.
    ``nu = (nu_L, nu_R) > 0`` (second order only; a pair, since numba cannot inline a call of more than 30
    arguments): MUSCL-Hancock face states, each cell's reconstruction, limited by the monotonised central limiter
    (:func:`mc`, sharper than minmod and still no face depth below the smaller neighbour), advanced half a step by
    the primitive form of the 1-D equations along the normal (:func:`hancock`, ``nu = dt / (2 dx)`` with the
    cell's own width dx), the face states being the advanced state ``+- dh/2`` and so on; a cell whose advanced
    depth would be negative at either of its faces keeps its limited states unadvanced (a dry front).  Sources
    are left to the source step.
    Returns ``(F_h, F_n, F_t, F_lambda, closed, s_max, held)``: ``closed`` is 1 where the face carries no mass
    (a wall or a held face; see :func:`solver.sources.no_penetration`) and ``held``
    one of ``NOT_HELD``, ``HELD_*``.
    """
    if inL and inR:
        hLf, uLf, vLf, hRf, uRf, vRf = hL, unL, utL, hR, unR, utR
        if second:
            hLf, uLf, vLf, hRf, uRf, vRf = face_states(hLL, uLL, vLL, hL, unL, utL, kgL,
                                                       hR, unR, utR, kgR, hRR, uRR, vRR, nu[0], nu[1])
        return fluid_face_flux(hL, unL, utL, lamL, kgL, gnL, fricL, hR, unR, utR, lamR, kgR, gnR, fricR,
                               hLf, uLf, vLf, hRf, uRf, vRf, dist, reuse_held, was_held, h_dry)
    # an open edge is never closed: what moves towards it leaves.  A wall carries no mass: the mirror state's
    # mass flux is zero only to round-off (HLLC's star depth of two equal states), and what crossed a wall would be
    # lost, the wall keeping its state
    if inL:
        ug = unL if open_hi and unL > 0.0 else -unL
        fh, fn, ft, fl, s = hllc(hL, unL, utL, lamL, kgL, hL, ug, utL, lamL, kgL, h_dry)
        if open_hi:
            return fh, fn, ft, fl, 0.0, s, NOT_HELD
        return 0.0, fn, 0.0, 0.0, 1.0, s, NOT_HELD
    ug = unR if open_lo and unR < 0.0 else -unR
    fh, fn, ft, fl, s = hllc(hR, ug, utR, lamR, kgR, hR, unR, utR, lamR, kgR, h_dry)
    if open_lo:
        return fh, fn, ft, fl, 0.0, s, NOT_HELD
    return 0.0, fn, 0.0, 0.0, 1.0, s, NOT_HELD
