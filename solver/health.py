"""A run's health: the checks every step of :func:`solver.simulate` passes, and the error that ends a run that fails
one.

A study of thousands of members is not watched, so a member must either give a physically valid answer or say
precisely why not.  After every step the active box is scanned (one pass, threaded, a few per cent of a step) for

* **finite state**: every conserved variable of every cell finite;
* **positivity**: no depth below zero (the scheme clips round-off below ``-h_tol`` and counts it);
* **a physical speed**: no cell deeper than the flow depth ``h_flow`` (the arrival depth, 1e-3 of the deepest
  release by default) faster than :func:`speed_bound` (with :data:`SPEED_TOLERANCE`), and no film deeper than
  ``h_dry`` faster than that bound plus ``g t``;

and the step itself must be finite and no shorter than :func:`step_floor` (unless it lands on a time asked for).
At the end the volume balance ``|V0 + V_dilated - V - V_out| / V0`` must hold to :data:`MASS_TOLERANCE`.  A failed
check raises :class:`InstabilityError` naming the check, the step, the time and the cell.

The speed bound
---------------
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

Numerical diffusion bends the bound a little for the flow too.  In a sheet sliding down a slope steeper than its
friction every material point moves at ``a t``, and the scheme keeps that velocity exactly (it mixes equal
velocities), but its diffusion smears the sheet's tail upstream of where its material is, so a tail cell reaches
the bottom of the scene later, and faster, than any material point could: 12.66 m/s against a bound of 12.65 m/s
at 0.4 % of the release depth (a 1e-6 m film on a 60-degree, 4.8 m plane, second order, 48 cells), and 4 % over at
2.4 % of the release depth on a grid of four cells (the property tests found it: the smearing is a cell or two
whatever the grid).  The check allows :data:`SPEED_TOLERANCE` over ``V`` for that; the store keeps each member's
``peak_speed`` and ``speed_bound``, so that what a study's members do within the tolerance is there to read.

Films are held to ``V + g t`` instead: no material point gains more than ``g`` a second.  A sheet sliding down a
slope steeper than its friction accelerates uniformly, ``v = a t`` at every point, and leaves the scene; the
scheme's numerical diffusion keeps a remnant of 1e-6-1e-5 of the release depth in the last cells after the sheet
has physically left, still moving at ``a t`` (the stress study's bare 50-degree plane: 47.7 m/s at 7.5 s, 5e-12 m
deep, where free fall down the whole scene reaches 48.3 m/s).  That is a property of any Eulerian scheme, not an
instability; what is checked is that films obey the exact scheme's kinematics (and cells with depth its energy).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .state import H, HU, HV

MASS_TOLERANCE = 1e-9      # relative; the balance is round-off, 1e-14-1e-12 per run in the tests
SPEED_TOLERANCE = 1.1     # over the speed bound, for the smeared tail of a sliding sheet (module docstring)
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


def step_floor(terrain, bound: float, cfl: float, h_max: float, k_pass: float) -> float:
    """The shortest step a healthy run takes: :data:`STEP_FLOOR` of the CFL step with the speed bound plus the
    release's wave speed summed over the two directions (s)."""
    d = min(terrain.dx, terrain.dy) if terrain.shape[0] > 1 else terrain.dx
    s = bound + math.sqrt(max(1.0, k_pass) * float(terrain.g) * h_max)
    return STEP_FLOOR * cfl * d / (2.0 * max(s, 1e-300))


@njit(parallel=True, cache=True, error_model="numpy")
def scan(q, h_dry, h_flow, j0, j1, i0, i1):
    """(non-finite values, smallest depth, largest speed of the cells deeper than ``h_dry``, largest speed of the
    cells deeper than ``h_flow``) over the box."""
    nq = q.shape[0]
    bad = 0
    hmin = math.inf
    vfilm = 0.0
    vflow = 0.0
    for jj in prange(j1 - j0):
        j = j0 + jj
        for i in range(i0, i1):
            for k in range(nq):
                if not math.isfinite(q[k, j, i]):
                    bad += 1
            h = q[H, j, i]
            hmin = min(hmin, h)
            if h > h_dry:
                s = math.sqrt(q[HU, j, i] ** 2 + q[HV, j, i] ** 2) / h
                vfilm = max(vfilm, s)
                if h > h_flow:
                    vflow = max(vflow, s)
    return bad, hmin, vfilm, vflow


class Health:
    """The checks of one run (module docstring); :meth:`after_step` raises :class:`InstabilityError`."""

    def __init__(self, terrain, depth, k_pass: float, cfl: float, h_dry: float, h_tol: float, h_flow: float,
                 speed0: float = 0.0):
        self.terrain = terrain
        self.h_dry, self.h_tol, self.h_flow = h_dry, h_tol, max(h_flow, h_dry)
        self.bound = SPEED_TOLERANCE * speed_bound(terrain, depth, k_pass, speed0)
        self.floor = step_floor(terrain, self.bound, cfl, float(depth.max()), k_pass)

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
        bad, hmin, vfilm, vflow = scan(q, self.h_dry, self.h_flow, j0, j1, i0, i1)
        film_bound = self.bound + float(self.terrain.g) * t
        if bad == 0 and hmin >= -self.h_tol and vflow <= self.bound and vfilm <= film_bound:
            return
        sub = q[:, j0:j1, i0:i1]
        if bad:
            k, j, i = np.argwhere(~np.isfinite(sub))[0]
            self._fail("finite state", step, t, j0 + j, i0 + i, sub[k, j, i], math.nan,
                       f"component {k} of the state is {sub[k, j, i]!r} ({bad} values not finite)")
        if hmin < -self.h_tol:
            j, i = np.unravel_index(np.argmin(sub[H]), sub[H].shape)
            self._fail("positivity", step, t, j0 + j, i0 + i, hmin, 0.0, f"depth {hmin:.3g} m < 0")
        h = sub[H]
        flow = vflow > self.bound
        deep = self.h_flow if flow else self.h_dry
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.where(h > deep, np.hypot(sub[HU], sub[HV]) / np.where(h > deep, h, 1.0), 0.0)
        j, i = np.unravel_index(np.argmax(s), s.shape)
        if flow:
            self._fail("speed bound", step, t, j0 + j, i0 + i, vflow, self.bound,
                       f"speed {vflow:.4g} m/s at depth {h[j, i]:.3g} m exceeds the scene's bound {self.bound:.4g} "
                       f"m/s (free fall down its drop plus the release's dry-front speed)")
        self._fail("speed bound", step, t, j0 + j, i0 + i, vfilm, film_bound,
                   f"a film's speed {vfilm:.4g} m/s at depth {h[j, i]:.3g} m exceeds the scene's bound plus g t, "
                   f"{film_bound:.4g} m/s")

    @staticmethod
    def at_end(mass_error: float, step: int, t: float) -> None:
        if not mass_error <= MASS_TOLERANCE:
            raise InstabilityError("volume balance", step, t, value=mass_error, limit=MASS_TOLERANCE,
                                   detail=f"|V0 + V_dilated - V - V_out| / V0 = {mass_error:.3g} > "
                                          f"{MASS_TOLERANCE:g}")
