r"""The pointwise physics of one cell: lateral stress, flux balance and source terms, each written once.

Every kernel that advances the debris-flow equations (the first-order row sweep of :mod:`solver.row_sweep`, the
second-order passes of :mod:`solver.muscl`) calls these functions; the loops own the stencils (which neighbours,
which distances, walls and edges) and these own the maths.  They take and return plain numbers, are inlined
(``inline="always"``) and contain selects only, so a loop that calls them still vectorises.  Section numbers
refer to ``physics.md``.

Lateral stress (sec. 3)
    :func:`lateral_stress_k` (the k switch by the sign of div v, with its dead band :func:`dead_band`),
    :func:`mobilised_k` (an option beyond the paper: k follows its target over a mobilisation strain),
    :func:`wave_coefficient` (``kappa g_z`` of the gravity-wave speed ``c = sqrt(kappa g_z h)``).

Flux balance (sec. 2)
    :func:`flux_difference` and :func:`normal_momentum_difference`: what flows out of a cell minus what flows in
    through its two faces along one direction, per unit time, with the pressure correction of a cell whose two
    faces differ in length.

Sources (sec. 4), applied after the conservative update as one fractional step
    :func:`gravity_along_bed` ``g_x h``; then the resistances, each an impulse that slows the flow and never
    reverses it: :func:`transverse_shear` ``h k_ap |d/dy[(1-lambda) g_z h]| sin(phi_int)``; the reaction of the
    faces that carry no mass, :func:`no_penetration`; then :func:`basal_coulomb`
    ``(1-lambda) (g_z + a_n) h tan(phi_bed)`` with the centripetal load
    :func:`centripetal_load` ``a_n = max(0, C_xx u^2 + 2 C_xy u v + C_yy v^2)`` and the pore-fluid drag
    :func:`pore_fluid_drag` ``2 v_f mu |v| / (rho h)`` and, for a Voellmy material, the turbulent resistance
    :func:`turbulent_drag` ``g |v|^2 / xi``, brought together by :func:`stopping_impulse`.

A term a scene does not need is not called: the loops test ``curvature``, ``transverse``, ``visc > 0``, ``turb > 0`` (a
run-wide constant, so the branch costs nothing per cell).
"""

import math

from numba import njit

from .state import DIV_TOL

_PURE = dict(inline="always", cache=True, error_model="numpy")


@njit(**_PURE)
def dead_band(u, v, gz, h):
    """``DIV_TOL (|u| + |v| + sqrt(g_z h))``: the velocity difference across a cell that counts as none.

    Without it round-off and the exponentially small tails of first-order waves flip k between its active and
    passive values (a factor of 4-7 in the pressure), and each flip launches a real pressure wave.
    """
    return DIV_TOL * (abs(u) + abs(v) + math.sqrt(gz * h))


@njit(**_PURE)
def lateral_stress_k(div, band, k_act, k_pass):
    """k_ap by the sign of the velocity divergence ``div`` (Iverson & Denlinger 2001): active where the flow
    extends, passive where it compresses, 1 inside the dead band ``band``."""
    return k_act if div > band else (k_pass if div < -band else 1.0)


@njit(**_PURE)
def mobilised_k(k_target, k_prev, strain_rate, dt_prev, strain_k):
    """``k_t + (k_prev - k_t) exp(-|div v| dt / strain_k)``: k relaxing towards its target as the material
    deforms, passive resistance being mobilised over a finite strain rather than at once."""
    return k_target + (k_prev - k_target) * math.exp(-strain_rate * dt_prev / strain_k)


@njit(**_PURE)
def wave_coefficient(k, lam, gz):
    """``kappa g_z = ((1 - lambda) k_ap + lambda) g_z``: the pore fluid carries an isotropic share lambda of the
    bed-normal load, the grains the rest with lateral stress k_ap."""
    return ((1.0 - lam) * k + lam) * gz


@njit(**_PURE)
def effective_normal_stress(lam, gz, h):
    """``(1 - lambda) g_z h``: the basal normal stress the grains carry, per unit density."""
    return (1.0 - lam) * gz * h


@njit(**_PURE)
def flux_difference(len_hi, flux_hi, len_lo, flux_lo):
    """``L_hi F_hi - L_lo F_lo``: net outflow through the two faces of a cell along one direction."""
    return len_hi * flux_hi - len_lo * flux_lo


