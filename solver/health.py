"""A run's health: the checks every step of :func:`solver.simulate` passes, and the error that ends a run that fails
one.

A study of thousands of members is not watched, so a member must either give a physically valid answer or say
precisely why not.  After every step the active box is scanned (one pass, threaded, a few per cent of a step) for

* **finite state**: every conserved variable of every cell finite;
* **positivity**: no depth below zero (the scheme clips round-off below ``-h_tol`` and counts it);
* **a physical speed**: no cell deeper than ``h_dry`` faster than ``V + g t`` (:func:`speed_bound`, ``t`` the
  time since release);

and the step itself must be finite and no shorter than :func:`step_floor` (unless it lands on a time asked for).
At the end the volume balance ``|V0 + V_dilated - V - V_out| / V0`` must hold to :data:`MASS_TOLERANCE`.  A failed
check raises :class:`InstabilityError` naming the check, the step, the time and the cell.

The speed bounds
----------------
No material point of the exact equations moves faster than it could by starting at the release's dry-front speed
and falling freely down the whole scene.  On a flat bed a dam break's front moves at the dry-front speed
``2 c0`` with ``c0 = sqrt(k g h0)`` (Ritter), the fastest any point of a released column reaches from its pressure;
gravity along the bed adds at most free fall, ``v^2 <= v0^2 + 2 g dz``, over the scene's whole drop ``dz`` (map
elevation range of the valid cells); friction, drag, walls and curvature take energy away or turn the flow without
speeding it up.  So ``|v| <= V = |v_0|_max + 2 sqrt(k_max g h0_max) + sqrt(2 g dz)`` (the sum bounds the square root
of the sum of squares, which leaves room for the pressure work a thinning front takes from the flow behind it),
with ``k_max = max(1, k_pass)`` the largest earth-pressure factor of the wave speed and ``g`` gravity's full
magnitude.  Known limit: a pile that deepens far beyond its release depth on converging terrain (a pit) can in
principle send out a wave faster than its release's; the bound does not count that energy, which came from the
drop.

``V`` is a bound on material points, and an Eulerian scheme does not keep its material points in place.  In a sheet
sliding down a slope steeper than its friction every point moves at ``a t``, and the scheme keeps that velocity
exactly (it mixes equal velocities), but its numerical diffusion smears the sheet's tail upstream of where its
material is: a tail cell still holds mass, moving at ``a t``, after the sheet has physically left, and ``a t``
grows past ``V`` while the mass in the cell decays geometrically.  The property tests found it at 17 % over ``V``
at 0.13 % of the release depth on a 4-cell, 2.4 m slope at t = 1.5 s; the stress study's bare 50-degree plane
reached 47.7 m/s at 5e-12 m against V = 48.3 m/s.  No tolerance on ``V`` holds for every grid, so ``V`` is recorded
(``Result.speed_bound``, the store's ``speed_bound`` beside ``peak_speed``), not enforced.

What the scheme does keep is the kinematic bound ``V + g t``: gravity adds at most ``g dt`` a step, and the speed
limit of :func:`solver.sources.speed_limit` holds every cell to its neighbours' dry-front speeds plus that.  Its
failure is an instability (the thin-film velocities of 1e2-1e13 m/s this module was written to catch).  It does
not catch a step that is too long for its source (a resting film's 20 s step gave it ``a t`` = 180 m/s on a scene
whose ``V`` is 11 m/s: kinematically possible, not where it stood): that was fixed by the step's cap
(:func:`solver.steppers.fall_limit`), and ``peak_speed`` against ``speed_bound`` shows it where it recurs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .state import H, HU, HV

MASS_TOLERANCE = 1e-9      # relative; the balance is round-off, 1e-14-1e-12 per run in the tests
STEP_FLOOR = 1e-3          # a step below this fraction of the bound's CFL step has a signal speed 1000x physical


class InstabilityError(FloatingPointError):
    """A run failed a health check: ``check`` (what failed), ``step``, ``time`` (s), ``cell`` ((j, i) or None),
    ``x``, ``y`` (m, the cell centre), ``value`` and ``limit`` (what was found and what is allowed)."""

    def __init__(self, check: str, step: int, time: float, cell=None, x=math.nan, y=math.nan, value=math.nan,
                 limit=math.nan, detail: str = ""):
        self.check, self.step, self.time, self.cell = check, step, time, cell
        self.x, self.y, self.value, self.limit = x, y, value, limit
        where = "" if cell is None else f" in cell (j, i) = ({cell[0]}, {cell[1]}) at (x, y) = ({x:.6g}, {y:.6g}) m"
        super().__init__(f"{check} failed at step {step}, t = {time:.6g} s{where}: {detail}")


def speed_bound(terrain, depth: np.ndarray, k_pass: float, speed0: float = 0.0) -> float:
    """``V = |v_0|_max + 2 sqrt(k_max g h0_max) + sqrt(2 g dz)`` (m/s): the fastest any material point can move in
    the scene (module docstring).  ``depth`` is the release, ``k_pass`` the material's passive coefficient, ``speed0``
    the fastest initial speed."""
    valid = terrain.valid_mask
    z = terrain.z[valid]
    dz = float(z.max() - z.min()) if z.size else 0.0
    h0 = float(depth.max()) if depth.size else 0.0
    g = float(terrain.g)
    return speed0 + 2.0 * math.sqrt(max(1.0, k_pass) * g * h0) + math.sqrt(2.0 * g * dz)


def step_floor(d: float, g: float, bound: float, cfl: float, h_max: float, k_pass: float) -> float:
    """The shortest step a healthy run takes on cells of size ``d`` (the smaller): :data:`STEP_FLOOR` of the CFL
    step with the speed bound plus the release's wave speed summed over the two directions (s)."""
    s = bound + math.sqrt(max(1.0, k_pass) * g * h_max)
    return STEP_FLOOR * cfl * d / (2.0 * max(s, 1e-300))


