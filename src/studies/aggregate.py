"""Aggregate scores over runs, rliable-style, in plain numpy.

* ``iqm(scores)``: the interquartile mean, the mean of the middle 50% of the sorted scores
  (``int(0.25 * n)`` cut from each end, as ``scipy.stats.trim_mean(x, 0.25)`` that rliable uses).
* ``stratified_bootstrap_ci(strata, statistic)``: a percentile bootstrap confidence interval where
  each stratum (e.g. the runs of one task) is resampled with replacement on its own and the
  statistic is taken over the resampled strata together (rliable's ``StratifiedBootstrap``).
  A fixed ``seed`` makes the interval the same on every call.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

Statistic = Callable[..., np.ndarray]  # statistic(array, axis=k) -> array without axis k


def iqm(scores: ArrayLike, axis: int | None = None) -> np.ndarray | float:
    """Interquartile mean of ``scores`` (all of them when ``axis`` is None, else along ``axis``)."""
    a = np.asarray(scores, dtype=float)
    if axis is None:
        a, axis = a.ravel(), 0
    a = np.moveaxis(a, axis, -1)
    n = a.shape[-1]
    if n == 0:
        raise ValueError("iqm of no scores")
    if not np.all(np.isfinite(a)):
        raise ValueError("iqm needs finite scores")
    cut = int(0.25 * n)
    middle = np.sort(a, axis=-1)[..., cut:n - cut]
    out = middle.mean(axis=-1)
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class Interval:
    """A point estimate and its confidence interval ``[low, high]``."""

    point: float
    low: float
    high: float


def stratified_bootstrap_ci(strata: Sequence[ArrayLike], statistic: Statistic = iqm, reps: int = 2000,
                            confidence: float = 0.95, seed: int = 0) -> Interval:
    """``statistic`` of all strata together, with a percentile CI from ``reps`` stratified resamples.

    Each resample draws, for every stratum of n scores, n of its scores with replacement; the
    statistic is then taken over the concatenated draws. ``statistic(array, axis=1)`` must reduce
    a (reps, n) array to (reps,) (``iqm``, ``np.mean`` and ``np.median`` do).
    """
    arrays = [np.asarray(s, dtype=float).ravel() for s in strata]
    if not arrays or any(a.size == 0 for a in arrays):
        raise ValueError("every stratum needs at least one score")
    if any(not np.all(np.isfinite(a)) for a in arrays):
        raise ValueError("the bootstrap needs finite scores")
    if reps < 1 or not 0.0 < confidence < 1.0:
        raise ValueError(f"reps must be >= 1 and confidence in (0, 1), got {reps}, {confidence}")
    rng = np.random.default_rng(seed)
    draws = np.concatenate([a[rng.integers(0, a.size, size=(reps, a.size))] for a in arrays], axis=1)
    stats = np.asarray(statistic(draws, axis=1), dtype=float)
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(stats, [tail, 1.0 - tail])
    point = float(statistic(np.concatenate(arrays)[None, :], axis=1)[0])
    return Interval(point, float(low), float(high))
