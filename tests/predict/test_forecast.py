"""Trend, CUSUM and forecast on constructed series with a known answer."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.predict.forecast import ForecastSettings, crossing, fit_growth, forecast
from lfwbatch.predict.trend import TrendSettings, baseline, cusum, departure, trailing_median


def test_trailing_median_uses_only_the_past_and_skips_nan():
    v = np.array([1.0, np.nan, 3.0, 100.0, 5.0])
    out = trailing_median(v, 3)
    np.testing.assert_array_equal(out, [1.0, 1.0, 2.0, 3.0, 5.0])


def test_baseline_is_robust_to_an_odd_weld():
    rng = np.random.default_rng(1)
    v = 2.0 + rng.normal(0, 0.1, 48)
    v[5] = 50.0
    b = baseline(v, TrendSettings(baseline_welds=48))
    assert b.level == pytest.approx(2.0, abs=0.05)
    assert b.sigma == pytest.approx(0.1, rel=0.3)


def test_cusum_finds_a_step_and_stays_quiet_on_noise():
    rng = np.random.default_rng(2)
    z = rng.normal(0, 1, 600)
    assert cusum(z, 1.0, 10.0) == []
    z[300:] += 3.0
    alarms = cusum(z, 1.0, 10.0)
    assert len(alarms) == 1
    a = alarms[0]
    assert a.direction == 1 and 295 <= a.change <= 303 and a.alarm <= 310


def test_linear_growth_forecasts_its_known_crossing_and_the_interval_covers_it():
    t = np.arange(200.0)
    covered = linear = 0
    runs = 30
    for seed in range(runs):
        rng = np.random.default_rng(seed)
        y = 0.01 * t + rng.normal(0, 0.05, t.size)  # reaches 3.0 at weld 300
        fc = forecast(t, y, 3.0, settings=ForecastSettings(bootstrap=60, seed=seed))
        assert fc.confident
        assert fc.weld == pytest.approx(300, rel=0.05)
        covered += fc.low <= 300 <= fc.high
        linear += fc.fit.model == "linear"
    # BIC picks the line on straight data (a quadratic now and then, by chance)
    assert linear >= 0.8 * runs
    # an 80 % interval: 24 of 30 expected; 18-30 holds with probability > 0.99
    assert covered >= 18


def test_accelerating_growth_picks_the_quadratic():
    rng = np.random.default_rng(5)
    t = np.arange(200.0)
    y = 5e-5 * t**2 + rng.normal(0, 0.02, t.size)  # reaches 4.5 at weld 300
    fc = forecast(t, y, 4.5, settings=ForecastSettings(bootstrap=100, seed=6))
    assert fc.fit.model == "quadratic"
    assert fc.weld == pytest.approx(300, rel=0.05)
    assert fc.low <= 300 <= fc.high


def test_flat_noise_is_not_a_confident_forecast():
    rng = np.random.default_rng(7)
    t = np.arange(300.0)
    y = rng.normal(0, 0.05, t.size)
    fc = forecast(t, y, 0.5, settings=ForecastSettings(bootstrap=100, seed=8))
    assert not fc.confident


def test_a_step_found_by_cusum_is_kept_and_a_smooth_trend_is_not_cut():
    rng = np.random.default_rng(9)
    t = np.arange(300.0)
    y = 0.002 * t + rng.normal(0, 0.05, t.size)
    y[150:] += 1.0  # a valve modification
    alarms = cusum(y / 0.05, 1.0, 10.0)
    fit = fit_growth(t, y, alarms)
    assert len(fit.steps) == 1 and abs(fit.steps[0] - 150) <= 3
    assert fit.coef[-1] == pytest.approx(1.0, abs=0.05)
    smooth = 0.002 * t + rng.normal(0, 0.05, t.size)
    assert fit_growth(t, smooth, cusum(smooth / 0.05, 1.0, 10.0)).steps == ()


def test_crossing_interpolates_between_welds():
    fit = fit_growth(np.arange(10.0), np.arange(10.0))  # y = t exactly
    assert crossing(fit, 12.5, 9.0, 20.0) == pytest.approx(12.5, abs=1e-6)
    assert crossing(fit, 100.0, 9.0, 20.0) is None


def test_the_forecast_is_deterministic_for_a_seed():
    rng = np.random.default_rng(10)
    t = np.arange(150.0)
    y = 0.01 * t + rng.normal(0, 0.05, t.size)
    a = forecast(t, y, 3.0, settings=ForecastSettings(bootstrap=50, seed=1))
    b = forecast(t, y, 3.0, settings=ForecastSettings(bootstrap=50, seed=1))
    assert (a.weld, a.low, a.high) == (b.weld, b.low, b.high)


def test_departure_grows_with_wear_where_the_rms_would_first_fall():
    # a built-in mismatch of -0.5 (in phase) that wear pushes the other way: the RMS
    # |-0.5 + wear| falls to 0 before it grows; the change from the baseline grows at once
    wear = np.concatenate([np.zeros(48), np.linspace(0.0, 1.5, 100)])
    c1, c2 = -0.5 + wear, np.zeros_like(wear)
    change = departure(c1, c2, TrendSettings(baseline_welds=48))
    np.testing.assert_allclose(change, wear, atol=1e-12)
    rms = np.abs(c1)
    assert rms[48 + 30] < rms[0]  # the RMS dips


def _huber_one_row(x, y, iterations=6, c=1.345):
    """Huber IRLS of one series by weighted lstsq, step by step (the reference)."""
    coef = np.linalg.lstsq(x, y, rcond=None)[0]
    for _ in range(iterations):
        r = y - x @ coef
        scale = max(1.4826 * float(np.median(np.abs(r - np.median(r)))), 1e-12)
        a = np.abs(r) / (c * scale)
        sw = np.sqrt(np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-12)))
        coef = np.linalg.lstsq(x * sw[:, None], y * sw, rcond=None)[0]
    return coef


@pytest.mark.parametrize("duplicate_step", [False, True])
def test_the_replicates_fitted_together_are_each_one_fitted_alone(duplicate_step):
    """The batched fit (normal equations of every row from one product) against weighted
    lstsq row by row, on a quadratic with a late onset (the worst-conditioned design) and,
    rank-deficient, two identical step columns (lstsq's minimum-norm split)."""
    from lfwbatch.predict.forecast import _robust_lstsq

    rng = np.random.default_rng(3)
    t = np.arange(400.0)
    u = np.maximum(t - 380.0, 0.0) / 400.0
    cols = [np.ones_like(t), u, u * u, (t >= 200).astype(float)]
    if duplicate_step:
        cols.append((t >= 200).astype(float))
    x = np.column_stack(cols)
    y = 0.3 + 2.0 * u + 0.2 * (t >= 200) + rng.standard_t(3, (7, t.size)) * 0.05  # outliers
    together = _robust_lstsq(x, y)[0]
    alone = np.array([_huber_one_row(x, row) for row in y])
    assert np.max(np.abs(together - alone)) <= 1e-8 * np.max(np.abs(alone))
    # one row makes a batch of its own, whose products BLAS sums in another order: the
    # same to the rounding that this design's conditioning (2e4, squared) allows
    alone_in_batch = _robust_lstsq(x, y[:1])[0]
    assert np.max(np.abs(alone_in_batch - together[:1])) <= 1e-8 * np.max(np.abs(alone))


def test_the_bootstrap_does_not_depend_on_how_its_replicates_are_batched(monkeypatch):
    """The same replicates (the seed's draws, in order) whatever the batch; a batch's size
    changes only the products' rounding."""
    import lfwbatch.predict.forecast as F

    rng = np.random.default_rng(4)
    t = np.arange(300.0)
    y = 0.004 * t + rng.normal(0, 0.05, t.size)
    settings = ForecastSettings(bootstrap=60, seed=2)
    whole = forecast(t, y, 3.0, settings=settings)
    monkeypatch.setattr(F, "BATCH_VALUES", 7 * t.size)  # 7 replicates a batch, the last 4
    batched = forecast(t, y, 3.0, settings=settings)
    assert [whole.weld, whole.low, whole.high] == pytest.approx(
        [batched.weld, batched.low, batched.high], rel=1e-12
    )
    assert (whole.crossing_fraction, whole.growth_fraction) == (
        batched.crossing_fraction,
        batched.growth_fraction,
    )
