"""The compiled sine fits (lfwbatch/metrics/_sinefit.py) against independent references:
scipy's least_squares for the four-parameter fit, numpy's lstsq for the linear one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from lfwbatch.metrics import _sinefit

FS = 2048.0


def rows(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centred time [s], rows of noisy and distorted sines near 150 Hz, true frequencies
    [Hz]), offsets removed as the validation does."""
    rng = np.random.default_rng(seed)
    t = (np.arange(n) - 0.5 * (n - 1)) / FS
    f = 150.0 + rng.uniform(-0.3, 0.3, 6)
    x = np.stack(
        [
            (1.0 + k) * np.cos(2 * np.pi * f[k] * t + 0.7 * k)
            + 0.2 * k * np.cos(2 * np.pi * 2 * f[k] * t)  # a harmonic
            + 0.05 * k * rng.standard_normal(n)  # noise
            + (0.3 * np.clip(t / t[-1], 0, 1) * np.cos(2 * np.pi * f[k] * t) if k == 5 else 0.0)
            for k in range(6)
        ]
    )
    return t, x - x.mean(axis=1, keepdims=True), f


def reference(t: np.ndarray, x: np.ndarray, f_start: float) -> tuple[float, float]:
    """(frequency [Hz], its standard error [Hz]) of the four-parameter least-squares fit by
    scipy (trust region, tolerances at round-off)."""
    w0 = 2 * np.pi * f_start
    c, s = np.cos(w0 * t), np.sin(w0 * t)
    a, b, off = np.linalg.lstsq(np.stack([c, s, np.ones_like(t)], axis=1), x, rcond=None)[0]

    def resid(p):
        return p[0] * np.cos(p[3] * t) + p[1] * np.sin(p[3] * t) + p[2] - x

    fit = least_squares(resid, [a, b, off, w0], xtol=1e-15, ftol=1e-15, gtol=1e-15, x_scale="jac")
    dof = t.size - 4
    cov = np.linalg.inv(fit.jac.T @ fit.jac) * (2 * fit.cost) / dof
    return fit.x[3] / (2 * np.pi), math.sqrt(cov[3, 3]) / (2 * np.pi)


@pytest.mark.parametrize("gap", [False, True])
def test_gauss_newton_finds_the_least_squares_frequency(gap):
    """Each row's frequency is scipy's least-squares optimum to well within the stopping
    rule's 1e-3 of its standard error (here 2e-3: the last step's remainder), on a uniform
    grid (angle-addition sines) and with a gap (direct sines)."""
    n = 3000
    t, x, f_true = rows(n, 1)
    if gap:
        keep = np.r_[0:1200, 1260:n]
        t, x = t[keep], np.ascontiguousarray(x[:, keep])
    step = 0.0 if gap else 1.0 / FS
    span = FS / n
    start = np.full(6, 150.0)
    freq, its = np.empty(6), np.empty(6, dtype=np.int64)
    _sinefit.gauss_newton(t, x, start, start, span, step, freq, its)
    assert np.all((its >= 2) & (its < _sinefit.MAX_ITER))
    for k in range(6):
        f_ref, se = reference(t, x[k], 150.0)
        assert abs(freq[k] - f_true[k]) < 0.05  # [Hz] the right minimum
        assert abs(freq[k] - f_ref) <= 2e-3 * se + 1e-12 * f_ref, (k, freq[k] - f_ref, se)


def test_gauss_newton_on_a_clean_sine_is_exact_and_fails_where_it_should():
    """A noise-free sine: the frequency to 1e-10 relative; a row of zeros or a constant
    gives NaN without an iteration; a seed the fit leaves by more than the span gives NaN."""
    n = 4096
    t = (np.arange(n) - 0.5 * (n - 1)) / FS
    f = 151.37
    x = np.stack([2.5 * np.cos(2 * np.pi * f * t + 1.1), np.zeros(n), np.full(n, 3.0)])
    x = np.vstack([x, x[:1]])
    start = np.array([151.2, 151.2, 151.2, 155.0])
    seed = np.array([151.2, 151.2, 151.2, 160.0])  # the last: 160 ± 0.5 Hz excludes 151.37
    freq, its = np.empty(4), np.empty(4, dtype=np.int64)
    _sinefit.gauss_newton(t, x, start, seed, FS / n, 1.0 / FS, freq, its)
    assert freq[0] == pytest.approx(f, rel=1e-10)
    assert np.isnan(freq[1:]).all()
    assert its[1] == 0 and its[2] == 0 and its[3] >= 1


@pytest.mark.parametrize("gap", [False, True])
def test_linear_fits_are_numpys_least_squares(gap):
    """Each row at its own frequency (rows sharing one keep its sines): coefficients and
    residual sum of squares as numpy's lstsq to 1e-12 of their scale; NaN for a
    non-finite frequency."""
    n = 2500
    t, x, _ = rows(n, 2)
    x = x + np.arange(6)[:, None]  # offsets back: the third coefficient
    if gap:
        keep = np.r_[0:700, 750:n]
        t, x = t[keep], np.ascontiguousarray(x[:, keep])
    f = np.array([150.0, 150.0, 152.0, np.nan, 150.0, 149.5])
    coefs, rss = np.empty((6, 3)), np.empty(6)
    _sinefit.linear_fits(t, x, f, 0.0 if gap else 1.0 / FS, coefs, rss)
    assert np.isnan(coefs[3]).all() and np.isnan(rss[3])
    for k in (0, 1, 2, 4, 5):
        w = 2 * np.pi * f[k]
        design = np.stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)], axis=1)
        ref, res, *_ = np.linalg.lstsq(design, x[k], rcond=None)
        np.testing.assert_allclose(coefs[k], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        assert rss[k] == pytest.approx(res[0], rel=1e-10)
