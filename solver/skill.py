"""Footprint skill scores: how well a predicted affected area matches an observed one.

The validation measures of r.avaflow (Mergili et al. 2017, GMD 10, 553) and AvaFrame's ana3AIMEC (Fischer 2013,
NHESS 13, 1655), on boolean masks over a common grid, each cell counted with a weight (1, or e.g. its area, so
the scores do not depend on the grid when weighted by area):

- confusion table: ``tp`` predicted and observed, ``fp`` predicted only, ``fn`` observed only, ``tn`` neither;
- ``csi = tp / (tp + fp + fn)``, the critical success index (threat score; the "overlap" of the two footprints,
  the intersection over the union);
- ``hss = 2 (tp tn - fp fn) / ((tp + fn)(fn + tn) + (tp + fp)(fp + tn))``, the Heidke skill score: the fraction of
  correct cells beyond those a prediction independent of the observation gets right by chance (1 perfect,
  0 no skill, negative worse than chance);
- ``tpr = tp / (tp + fn)`` (hit rate, sensitivity) and ``fpr = fp / (fp + tn)`` (false alarm rate);
- :func:`auroc`: the area under the ROC curve of a continuous map (an exceedance probability) against the observed
  mask, ``P(score_pos > score_neg) + P(score_pos == score_neg) / 2`` for a positive and a negative cell drawn with
  probability proportional to their weights, i.e. the weighted Mann-Whitney U over ``W_pos W_neg``; exact, by
  sorting.

Known limits: ``tn`` and so ``hss`` and ``fpr`` depend on how much unaffected terrain the domain holds: restrict it
with ``valid`` (AIMEC counts within its path-following domain, downstream of the start of the runout area).  The
scores are NaN where their denominator is zero (e.g. ``hss`` when every cell is observed affected).
"""

from __future__ import annotations

import math

import numpy as np


def _bool(a, name: str, shape=None) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype != bool:
        raise ValueError(f"{name} must be a boolean mask; got dtype {a.dtype} (threshold it first, e.g. depth > 0.1)")
    if shape is not None and a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}; got {a.shape}")
    return a


def _domain(shape, weights, valid):
    """Flat weights of the cells in the domain (``valid``) and the flat index of those cells."""
    keep = np.ones(shape, dtype=bool) if valid is None else _bool(valid, "valid", shape)
    if weights is None:
        w = None
    else:
        w = np.broadcast_to(np.asarray(weights, dtype=float), shape)[keep]
        if not (np.isfinite(w).all() and (w >= 0.0).all()):
            raise ValueError("weights must be finite and >= 0 on the valid cells (e.g. the cell areas)")
    return keep, w


def confusion(predicted, observed, weights=None, valid=None) -> dict:
    """Confusion table of two boolean masks: ``tp, fp, fn, tn``; cell counts (int) when ``weights`` is None, else
    sums of the weights (float; ``weights`` broadcasts to the masks' shape, e.g. a scalar cell area).  ``valid``
    (boolean, same shape) restricts the domain."""
    obs = _bool(observed, "observed")
    pred = _bool(predicted, "predicted", obs.shape)
    keep, w = _domain(obs.shape, weights, valid)
    p, o = pred[keep], obs[keep]
    cells = (p & o, p & ~o, ~p & o, ~p & ~o)
    if w is None:
        vals = [int(np.count_nonzero(c)) for c in cells]
    else:
        vals = [float(w[c].sum()) for c in cells]
    return dict(zip(("tp", "fp", "fn", "tn"), vals))


def _ratio(num: float, den: float) -> float:
    return num / den if den != 0 else math.nan


def scores(predicted, observed, weights=None, valid=None) -> dict:
    """The confusion table (:func:`confusion`) with ``csi``, ``hss``, ``tpr`` and ``fpr`` (module docstring); NaN
    where a denominator is zero."""
    c = confusion(predicted, observed, weights, valid)
    tp, fp, fn, tn = (float(c[k]) for k in ("tp", "fp", "fn", "tn"))
    return dict(c, csi=_ratio(tp, tp + fp + fn),
                hss=_ratio(2.0 * (tp * tn - fp * fn), (tp + fn) * (fn + tn) + (tp + fp) * (fp + tn)),
                tpr=_ratio(tp, tp + fn), fpr=_ratio(fp, fp + tn))


def auroc(score, observed, weights=None, valid=None) -> float:
    """Area under the ROC curve of the continuous map ``score`` against the boolean ``observed``, each cell
    weighted by ``weights`` (broadcast; None = 1), on the ``valid`` cells; ties count half.

    With ``P_v`` and ``N_v`` the positive and negative weight at score value ``v`` (sorted ascending),
    ``AUC = sum_v P_v (sum_{u<v} N_u + N_v / 2) / (sum P sum N)``: the weighted Mann-Whitney statistic, exact in
    O(n log n).  NaN when either class has no weight.  Raises ValueError on NaN scores inside the domain (pass
    ``valid`` to leave them out)."""
    obs = _bool(observed, "observed")
    sc = np.asarray(score, dtype=float)
    if sc.shape != obs.shape:
        raise ValueError(f"score must have the shape of observed {obs.shape}; got {sc.shape}")
    keep, w = _domain(obs.shape, weights, valid)
    sc, o = sc[keep], obs[keep]
    if np.isnan(sc).any():
        raise ValueError("score has NaN on valid cells; exclude them with valid=")
    w = np.ones(sc.size) if w is None else w
    levels, inv = np.unique(sc, return_inverse=True)
    pos = np.bincount(inv, weights=np.where(o, w, 0.0), minlength=levels.size)
    neg = np.bincount(inv, weights=np.where(o, 0.0, w), minlength=levels.size)
    wp, wn = pos.sum(), neg.sum()
    if wp == 0.0 or wn == 0.0:
        return math.nan
    below = np.cumsum(neg) - neg
    return float(np.sum(pos * (below + 0.5 * neg)) / (wp * wn))
