"""The scipy-free signal kernels (lfwbatch.dsp) against scipy's own functions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.ndimage import maximum_filter1d
from scipy.signal import butter, sosfiltfilt, sosfreqz

from lfwbatch.dsp import filters, spline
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
