"""The scipy-free signal kernels (lfwbatch.dsp) against scipy's own functions, and the noise
measurement against noise of known rms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.ndimage import maximum_filter1d
from scipy.signal import butter, hilbert, sosfiltfilt, sosfreqz

from lfwbatch.dsp import filters, spline
from lfwbatch.dsp.analytic import quadrature
from lfwbatch.dsp.noise import white_noise_rms
from lfwbatch.dsp.running import running_max


@pytest.mark.parametrize("width", [1, 2, 3, 10, 101])
def test_running_max_is_scipys_trailing_and_centred_windows(width):
    x = np.random.default_rng(width).normal(size=1000)
    trailing = maximum_filter1d(x, size=width, origin=(width - 1) // 2, mode="constant")
    np.testing.assert_array_equal(running_max(x, width, before=width - 1, fill=0.0), trailing)
    centred = maximum_filter1d(x, size=width, mode="nearest")
    np.testing.assert_array_equal(running_max(x, width, before=width // 2), centred)


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5, 8])
@pytest.mark.parametrize(("corner_hz", "rate_hz"), [(100.0, 2048.0), (100.0, 4096.0), (37.5, 1e3)])
def test_butterworth_and_zero_phase_filter_are_scipys(order, corner_hz, rate_hz):
    ours = filters.butter_highpass(order, corner_hz, rate_hz)
    theirs = butter(order, corner_hz, btype="highpass", fs=rate_hz, output="sos")
    _, h_ours = sosfreqz(ours, worN=512, fs=rate_hz)
    _, h_theirs = sosfreqz(theirs, worN=512, fs=rate_hz)
    np.testing.assert_allclose(h_ours, h_theirs, rtol=0, atol=1e-13)
    t = np.arange(3000) / rate_hz
    x = 5 * np.sin(2 * np.pi * 50 * t) + np.random.default_rng(order).normal(size=t.size)
    y = sosfiltfilt(theirs, x)
    np.testing.assert_allclose(filters.sosfiltfilt(ours, x), y, rtol=0, atol=1e-13 * abs(y).max())


def test_natural_cubic_spline_is_scipys_inside_and_beyond_the_knots():
    rng = np.random.default_rng(3)
    t, y = np.sort(rng.uniform(0, 1, 50)), rng.normal(size=50)
    at = np.linspace(-0.1, 1.1, 777)
    expected = CubicSpline(t, y, bc_type="natural")(at)
    np.testing.assert_allclose(spline.natural_cubic_spline(t, y, at), expected, atol=1e-12)


def test_white_noise_rms_recovers_noise_and_quantisation_under_a_trend():
    """White noise of rms 1 on a ramp and a slow sine, quantised in steps of 0.5: the
    measured rms is sqrt(1 + 0.5^2/12) (uniform quantisation error's variance LSB^2/12)."""
    rng = np.random.default_rng(7)
    t = np.arange(8000) / 2048.0
    x = 40.0 * t + 30.0 * np.sin(2 * np.pi * 2.0 * t) + rng.normal(0.0, 1.0, t.size)
    x = 0.5 * np.round(x / 0.5)
    still = np.ones(t.size, dtype=bool)
    assert white_noise_rms(x, still) == pytest.approx(np.sqrt(1 + 0.25 / 12), rel=0.03)


def test_white_noise_rms_uses_only_the_marked_finite_samples():
    rng = np.random.default_rng(8)
    x = rng.normal(0.0, 2.0, 4000)
    where = np.zeros(x.size, dtype=bool)
    where[:2000] = True
    x[2000:] = 1e6 * np.sin(np.arange(2000))  # unmarked: must not count
    x[100:110] = np.nan
    assert white_noise_rms(x, where) == pytest.approx(2.0, rel=0.05)
    assert white_noise_rms(x, np.zeros(x.size, dtype=bool)) is None


@pytest.mark.parametrize("n", [1, 2, 7, 1000, 1001])
def test_quadrature_is_scipys_hilbert_imaginary_part(n):
    x = np.random.default_rng(n).normal(size=n) + np.cos(np.arange(n) * 0.3)
    np.testing.assert_allclose(quadrature(x), np.imag(hilbert(x)), rtol=0, atol=1e-12)


def test_quadrature_of_a_cosine_is_its_sine():
    """H(cos) = sin for a whole number of cycles (the definition, not scipy)."""
    t = np.arange(4096) / 4096.0
    np.testing.assert_allclose(quadrature(np.cos(2 * np.pi * 37 * t)),
                               np.sin(2 * np.pi * 37 * t), atol=1e-12)  # fmt: skip


def test_a_widened_mask_covers_each_true_sample_before_and_after_by_its_own_count():
    from lfwbatch.dsp.masks import widen

    rng = np.random.default_rng(5)
    for _ in range(200):
        n, before, after = (
            int(rng.integers(1, 50)),
            int(rng.integers(0, 6)),
            int(rng.integers(0, 6)),
        )
        mask = rng.random(n) < 0.1
        brute = np.zeros(n, dtype=bool)
        for j in np.flatnonzero(mask):
            brute[max(j - before, 0) : j + after + 1] = True
        assert (widen(mask, before, after) == brute).all()