@njit(**_PURE)
def normal_momentum_difference(len_hi, flux_hi, len_lo, flux_lo, pressure):
    """Net outflow of momentum normal to the two faces, ``L_hi F_hi - L_lo F_lo - P (L_hi - L_lo)``.

    The last term is the pressure ``P = kappa g_z h^2 / 2`` of the cell on the difference of its face lengths,
    which keeps a lake at rest on a mapped grid.
    """
    return len_hi * flux_hi - len_lo * flux_lo - pressure * (len_hi - len_lo)


@njit(**_PURE)
def gravity_along_bed(m, g, h, dt):
    """Momentum after the impulse of the along-bed gravity component ``g`` over dt."""
    return m + dt * g * h


@njit(**_PURE)
def resist(m, dt_force):
    """Impulse that reduces ``|m|`` by ``dt_force`` and never past zero."""
    return 0.0 if abs(m) <= dt_force else (m - dt_force if m > 0.0 else m + dt_force)


@njit(**_PURE)
def transverse_shear(m, dt, sin_phi_int, k, h, stress_gradient, c_lo, c, c_hi, band):
    """Momentum after transverse shear on bed-normal planes: ``h k_ap |d/dy[(1-lambda) g_z h]| sin(phi_int)``
    over dt, where the velocity difference across the cell ``c_hi - c_lo`` (``c``: the cell's own velocity,
    ``c_lo``/``c_hi``: its neighbours') exceeds the dead band and the cell is not dragged along by both.

    The paper's ``-sgn(du/dy)`` factor makes the term resist the shear of a flow that is faster where it is
    deeper; its magnitude is applied as a resistance, so that it can stop the flow but never drive it.
    The sign of du/dy is that of a cell sheared one way across it.  A streak slower than both its neighbours
    in the direction they move (a minimum of the speed along their motion, a resting streak between moving
    ones included) is sheared the other way on its two bed-normal faces: both stresses drag it along, the
    paper's form has no sign, and a resistance has no place, so the term is left out.  The central difference
    alone saw the full resistance there, and on a rough 35 deg plane held alternate rows at rest (the grid's
    odd-even mode, ``docs/benchmarks.md``).  A streak faster than both (both faces drag it back) keeps the
    resistance, as before.  The dead band keeps round-off from deciding what is a minimum, and which way a
    resting cell moves: its own velocity is compared with -band and +band, not 0, so that a rounding residue of
    either sign (hu ~ 1e-19 in a cell leaving rest) is at rest.
    """
    dragged = ((((c_lo - c) > band) & ((c_hi - c) > band) & (c >= -band))
               | (((c - c_lo) > band) & ((c - c_hi) > band) & (c <= band)))
    force = dt * sin_phi_int * k * h
    return resist(m, force * stress_gradient if (abs(c_hi - c_lo) > band) & (not dragged) else 0.0)


@njit(**_PURE)
def centripetal_load(gz, cxx, cyy, cxy, u, v):
    """Bed-normal load ``g_z + a_n`` with ``a_n = max(0, C_xx u^2 + 2 C_xy u v + C_yy v^2)``, the normal
    curvature of the bed along the flow times |v|^2: a concave bend presses the flow onto the bed, a convex one
    never makes the load negative.  The twist ``C_xy`` matters wherever the flow is not aligned with a grid axis:
    down a gully running diagonally across the grid, C_xx and C_yy both hold the gully's cross-curvature, which
    the flow along its floor does not feel, and ``2 C_xy u v`` cancels it."""
    return gz + max(0.0, cxx * u * u + 2.0 * cxy * u * v + cyy * v * v)


@njit(**_PURE)
def basal_coulomb(lam, load, h, tan_phi_bed):
    """Basal Coulomb resistance ``(1 - lambda) load h tan(phi_bed)``, reduced by the pore pressure."""
    return (1.0 - lam) * load * h * tan_phi_bed


@njit(**_PURE)
def pore_fluid_drag(visc, h):
    """Rate ``2 v_f mu / (rho h^2)`` (1/s) at which the pore-fluid viscous resistance ``2 v_f mu |v| / (rho h)``
    slows the flow; ``visc = 2 v_f mu / rho``.  Linear in the speed, so it is applied implicitly
    (:func:`stopping_impulse`): in a thin film it is stiff (``dt visc / h^2 >> 1``), and an explicit impulse would
    stop a film that should slide at its terminal speed."""
    return visc / (h * h)


