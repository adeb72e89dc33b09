"""Quickest change detection: known properties on simulated Gaussian streams."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack.detection import Cusum, MeanShiftGLR, ShiryaevRoberts, calibrate_threshold, cusum_threshold, mean_change_f


def _run_lengths(make, rng, runs, horizon):
    lengths = []
    for _ in range(runs):
        alarm = make().run(rng.normal(0.0, 1.0, horizon))
        lengths.append(horizon if alarm is None else alarm + 1)
    return np.array(lengths)


@pytest.mark.parametrize("b", [2.0, 3.0])
def test_cusum_mean_time_to_false_alarm_is_at_least_e_to_the_b(b):
    rng = np.random.default_rng(0)
    lengths = _run_lengths(lambda: Cusum(mu0=0, mu1=1, sigma=1, threshold=b), rng, 400, 4000)
    assert lengths.mean() >= np.exp(b)  # Lorden 1971
    assert cusum_threshold(np.exp(b)) == pytest.approx(b)


def test_cusum_delay_is_about_b_over_kl():
    rng = np.random.default_rng(1)
    b, mu1 = 8.0, 1.0
    delays = []
    for _ in range(300):
        detector = Cusum(mu0=0, mu1=mu1, sigma=1, threshold=b)
        alarm = detector.run(np.r_[rng.normal(0, 1, 100), rng.normal(mu1, 1, 200)])
        if alarm is not None and alarm >= 100:
            delays.append(alarm - 100 + 1)
    kl = mu1**2 / 2
    # delay ~ b / KL (Lorden): the overshoot adds, a statistic already above 0 at the change
    # subtracts; measured 15.9 for b / KL = 16
    assert 0.8 * b / kl <= np.mean(delays) <= 1.3 * b / kl
    assert Cusum(mu0=0, mu1=mu1, sigma=1, threshold=b).kl == kl


def test_cusum_estimates_the_change_time():
    detector = Cusum(mu0=0, mu1=2, sigma=1, threshold=10)
    rng = np.random.default_rng(2)
    detector.run(np.r_[rng.normal(0, 1, 80), rng.normal(2, 1, 40)])
    assert abs(detector.change_time - 80) <= 3
    detector.reset()
    assert detector.n == 0 and detector.statistic == 0 and detector.alarm_time is None


def test_shiryaev_roberts_and_glr_detect_a_shift_and_stay_quiet_without_one():
    rng = np.random.default_rng(3)
    quiet = rng.normal(0, 1, 500)
    shifted = np.r_[quiet[:200], rng.normal(1.5, 1, 100)]
    for make in (lambda: ShiryaevRoberts(mu0=0, mu1=1.5, sigma=1, threshold=8.0), lambda: MeanShiftGLR(mu0=0, sigma=1, threshold=8.0, window=50)):
        assert make().run(quiet) is None
        alarm = make().run(shifted)
        assert alarm is not None and 200 <= alarm < 230
    glr = MeanShiftGLR(mu0=0, sigma=1, threshold=8.0, window=50)
    glr.run(shifted)
    assert abs(glr.change_time - 200) <= 5


def test_f_statistic_equals_its_closed_form():
    rng = np.random.default_rng(4)
    x = np.r_[rng.normal(0, 1, 30), rng.normal(1.2, 1, 25)]
    result = mean_change_f(x)
    t, k = len(x), result.change_time
    rss0 = ((x - x.mean()) ** 2).sum()
    rss1 = ((x[:k] - x[:k].mean()) ** 2).sum() + ((x[k:] - x[k:].mean()) ** 2).sum()
    assert result.f == pytest.approx((rss0 - rss1) / (rss1 / (t - 2)), rel=1e-10)
    assert result.log_likelihood_ratio2 == pytest.approx(t * np.log(1 + result.f / (t - 2)), rel=1e-10)
    # the maximising split is the best of all splits
    best = max(range(2, t - 1), key=lambda s: (rss0 - ((x[:s] - x[:s].mean()) ** 2).sum() - ((x[s:] - x[s:].mean()) ** 2).sum()))
    assert k == best
    assert abs(k - 30) <= 3


def test_calibration_by_simulation_reaches_the_target():
    target = 100.0
    threshold = calibrate_threshold(
        lambda b: MeanShiftGLR(mu0=0, sigma=1, threshold=b, window=30),
        lambda rng, n: rng.normal(0, 1, n),
        target,
        runs=60,
        rng=5,
    )
    lengths = _run_lengths(lambda: MeanShiftGLR(mu0=0, sigma=1, threshold=threshold, window=30), np.random.default_rng(6), 200, 2000)
    assert 0.6 * target <= lengths.mean() <= 2.0 * target


def test_bad_settings_raise():
    with pytest.raises(ValueError, match="mu0 and mu1 must differ"):
        Cusum(mu0=1, mu1=1, sigma=1, threshold=1)
    with pytest.raises(ValueError, match="sigma must be a positive number"):
        Cusum(mu0=0, mu1=1, sigma=0, threshold=1)
    with pytest.raises(ValueError, match="samples must be finite"):
        Cusum(mu0=0, mu1=1, sigma=1, threshold=1).update(np.nan)
    with pytest.raises(ValueError, match="need at least"):
        mean_change_f(np.zeros(3))
