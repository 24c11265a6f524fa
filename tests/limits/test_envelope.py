"""Forward/reverse residual-limit capture (thesis Appendix 6)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lfwbatch.errors import LimitsError
from lfwbatch.limits import envelope, forward_capture

FS = 1000.0
HOLD = 0.02
DECAY = 0.03


def two_peaks(n: int = 1000) -> np.ndarray:
    x = np.zeros(n)
    x[300] = 1.0
    x[700] = 0.8
    return x


def kernel_reference(x: np.ndarray, fs: float, hold_s: float, decay_s: float) -> np.ndarray:
    """Scalar loop over the definition y[k] = max_j x[j] g(k - j) (forward capture)."""
    hold_n = round(hold_s * fs)
    out = np.zeros(x.size)
    for k in range(x.size):
        best = 0.0
        for j in range(k + 1):
            lag = k - j
            g = 1.0 if lag <= hold_n else np.exp(-(lag - hold_n) / (fs * decay_s))
            best = max(best, abs(x[j]) * g)
        out[k] = best
    return out


def test_limit_rises_before_a_peak_and_after_it():
    env = envelope(two_peaks(), FS, HOLD, DECAY)
    hold_n = round(HOLD * FS)
    # flat at the peak for the hold time on both sides (exact: tolerance 0)
    assert np.all(env[300 - hold_n : 300 + hold_n + 1] == 1.0)
    # it already rises before the peak: 30 ms before, well above zero and below the peak
    assert 0.1 < env[300 - hold_n - 30] < 1.0
    # increasing towards the peak, decreasing after it
    assert np.all(np.diff(env[200 : 300 - hold_n + 1]) >= 0)
    assert np.all(np.diff(env[300 + hold_n : 400]) <= 0)


def test_limit_falls_between_peaks_unlike_a_running_maximum():
    x = two_peaks()
    env = envelope(x, FS, HOLD, DECAY)
    running_max = np.maximum.accumulate(x)
    assert running_max[500] == 1.0  # a running maximum stays at the first peak for good
    # between the peaks the limit falls to e^-(180-20)/30 of the first peak: < 1 %
    assert env[500] < 0.01
    # and rises again for the second peak
    assert env[700] == pytest.approx(0.8, rel=1e-12)


def test_forward_and_reverse_capture_are_mirror_images():
    rng = np.random.default_rng(3)
    x = rng.standard_normal(2000) * np.sin(np.linspace(0, 7, 2000)) ** 2
    fwd = forward_capture(x, FS, HOLD, DECAY)
    rev = forward_capture(x[::-1], FS, HOLD, DECAY)[::-1]
    env = envelope(x, FS, HOLD, DECAY)
    np.testing.assert_array_equal(env, np.maximum(fwd, rev))
    np.testing.assert_allclose(envelope(x[::-1], FS, HOLD, DECAY), env[::-1], rtol=1e-12, atol=0)
    # forward capture only rises at or after a sample, never before it
    single = np.zeros(100)
    single[50] = 1.0
    assert np.all(forward_capture(single, FS, HOLD, DECAY)[:50] == 0.0)
    assert np.all(forward_capture(single, FS, HOLD, DECAY)[50:] > 0.0)


def test_vectorised_capture_matches_scalar_loop():
    rng = np.random.default_rng(11)
    x = rng.standard_normal(300) ** 3
    for hold, decay in ((0.0, 0.005), (0.007, 0.02), (0.05, 0.001)):
        np.testing.assert_allclose(
            forward_capture(x, FS, hold, decay),
            kernel_reference(x, FS, hold, decay),
            rtol=1e-10,
            atol=0,
        )


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.integers(2, 400), elements=st.floats(-1e6, 1e6, allow_nan=False)))
def test_envelope_covers_the_signal_and_is_reversal_symmetric(x):
    env = envelope(x, FS, HOLD, DECAY)
    assert np.all(env >= np.abs(x))  # exact: each sample is its own held peak
    np.testing.assert_allclose(envelope(x[::-1], FS, HOLD, DECAY), env[::-1], rtol=1e-12, atol=0)


def test_nan_counts_as_zero_and_bad_arguments_are_errors():
    x = np.array([0.0, np.nan, 2.0, 0.0])
    assert np.all(np.isfinite(envelope(x, FS, HOLD, DECAY)))
    with pytest.raises(LimitsError, match="decay_s > 0"):
        forward_capture(x, FS, HOLD, 0.0)
    with pytest.raises(LimitsError, match="1-D"):
        envelope(np.zeros((2, 2)), FS, HOLD, DECAY)


def test_envelope_is_fast():
    import time

    x = np.random.default_rng(0).standard_normal(200_000)
    start = time.perf_counter()
    envelope(x, 2048.0, 0.025, 0.05)
    assert time.perf_counter() - start < 0.5  # 100 s of data at 2048 Hz in under 0.5 s
