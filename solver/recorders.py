"""Recorders: what a run keeps of its history, each on its own schedule.

* :class:`Maxima` - every step: running maximum depth per cell, maximum speed while deeper than ``h_speed``, and
  the first time the depth exceeded ``arrival_depth`` (NaN where it never did).
* :class:`Gauges` - every step: the depth and the basal pore-pressure ratio λ of the cells nearest to given
  points.
* :class:`Snapshots` - at given times, on which the time loop lands exactly (:meth:`Snapshots.next_time`):
  a copy of the depth field.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .state import H, HU, HV


@njit(parallel=True, cache=True, error_model="numpy")
def track(q, h_speed, t, arrival_depth, j0, j1, i0, i1, max_h, max_speed, arrival):
    """Running maxima of depth and of speed where deeper than ``h_speed``, and first arrival time of depth above
    ``arrival_depth``.  Selects over row views indexed from 0, so that the loop vectorises: the speed is computed
    in every cell and kept only where deeper than ``h_speed`` (in a dry cell it is not finite), and every cell of
    the box is stored, which is why :class:`Maxima` allocates its speeds with their pages written
    (``docs/kernels.md``)."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        h, mx, my = q[H, j, i0:i1], q[HU, j, i0:i1], q[HV, j, i0:i1]
        mh, ms, at = max_h[j, i0:i1], max_speed[j, i0:i1], arrival[j, i0:i1]
        for i in range(i1 - i0):
            hi = h[i]
            mh[i] = hi if hi > mh[i] else mh[i]
            s = math.sqrt(mx[i] ** 2 + my[i] ** 2) / hi
            ms[i] = s if (hi > h_speed) & (s > ms[i]) else ms[i]
            at[i] = t if (hi > arrival_depth) & math.isnan(at[i]) else at[i]


class Maxima:
    def __init__(self, q: np.ndarray, h_speed: float, arrival_depth: float):
        self.h_speed, self.arrival_depth = h_speed, arrival_depth
        self.max_depth = q[H].copy()
        # np.full, not np.zeros: zeros come as pages never written, and storing into those every step made
        # track 3-4x slower in a process's first run (the later runs reuse written memory)
        self.max_speed = np.full(q.shape[1:], 0.0)
        self.arrival_time = np.where(q[H] > arrival_depth, 0.0, np.nan)

    def record(self, q: np.ndarray, t: float, box) -> None:
        j0, j1, i0, i1 = box
        track(q, self.h_speed, t, self.arrival_depth, j0, j1, i0, i1, self.max_depth, self.max_speed,
              self.arrival_time)


class Gauges:
    def __init__(self, q: np.ndarray, cells: list, lam: np.ndarray):
        self.cells = cells
        self.lam = lam                  # the state's λ field, updated in place by the pore-pressure process
        self.times = []
        self.depths = []
        self.lams = []
        self.record(q, 0.0, None)

    def record(self, q: np.ndarray, t: float, box) -> None:
        self.times.append(t)
        self.depths.append([q[H][c] for c in self.cells])
        self.lams.append([self.lam[c] for c in self.cells])


class Snapshots:
    def __init__(self, q: np.ndarray, times: np.ndarray):
        self.wanted = times
        self.next = 0
        self.times = []
        self.depths = []
        self.record(q, 0.0, None)

    def next_time(self) -> float:
        return self.wanted[self.next] if self.next < self.wanted.size else math.inf

    def record(self, q: np.ndarray, t: float, box) -> None:
        while self.next < self.wanted.size and self.wanted[self.next] <= t:
            self.depths.append(q[H].copy())
            self.times.append(t)
            self.next += 1