@njit(**_PURE)
def turbulent_drag(turb, h):
    """Coefficient ``g / (xi h^2)`` (1/m^2) of the Voellmy turbulent resistance ``g |v|^2 / xi`` per unit
    density and area, ``turb = g / xi``: the resistance is this times ``|m|^2`` with ``m = h |v|``.  Quadratic in
    the speed, so it is applied implicitly (:func:`stopping_impulse`): ``dm/dt = -b m^2`` has the exact solution
    ``m / (1 + b m dt)``, which never reverses the flow however stiff a thin film makes it."""
    return turb / (h * h)


@njit(**_PURE)
def stopping_impulse(mx, my, m, dt, resistance, drag, quad):
    """Momentum ``(mx, my)`` of magnitude ``m`` after the resistance (per unit area, along the velocity) acting
    over dt, then a linear drag of rate ``drag`` (1/s) and a quadratic one ``quad |m|^2``:
    ``m_c = |m| - dt resistance``, ``|m|' = m_c / (1 + dt (drag + quad m_c))`` and 0 if ``m_c <= 0``.
    Each part alone is exact for its own term held over dt (the Coulomb impulse, the linear decay to first order,
    the quadratic one exactly); together they are a first-order split.  The speed falls and stops at zero, never
    reversing.  Returns ``(mx, my)``; a cell at rest stays at rest."""
    m_c = m - dt * resistance
    m_new = m_c / (1.0 + dt * (drag + quad * max(m_c, 0.0)))
    r = m_new / (m if m > 0.0 else 1.0)
    moving = m > 0.0
    return ((mx * r if m_new > 0.0 else 0.0) if moving else mx,
            (my * r if m_new > 0.0 else 0.0) if moving else my)


@njit(**_PURE)
def signal_speed(u, v, gz, h, c_fac):
    """``|v| + 2 sqrt(c_fac g_z h)``: the fastest any material that the cell's state releases can move (its
    dry-front speed, the Riemann invariant |v| + 2c, with ``c_fac = max(1, k_pass)`` bounding κ = (1 - λ) k + λ);
    0 for a dry cell (u = v = h = 0 passed)."""
    return math.sqrt(u * u + v * v) + 2.0 * math.sqrt(c_fac * gz * h)


@njit(**_PURE)
def speed_limit(mx, my, h, bound):
    """Momentum with the speed ``|m| / h`` held to ``bound``.

    After a first-order Godunov step a cell's velocity is a mass-weighted mean of the velocities in the Riemann
    fans at its faces, and no material in a fan moves faster than the states' dry-front speeds |v| + 2c
    (:func:`signal_speed`); gravity along the bed adds at most ``|g_bed| dt``; every other source is a
    resistance.  So ``bound = max over the cell and its four neighbours of |v| + 2c, plus |g_bed| dt`` is a
    property of the exact scheme (on a uniform grid; a bed-fitted DEM grid bends it a little).  A cell above it
    carries momentum that no wave brought: a film next to held resting material, pushed by the material's pressure
    (a face held by friction transmits it) to 10^2-10^3 m/s at depths of 1-3 h_dry.  Cells that obey the bound are
    untouched."""
    m = math.sqrt(mx * mx + my * my)
    lim = bound * h
    r = lim / m if m > lim else 1.0
    return mx * r, my * r


@njit(**_PURE)
def no_penetration(mx, my, closed_w, closed_e, closed_s, closed_n):
    """Momentum with its components into faces that carry no mass removed (``closed_*`` non-zero: a wall or a
    face held by static friction, :mod:`solver.faces`).

    Such a face is a rigid contact: it supplies whatever normal reaction keeps the material from entering it.
    Without this a cell pressed against a wall or against held resting material on a slope steeper than phi_bed
    keeps a velocity into the face, of order ``(g_x - mu g_z) dx / c``, at which the mirror state's impact pressure
    balances the excess of gravity over friction: no mass moves, but the cell never comes to rest.

    It comes before the basal friction: a wall's reaction is a constraint, and Coulomb friction resists only the
    drive the contact leaves.  Applied after, friction would be spent along the push into the wall, and a cell held
    against a barrier on a slope steeper than phi_bed would slide sideways under any lateral pressure gradient,
    however small (the reservoir beside the slot of the narrow-gate flume drained that way)."""
    mx = 0.0 if (mx > 0.0 and closed_e != 0.0) or (mx < 0.0 and closed_w != 0.0) else mx
    my = 0.0 if (my > 0.0 and closed_n != 0.0) or (my < 0.0 and closed_s != 0.0) else my
    return mx, my
