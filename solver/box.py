"""The active box: the rows and columns that hold mass (plus a margin), which is all a step computes.

Dry terrain costs nothing: every kernel loops over ``[j0, j1) x [i0, i1)`` only, and the next box comes from the
per-row bounds of mass that the step itself reports, so no pass over the whole grid is needed.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .state import ST_IHI, ST_ILO


def active_box(h: np.ndarray, margin: int):
    """Rows [j0, j1) and columns [i0, i1) holding every cell with mass, grown by ``margin`` cells."""
    ny, nx = h.shape
    rows = np.flatnonzero((h > 0.0).any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero((h[rows[0]:rows[-1] + 1] > 0.0).any(axis=0))
    return (max(0, rows[0] - margin), min(ny, rows[-1] + 1 + margin),
            max(0, cols[0] - margin), min(nx, cols[-1] + 1 + margin))


def box_after_step(stats: np.ndarray, box, shape, margin: int):
    """The active box for the next step, from the first and last columns with mass that the step wrote into
    ``stats`` (``ST_ILO``, ``ST_IHI``) for the rows of ``box`` (all mass lies inside it)."""
    ny, nx = shape
    j0, j1 = box[0], box[1]
    ihi = stats[j0:j1, ST_IHI]
    rows = np.flatnonzero(ihi >= 0)
    if rows.size == 0:
        return None
    ilo = int(stats[j0:j1, ST_ILO][rows].min())
    return (max(0, j0 + int(rows[0]) - margin), min(ny, j0 + int(rows[-1]) + 1 + margin),
            max(0, ilo - margin), min(nx, int(ihi[rows].max()) + 1 + margin))


@njit(parallel=True, cache=True, error_model="numpy")
def copy_box(src, dst, j0, j1, i0, i1, nfield):
    """``dst[:nfield]`` = ``src[:nfield]`` over the box.  Each row is copied through views indexed from 0: an
    index ``i0 + ii`` keeps numba's test for a negative index, which kept the copy scalar (4x slower)."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        for f in range(nfield):
            d = dst[f, j, i0:i1]
            s = src[f, j, i0:i1]
            for i in range(i1 - i0):
                d[i] = s[i]


@njit(parallel=True, cache=True, error_model="numpy")
def copy_rows(src, dst, cols, j0, j1, nfield):
    """``dst[:nfield]`` = ``src[:nfield]`` over the columns ``cols[j, 0] .. cols[j, 1] - 1`` of each row j0 ..
    j1-1: what a first-order step stepped (:func:`solver.row_sweep.step_rows`), through row views as
    :func:`copy_box`."""
    for jj in prange(j1 - j0):
        j = np.int64(j0 + jj)
        a, b = cols[j, 0], cols[j, 1]
        for f in range(nfield):
            d = dst[f, j, a:b]
            s = src[f, j, a:b]
            for i in range(b - a):
                d[i] = s[i]
