"""The paired comparison of two methods over the walks they share (:func:`paired_difference`; re-exported by :mod:`pdr.study.summary`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["MIN_PAIRED_WALKS", "paired_difference"]


#: Fewer walks in common than this: a paired comparison says nothing (a tie, no p).
MIN_PAIRED_WALKS = 5


def paired_difference(a: Sequence[float], b: Sequence[float], *, resamples: int = 10_000, seed: int = 0) -> dict:
    """The paired difference ``a − b`` over walks: its median, a bootstrap 95 % interval, a Wilcoxon p.

    Parameters
    ----------
    a, b : sequence of float
        One statistic per walk (the walk's median error, m), the same walks in the same order; a walk
        where either is not finite is left out.
    resamples : int
        Bootstrap resamples of the walks (drawn at once from ``numpy.random.default_rng(seed)``).
    seed : int

    Returns
    -------
    dict
        ``n`` (walks), ``median_diff_m`` (median of the differences), ``ci95_m`` (``[lo, hi]``: the
        2.5 and 97.5 percentiles of the resampled medians; None below 2 walks), ``p`` (Wilcoxon
        signed-rank, two-sided; None below :data:`MIN_PAIRED_WALKS` walks or when every difference is
        0) and ``significant`` (at least :data:`MIN_PAIRED_WALKS` walks, an interval without 0 and
        p < 0.05: on few walks the bootstrap interval alone is too narrow).

    Examples
    --------
    >>> r = paired_difference([2.0, 3.0, 4.0, 5.0, 6.0, 7.0], [1.0] * 6)
    >>> r["n"], r["median_diff_m"], r["p"], r["significant"]
    (6, 3.5, 0.03125, True)
    >>> paired_difference([1.0, 2.0, 3.0, 4.0, 5.0], [1.0, 2.0, 3.0, 4.0, 5.0])["p"] is None
    True
    """
    x = np.asarray(a, dtype=float).ravel()
    y = np.asarray(b, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"paired_difference: expected as many values in a as in b, found {x.size} and {y.size}")
    ok = np.isfinite(x) & np.isfinite(y)
    d = x[ok] - y[ok]
    n = int(d.size)
    out: dict[str, Any] = {"n": n, "median_diff_m": None, "ci95_m": None, "p": None, "significant": False}
    if n == 0:
        return out
    out["median_diff_m"] = float(np.median(d))
    if n >= 2:
        idx = np.random.default_rng(seed).integers(0, n, size=(resamples, n))
        lo, hi = np.percentile(np.median(d[idx], axis=1), [2.5, 97.5])
        out["ci95_m"] = [float(lo), float(hi)]
        out["significant"] = bool(n >= MIN_PAIRED_WALKS and (lo > 0 or hi < 0))
    if n >= MIN_PAIRED_WALKS and np.any(d != 0):
        from scipy.stats import wilcoxon

        try:
            p = float(wilcoxon(d).pvalue)
        except ValueError:  # every difference 0 after scipy's own zero handling
            p = math.nan
        out["p"] = p if math.isfinite(p) else None
    # significant: both the bootstrap interval (without 0) and the signed-rank test (p < 0.05) say so
    out["significant"] = bool(out["significant"] and out["p"] is not None and out["p"] < 0.05)
    return out