@njit(parallel=True, cache=True, error_model="numpy")
def scan(q, h_dry, h_tol, limit, j0, j1, i0, i1):
    """(non-finite values, depths below ``-h_tol``, cells deeper than ``h_dry`` faster than ``limit``) over the
    box.  Counts only, each a loop along a row of one field, so that the compiler vectorises them (a running
    minimum of floats would not be); the speed is compared as ``|m|^2 > (limit h)^2``, without a root or a
    division in every cell."""
    nq = q.shape[0]
    bad = 0
    neg = 0
    fast = 0
    for jj in prange(j1 - j0):
        j = j0 + jj
        nb = 0
        for k in range(nq):
            row = q[k, j]
            for ii in range(i1 - i0):
                nb += 0 if math.isfinite(row[np.uint64(i0 + ii)]) else 1
        h, mx, my = q[H, j], q[HU, j], q[HV, j]
        nn = 0
        nf = 0
        for ii in range(i1 - i0):
            i = np.uint64(i0 + ii)      # unsigned: no test for a negative index, which blocks vectorisation
            hi = h[i]
            lim = limit * hi
            nn += 1 if hi < -h_tol else 0
            nf += 1 if (hi > h_dry) & (mx[i] * mx[i] + my[i] * my[i] > lim * lim) else 0
        bad += nb
        neg += nn
        fast += nf
    return bad, neg, fast


class Health:
    """The checks of one run (module docstring); :meth:`after_step` raises :class:`InstabilityError`."""

    def __init__(self, terrain, bound: float, d: float, h_max: float, k_pass: float, cfl: float, h_dry: float,
                 h_tol: float):
        """``bound``: :func:`speed_bound` of the scene; ``d``: the smaller cell size; ``h_max``: the deepest
        release."""
        self.terrain = terrain
        self.h_dry, self.h_tol = h_dry, h_tol
        self.bound = bound
        self.floor = step_floor(d, float(terrain.g), bound, cfl, h_max, k_pass)

    def _fail(self, check, step, t, j, i, value, limit, detail):
        t_ = self.terrain
        raise InstabilityError(check, step, t, (int(j), int(i)), float(t_.x[i]), float(t_.y[j]), float(value),
                               float(limit), detail)

    def after_step(self, q, box, step: int, t: float, dt: float, asked: float) -> None:
        """Check the state after ``step`` (ending at ``t``) of length ``dt``, where ``asked`` s were left to the next
        time the loop must land on."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise InstabilityError("time step", step, t, value=dt, detail=f"dt = {dt!r} is not a positive number")
        if dt < self.floor and dt < asked * (1.0 - 1e-9):
            raise InstabilityError("time step", step, t, value=dt, limit=self.floor,
                                   detail=f"dt = {dt:.3g} s is below the floor {self.floor:.3g} s (a signal speed "
                                          f"1000x the bound {self.bound:.4g} m/s)")
        j0, j1, i0, i1 = box
        limit = self.bound + float(self.terrain.g) * t
        bad, neg, fast = scan(q, self.h_dry, self.h_tol, limit, j0, j1, i0, i1)
        if bad == 0 and neg == 0 and fast == 0:
            return
        sub = q[:, j0:j1, i0:i1]
        if bad:
            k, j, i = np.argwhere(~np.isfinite(sub))[0]
            self._fail("finite state", step, t, j0 + j, i0 + i, sub[k, j, i], math.nan,
                       f"component {k} of the state is {sub[k, j, i]!r} ({bad} values not finite)")
        if neg:
            j, i = np.unravel_index(np.argmin(sub[H]), sub[H].shape)
            hmin = float(sub[H, j, i])
            self._fail("positivity", step, t, j0 + j, i0 + i, hmin, 0.0, f"depth {hmin:.3g} m < 0")
        h = sub[H]
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.where(h > self.h_dry, np.hypot(sub[HU], sub[HV]) / np.where(h > self.h_dry, h, 1.0), 0.0)
        j, i = np.unravel_index(np.argmax(s), s.shape)
        vmax = float(s[j, i])
        self._fail("speed bound", step, t, j0 + j, i0 + i, vmax, limit,
                   f"speed {vmax:.4g} m/s at depth {h[j, i]:.3g} m exceeds V + g t = {limit:.4g} m/s (V = "
                   f"{self.bound:.4g} m/s: free fall down the scene's drop plus the release's dry-front speed)")

    @staticmethod
    def at_end(mass_error: float, step: int, t: float) -> None:
        if not mass_error <= MASS_TOLERANCE:
            raise InstabilityError("volume balance", step, t, value=mass_error, limit=MASS_TOLERANCE,
                                   detail=f"|V0 + V_dilated - V - V_out| / V0 = {mass_error:.3g} > "
                                          f"{MASS_TOLERANCE:g}")
