"""Quickest change detection on scalar streams (Page 1954; Lorden 1971; Shiryaev 1963;
Roberts 1966; Lai 1998, "Information bounds and quick detection of parameter changes";
REFERENCE.md sec. 5).

Every detector has ``update(x) -> bool`` (True when it declares a change), ``statistic``,
``change_time`` (its estimate of the change point, as a sample index), ``alarm_time`` and
``reset()``. Samples are indexed from 0 in the order they are given.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Cusum",
    "MeanChange",
    "MeanShiftGLR",
    "ShiryaevRoberts",
    "calibrate_threshold",
    "cusum_threshold",
    "mean_change_f",
]


def _check_positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive number; got {value!r}")
    return float(value)


class _Detector:
    threshold: float

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget every sample; the next one is index 0."""
        self.n = 0
        self.statistic = 0.0
        self.change_time: int | None = None
        self.alarm_time: int | None = None

    def _finite(self, x: float) -> float:
        x = float(x)
        if not math.isfinite(x):
            raise ValueError(f"samples must be finite; got {x!r} at index {self.n}")
        return x

    def run(self, samples: np.ndarray) -> int | None:
        """Feed samples until the first alarm; return its index (None if none)."""
        for x in np.asarray(samples, dtype=np.float64).ravel():
            if self.update(x):
                return self.alarm_time
        return None

    def update(self, x: float) -> bool:  # pragma: no cover - overridden
        raise NotImplementedError


class _KnownShift(_Detector):
    """A detector of a known shift of a Gaussian mean from mu0 to mu1."""

    def __init__(self, *, mu0: float, mu1: float, sigma: float, threshold: float) -> None:
        if mu0 == mu1:
            raise ValueError("mu0 and mu1 must differ: the change must change the mean")
        self.mu0, self.mu1 = float(mu0), float(mu1)
        self.sigma = _check_positive("sigma", sigma)
        self.threshold = _check_positive("threshold", threshold)
        super().__init__()

    @property
    def kl(self) -> float:
        """Kullback-Leibler divergence of the post- from the pre-change density per sample."""
        return (self.mu1 - self.mu0) ** 2 / (2 * self.sigma**2)

    def _llr(self, x: float) -> float:
        """``log L(x) = (mu1 - mu0) / sigma^2 (x - (mu0 + mu1) / 2)``."""
        return (self.mu1 - self.mu0) / self.sigma**2 * (x - 0.5 * (self.mu0 + self.mu1))


class Cusum(_KnownShift):
    """Page's CUSUM for a known pre- and post-change Gaussian mean.

    ``W_n = max(0, W_{n-1} + log L(x_n))`` with the log-likelihood ratio
    ``log L(x) = (mu1 - mu0) / sigma^2 (x - (mu0 + mu1) / 2)``; alarm when ``W_n >= threshold``.
    Lorden-optimal; the mean time to a false alarm is at least ``e^threshold``
    (:func:`cusum_threshold`) and the delay about ``threshold / KL`` with
    ``KL = (mu1 - mu0)^2 / (2 sigma^2)``.

    Parameters
    ----------
    mu0, mu1 : float
        Means before and after the change.
    sigma : float
        Noise standard deviation.
    threshold : float
        b.

    Examples
    --------
    >>> detector = Cusum(mu0=0.0, mu1=1.0, sigma=1.0, threshold=5.0)
    >>> detector.run(np.r_[np.zeros(50), np.ones(50)])
    59
    >>> detector.change_time
    50
    """

    def reset(self) -> None:
        super().reset()
        self._start = 0

    def update(self, x: float) -> bool:
        """Add one observation ``x`` to the statistic (Page's recursion).

        Returns
        -------
        bool
            True when the statistic has reached the threshold (a change is declared).
        """
        x = self._finite(x)
        step = self._llr(x)
        if self.statistic + step <= 0:
            self.statistic = 0.0
            self._start = self.n + 1  # the change, if any, starts after this sample
        else:
            self.statistic += step
        self.n += 1
        if self.statistic >= self.threshold and self.alarm_time is None:
            self.alarm_time, self.change_time = self.n - 1, self._start
            return True
        return self.alarm_time is not None


