r"""What a gauge record says: arrival, peak, duration, surges, and the pore-pressure ratio at the front and in the
body, by one set of definitions applied alike to measured records and to a run's gauges.

A record is depth ``h(t)`` (bed-normal, m) at one point, optionally with basal total normal stress
:math:`\sigma(t)` and pore-fluid pressure :math:`p(t)`.  It is first resampled onto a uniform clock of ``dt``
(measured records come at 0.01 s, a run's gauges at every step), so that sums over time weight every instant
alike.  Then:

* ``arrival``: the first time ``h > arrival_depth`` (1 cm).
* ``peak_depth``, ``peak_time``: the maximum of ``h``.
* ``time_above``: how long ``h > duration_depth`` (5 cm), summed over every interval.
* ``surges``: the number of peaks of ``h``, smoothed by a running mean over ``surge_smoothing`` (0.2 s: the
  measured records' depth noise, about 1 cm at 10 Hz and above, makes dozens of peaks otherwise), whose prominence
  is at least ``max(surge_fraction * peak_depth, surge_depth)`` (10 % of the peak, 1 cm); ``surges - 1`` of them
  are secondary surges.
* ``lambda_front``: :math:`\sum p / \sum \sigma` over the ``front_window`` (0.2 s, about 2 m of flow behind
  a front moving at 10 m/s) after arrival; ``lambda_body``:
  the same over the rest of the time that ``h > duration_depth``.  A ratio of sums, not a mean of ratios: where
  :math:`\sigma` is near its noise (at a thin front) single ratios are meaningless, and the sums weight each
  instant by the load it carries.  For a run, :math:`\sigma = \rho g_z h` and :math:`p = \lambda \sigma` at a
  gauge, so the ratio is :math:`\sum \lambda h / \sum h`.

Known limits: averaged records (the mean of several releases) are smoother than any one release, so they show
fewer surges than single releases did; a gauge on a bend would need the centripetal part of :math:`\sigma`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class Hydrograph:
    """The summary of one gauge record (NaN where the record does not say: no arrival, no stress)."""

    arrival: float          # s
    peak_depth: float       # m
    peak_time: float        # s
    time_above: float       # s with h above duration_depth
    surges: int             # peaks of prominence above the surge threshold
    lambda_front: float     # sum p / sum sigma over the front window
    lambda_body: float      # sum p / sum sigma behind it, while h > duration_depth

    def as_dict(self) -> dict:
        return asdict(self)


def _ratio(p: np.ndarray, s: np.ndarray, sel: np.ndarray) -> float:
    den = float(np.sum(s[sel]))
    return float(np.sum(p[sel])) / den if sel.any() and den > 0.0 else math.nan


def count_surges(h: np.ndarray, prominence: float) -> int:
    """Peaks of ``h`` (uniformly sampled) standing at least ``prominence`` above the lower of the two minima that
    separate each from higher ground (scipy.signal.find_peaks' prominence)."""
    from scipy.signal import find_peaks
    if h.size < 3 or not np.isfinite(prominence):
        return 0
    padded = np.concatenate(([0.0], np.nan_to_num(h), [0.0]))   # a peak at either end of the record counts too
    return int(len(find_peaks(padded, prominence=prominence)[0]))


def summarize(t, h, sigma=None, p=None, *, dt: float = 0.01, arrival_depth: float = 0.01,
              duration_depth: float = 0.05, front_window: float = 0.2, surge_fraction: float = 0.1,
              surge_depth: float = 0.01, surge_smoothing: float = 0.2) -> Hydrograph:
    """The :class:`Hydrograph` of one record: times ``t`` (s, increasing), depth ``h`` (m) and, optionally, basal
    total normal stress ``sigma`` and pore-fluid pressure ``p`` (any one unit).  NaN samples are dropped."""
    t = np.asarray(t, float)
    cols = [np.asarray(h, float)] + ([np.asarray(sigma, float), np.asarray(p, float)] if sigma is not None else [])
    if any(c.shape != t.shape for c in cols):
        raise ValueError("t, h, sigma and p must have the same length")
    ok = np.isfinite(t) & np.all([np.isfinite(c) for c in cols], axis=0)
    t, cols = t[ok], [c[ok] for c in cols]
    nan = math.nan
    if t.size < 2:
        return Hydrograph(nan, nan, nan, 0.0, 0, nan, nan)
    clock = np.arange(t[0], t[-1] + 0.5 * dt, dt)
    h, *stress = [np.interp(clock, t, c) for c in cols]
    k = int(np.argmax(h))
    peak = float(h[k])
    wet = h > arrival_depth
    arrival = float(clock[np.argmax(wet)]) if wet.any() else nan
    above = h > duration_depth
    time_above = float(above.sum() * dt)
    n = max(1, int(round(surge_smoothing / dt)))
    smooth = np.convolve(h, np.ones(n) / n, mode="same")
    surges = count_surges(smooth, max(surge_fraction * peak, surge_depth)) if wet.any() else 0
    front = body = nan
    if stress and math.isfinite(arrival):
        s, pp = stress
        in_front = (clock >= arrival) & (clock < arrival + front_window)
        front = _ratio(pp, s, in_front)
        body = _ratio(pp, s, (clock >= arrival + front_window) & above)
    return Hydrograph(arrival, peak, float(clock[k]), time_above, surges, front, body)


def run_summary(t, h, lam, **kw) -> Hydrograph:
    """:func:`summarize` for a run's gauge: σ proportional to h, p = λ σ (the g_z ρ factor cancels)."""
    h = np.asarray(h, float)
    return summarize(t, h, np.maximum(h, 0.0), np.asarray(lam, float) * np.maximum(h, 0.0), **kw)
