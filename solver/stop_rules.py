"""Stop rules: each looks at a finished step and returns the reason to stop, or None.

:data:`STOP_REASONS` says what each reason means (``Result.stop_rule``).  The time loop also stops at ``t_end``,
when no mass is left on the grid and at ``max_steps``.
"""

from __future__ import annotations

from dataclasses import dataclass

STOP_REASONS = {
    "t_end": "reached t_end",
    "at_rest": "every cell at rest and the state unchanged by a full step (a fixed point of the scheme)",
    "kinetic_energy": "kinetic energy below rest_ke_fraction of its peak for rest_duration",
    "no_mass": "no mass left on the grid",
    "max_steps": "reached max_steps",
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