class ShiryaevRoberts(_KnownShift):
    """Shiryaev-Roberts: ``R_n = (1 + R_{n-1}) L(x_n)``, alarm when ``log R_n >= threshold``
    (kept in log space). Its mean time to false alarm is about ``e^threshold`` (Pollak 1987:
    E_inf[T] = A / xi with xi <= 1 the overshoot constant, so e^b is a conservative estimate)."""

    def reset(self) -> None:
        super().reset()
        self.statistic = -math.inf  # log R_0 = log 0

    def update(self, x: float) -> bool:
        """Add one observation ``x`` to the statistic (log R_n = log(1 + R_{n-1}) + log L(x)).

        Returns
        -------
        bool
            True when the statistic has reached the threshold (a change is declared).
        """
        x = self._finite(x)
        self.statistic = float(np.logaddexp(0.0, self.statistic)) + self._llr(x)  # log((1 + R) L)
        self.n += 1
        if self.statistic >= self.threshold and self.alarm_time is None:
            self.alarm_time = self.n - 1
            self.change_time = None  # SR averages over change points rather than picking one
            return True
        return self.alarm_time is not None


class MeanShiftGLR(_Detector):
    """Window-limited generalised likelihood ratio for a change of unknown size in the mean of a
    Gaussian stream with known pre-change mean and variance (Lai 1998).

    ``statistic = max_{n - window < k <= n} (S_n - S_{k-1})^2 / (2 sigma^2 (n - k + 1))`` with
    ``S`` the cumulative sum of ``x - mu0``; ``change_time`` is the maximising k.

    Parameters
    ----------
    mu0 : float
    sigma : float
    threshold : float
    window : int
        Largest span of samples searched for the change (bounded memory).
    two_sided : bool
        Changes up and down (True) or only up.
    """

    def __init__(self, *, mu0: float, sigma: float, threshold: float, window: int = 100, two_sided: bool = False) -> None:
        self.mu0 = float(mu0)
        self.sigma = _check_positive("sigma", sigma)
        self.threshold = _check_positive("threshold", threshold)
        if not (isinstance(window, int) and window >= 1):
            raise ValueError(f"window must be a positive int; got {window!r}")
        self.window, self.two_sided = window, two_sided
        super().__init__()

    def reset(self) -> None:
        super().reset()
        self._values: deque[float] = deque(maxlen=self.window)

    def update(self, x: float) -> bool:
        """Add one observation ``x`` to the window and recompute the statistic.

        Returns
        -------
        bool
            True when the statistic has reached the threshold (a change is declared).
        """
        x = self._finite(x)
        self._values.append(x - self.mu0)
        self.n += 1
        tail = np.cumsum(np.asarray(self._values)[::-1])  # S_n - S_{k-1} for k = n, n-1, ...
        spans = np.arange(1, len(tail) + 1)
        scores = tail**2 / (2 * self.sigma**2 * spans)
        if not self.two_sided:
            scores = np.where(tail > 0, scores, 0.0)
        best = int(np.argmax(scores))
        self.statistic = float(scores[best])
        if self.statistic >= self.threshold and self.alarm_time is None:
            self.alarm_time, self.change_time = self.n - 1, self.n - 1 - best
            return True
        return self.alarm_time is not None


@dataclass(frozen=True, kw_only=True)
class MeanChange:
    """Result of :func:`mean_change_f`: the F-statistic of the best split, where it is, the
    two means, and ``2 log Lambda`` of the split against no change."""

    f: float
    change_time: int
    mean_before: float
    mean_after: float
    log_likelihood_ratio2: float


