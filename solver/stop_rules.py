"""Stop rules: each looks at a finished step and returns the reason to stop, or None.

:data:`STOP_REASONS` says what each reason means (``Result.stop_rule``).  The time loop also stops at ``t_end``,
when no mass is left on the grid and at ``max_steps``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

STOP_REASONS = {
    "t_end": "reached t_end",
    "deposited": "deposit formed: kinetic energy below deposit_ke_fraction of its peak and the deposit's footprint "
                 "unchanged for deposit_window",
    "at_rest": "every cell at rest and the state unchanged by a full step (a fixed point of the scheme)",
    "kinetic_energy": "kinetic energy below rest_ke_fraction of its peak for rest_duration",
    "no_mass": "no mass left on the grid",
    "max_steps": "reached max_steps",
    "wall_time": "reached max_wall_time (wall-clock seconds)",
}


@dataclass
class StepReport:
    """What a stop rule sees of a finished step: the time it reached, its length, whether any cell moves or any
    depth changed, and the kinetic energy per unit density (m^5/s^2)."""

    t: float
    dt: float
    moving: bool
    changed: bool
    kinetic_energy: float
    footprint: object = None        # callable returning the deposit's index limits (j0, j1, i0, i1), or None


class AtRest:
    """The state is a fixed point of the scheme: every cell at rest and no depth changed in a step (not before
    ``after`` seconds, while pore pressure is still rising)."""

    def __init__(self, after: float = 0.0):
        self.after = after

    def check(self, r: StepReport):
        return "at_rest" if not r.moving and not r.changed and r.t >= self.after else None


class KineticEnergy:
    """The kinetic energy has stayed below ``fraction`` of its peak for ``duration`` seconds."""

    def __init__(self, fraction: float, duration: float):
        self.fraction, self.duration = fraction, duration
        self.peak = 0.0
        self.quiet_since = None

    def check(self, r: StepReport):
        self.peak = max(self.peak, r.kinetic_energy)
        if self.peak > 0.0 and r.kinetic_energy <= self.fraction * self.peak:
            self.quiet_since = r.t - r.dt if self.quiet_since is None else self.quiet_since
            if r.t - self.quiet_since >= self.duration:
                return "kinetic_energy"
        else:
            self.quiet_since = None
        return None


class Deposition:
    """The deposit is formed: the kinetic energy (of cells thicker than the grain diameter) has stayed below
    ``fraction`` of its peak, and the footprint of the deposit (the cells thicker than the isopach ``threshold``)
    has kept its limits, to the cell, for ``window`` seconds.

    :attr:`time` is when that quiet window began: the time the deposit took its final footprint, which does not
    depend on how long the window is.  The footprint is sampled at most every ``window / 20`` (it costs a pass over
    the active box).  A creeping deposit whose margins move less than a cell in ``window`` counts as formed: the
    window sets the slowest creep, about ``dx / window``, that is still called motion.
    """

    def __init__(self, fraction: float, window: float):
        self.fraction, self.window = fraction, window
        self.peak = 0.0
        self.since = None
        self.limits = None
        self.sampled = -math.inf
        self.time = math.nan

    def check(self, r: StepReport):
        self.peak = max(self.peak, r.kinetic_energy)
        if not (self.peak > 0.0 and r.kinetic_energy <= self.fraction * self.peak) or r.footprint is None:
            self.since = None
            return None
        if self.since is not None and r.t - self.sampled < self.window / 20.0:
            return None
        self.sampled = r.t
        limits = r.footprint()
        if self.since is None or limits != self.limits:
            self.since, self.limits = r.t, limits
            return None
        if r.t - self.since >= self.window:
            if math.isnan(self.time):
                self.time = self.since
            return "deposited"
        return None

    def at_rest(self, t_rest: float) -> None:
        """All motion ceased at ``t_rest`` before the window closed: the footprint is final, and it was taken when
        the current quiet window began (or at ``t_rest`` if none had begun)."""
        if math.isnan(self.time):
            self.time = self.since if self.since is not None else t_rest
