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
    ``arrival_depth``.  Branches, not selects: a select form that stores into every cell of the box vectorises
    and ran 6x faster on random data, but 3-4x slower in the first run of a process on the USGS flume, where most
    of the box is dry (``docs/kernels.md``)."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        for ii in range(i1 - i0):
            i = np.int64(i0 + ii)
            h = q[H, j, i]
            if h > max_h[j, i]:
                max_h[j, i] = h
            if h > h_speed:
                s = math.sqrt(q[HU, j, i] ** 2 + q[HV, j, i] ** 2) / h
                if s > max_speed[j, i]:
                    max_speed[j, i] = s
            if h > arrival_depth and math.isnan(arrival[j, i]):
                arrival[j, i] = t


class Maxima:
    def __init__(self, q: np.ndarray, h_speed: float, arrival_depth: float):
        self.h_speed, self.arrival_depth = h_speed, arrival_depth
        self.max_depth = q[H].copy()
        self.max_speed = np.zeros(q.shape[1:])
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