def mean_change_f(samples: np.ndarray, *, min_segment: int = 2) -> MeanChange:
    """Test a change in mean with unknown means and variance (REFERENCE.md sec. 5, Eqn 8 of the
    supplement of Lao & Sundaramoorthi 2017).

    For each split ``t_c`` the residual sums of squares of one mean (RSS0) and of two means
    (RSS1) give ``F = (RSS0 - RSS1) / (RSS1 / (t - 2))``, with ``RSS0 - RSS1 =
    t_c (t - t_c) / t (mean_before - mean_after)^2``; the split with the largest F is returned,
    with ``2 log Lambda = t log(1 + F / (t - 2))``.

    Parameters
    ----------
    samples : ndarray, shape (t,)
    min_segment : int
        Fewest samples on each side of a split.

    Examples
    --------
    >>> result = mean_change_f(np.r_[np.zeros(10), np.ones(10)] + np.tile([0.1, -0.1], 10))
    >>> result.change_time, round(result.mean_after - result.mean_before, 2)
    (10, 1.0)
    """
    x = np.asarray(samples, dtype=np.float64).ravel()
    t = len(x)
    if not np.isfinite(x).all():
        raise ValueError("samples must be finite")
    if t < 2 * min_segment + 1 or t < 3:
        raise ValueError(f"need at least {max(2 * min_segment + 1, 3)} samples; got {t}")
    split = np.arange(min_segment, t - min_segment + 1)
    c = np.cumsum(x)
    before = c[split - 1] / split
    after = (c[-1] - c[split - 1]) / (t - split)
    explained = split * (t - split) / t * (before - after) ** 2  # RSS0 - RSS1
    rss0 = float(((x - x.mean()) ** 2).sum())
    rss1 = np.maximum(rss0 - explained, 1e-300)
    f = explained / (rss1 / (t - 2))
    best = int(np.argmax(f))
    return MeanChange(
        f=float(f[best]),
        change_time=int(split[best]),
        mean_before=float(before[best]),
        mean_after=float(after[best]),
        log_likelihood_ratio2=float(t * np.log1p(f[best] / (t - 2))),
    )


def cusum_threshold(mean_time_to_false_alarm: float) -> float:
    """The CUSUM threshold whose mean time to a false alarm is at least the target:
    ``b = log(ARL)`` (Lorden 1971: ``E_inf[T] >= e^b``)."""
    arl = _check_positive("mean_time_to_false_alarm", mean_time_to_false_alarm)
    if arl <= 1:
        raise ValueError(f"mean_time_to_false_alarm must exceed 1 sample; got {arl!r}")
    return math.log(arl)


def calibrate_threshold(
    make_detector: Callable[[float], _Detector],
    null_samples: Callable[[np.random.Generator, int], np.ndarray],
    mean_time_to_false_alarm: float,
    *,
    runs: int = 200,
    horizon: int | None = None,
    rng: np.random.Generator | int | None = None,
) -> float:
    """Threshold whose mean time to a false alarm on null (no-change) data reaches the target,
    by simulation and bisection (for detectors without a closed-form bound).

    Parameters
    ----------
    make_detector : callable
        ``make_detector(threshold)`` returns a fresh detector.
    null_samples : callable
        ``null_samples(rng, n)`` draws n samples without a change.
    mean_time_to_false_alarm : float
        Target, in samples.
    runs : int
        Simulated streams per candidate threshold.
    horizon : int, optional
        Length of each stream (default 10 x the target); a stream without alarm counts as
        ``horizon`` (a lower bound on its run length).
    rng : Generator, int or None

    Returns
    -------
    float
    """
    target = _check_positive("mean_time_to_false_alarm", mean_time_to_false_alarm)
    rng = np.random.default_rng(rng)
    horizon = int(horizon or 10 * target)
    streams = [null_samples(rng, horizon) for _ in range(runs)]

    def mean_run_length(threshold: float) -> float:
        lengths = []
        for stream in streams:
            alarm = make_detector(threshold).run(stream)
            lengths.append(horizon if alarm is None else alarm + 1)
        return float(np.mean(lengths))

    low, high = 1e-3, 1.0
    while mean_run_length(high) < target:
        low, high = high, 2 * high
        if high > 1e6:
            raise ValueError("no threshold reaches the target mean time to false alarm")
    for _ in range(30):
        middle = 0.5 * (low + high)
        if mean_run_length(middle) < target:
            low = middle
        else:
            high = middle
        if high - low < 1e-3 * high:
            break
    return high
