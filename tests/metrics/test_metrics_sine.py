"""Amplitude ratio, phase difference and frequency: the sine fit against the thesis's FFT."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfwbatch.errors import LfwError
from lfwbatch.metrics import amplitude_phase, wrap_deg
from lfwbatch.metrics.sine import amplitude_phase_many

FS = 2048.0


def pair(n, f, amp_a, ph_a, amp_m, ph_m, off_a=0.0, off_m=0.0):
    t = np.arange(n) / FS
    actual = off_a + amp_a * np.cos(2 * np.pi * f * t + ph_a)
    model = off_m + amp_m * np.cos(2 * np.pi * f * t + ph_m)
    return actual, model


def errors(result, f, amp_a, ph_a, amp_m, ph_m):
    pd_true = math.degrees(ph_m - ph_a)
    return (
        abs(result.amplitude_ratio - amp_m / amp_a),
        abs(wrap_deg(result.phase_difference_deg - pd_true)),
        abs(result.frequency_actual_hz - f),
        abs(result.frequency_model_hz - f),
    )


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(600, 6000),
    k=st.integers(5, 200),
    frac=st.floats(0.05, 0.95),
    amp_a=st.floats(0.1, 10.0),
    amp_m=st.floats(0.1, 10.0),
    ph_a=st.floats(-math.pi, math.pi),
    ph_m=st.floats(-math.pi, math.pi),
    off_a=st.floats(-50.0, 50.0),
    off_m=st.floats(-50.0, 50.0),
    given_f0=st.booleans(),
)
def test_fit_is_exact_between_fft_bins(
    n, k, frac, amp_a, amp_m, ph_a, ph_m, off_a, off_m, given_f0
):
    f = (k + frac) * FS / n  # between two bins of the segment's own FFT
    actual, model = pair(n, f, amp_a, ph_a, amp_m, ph_m, off_a, off_m)
    result = amplitude_phase(actual, model, FS, f0=f if given_f0 else None)
    ar_err, pd_err, fa_err, fm_err = errors(result, f, amp_a, ph_a, amp_m, ph_m)
    assert ar_err <= 1e-9
    assert pd_err <= 1e-9  # [deg]
    assert fa_err <= 1e-9 and fm_err <= 1e-9  # [Hz]


def test_thesis_fft_method_has_bin_error_where_the_fit_has_none():
    n = 1024  # 0.5 s at 2048 Hz: bins of 2 Hz
    bin_hz = FS / n
    amp_a, ph_a, amp_m, ph_m = 2.0, 0.4, 1.7, -0.9
    # On a bin the thesis method is exact: it is implemented as Appendix 3 has it.
    f = 75 * bin_hz
    exact = amplitude_phase(*pair(n, f, amp_a, ph_a, amp_m, ph_m, 3.0, -1.0), FS, method="fft")
    assert max(errors(exact, f, amp_a, ph_a, amp_m, ph_m)) <= 1e-9
    for frac in (0.25, 0.37):
        f = (75 + frac) * bin_hz
        signals = pair(n, f, amp_a, ph_a, amp_m, ph_m, 3.0, -1.0)
        thesis = errors(amplitude_phase(*signals, FS, method="fft"), f, amp_a, ph_a, amp_m, ph_m)
        fit = errors(amplitude_phase(*signals, FS, method="fit"), f, amp_a, ph_a, amp_m, ph_m)
        # The FFT reads the frequency at the nearest bin, and leakage biases AR and PD.
        assert thesis[2] == pytest.approx(frac * bin_hz, abs=1e-9)
        assert thesis[3] == pytest.approx(frac * bin_hz, abs=1e-9)
        assert thesis[0] > 1e-3
        assert thesis[1] > 0.05  # [deg]
        assert max(fit) <= 1e-9


def test_fit_reads_the_fundamental_through_noise_harmonics_and_a_ramp():
    rng = np.random.default_rng(7)
    t = np.arange(int(3 * FS)) / FS
    env = np.clip(t / 0.5, 0, 1) * np.clip((3.0 - t) / 0.5, 0, 1)
    actual = 1e7 + 2e5 * env * np.cos(2 * np.pi * 150 * t + 0.3) + 3e4 * np.cos(2 * np.pi * 300 * t)
    model = 1.01e7 + 1.8e5 * env * np.cos(2 * np.pi * 150 * t + 0.5)
    actual += rng.normal(0, 1e3, t.size)
    model += rng.normal(0, 1e3, t.size)
    for f0 in (None, 150.0):
        r = amplitude_phase(actual, model, FS, f0=f0)
        assert r.amplitude_ratio == pytest.approx(0.9, abs=2e-3)
        assert r.phase_difference_deg == pytest.approx(math.degrees(0.2), abs=0.05)
        assert r.frequency_actual_hz == pytest.approx(150.0, abs=1e-3)
        assert r.frequency_model_hz == pytest.approx(150.0, abs=1e-3)


def test_nan_samples_are_left_out_of_the_fit():
    f, n = 151.3, 4000
    actual, model = pair(n, f, 1.0, 0.2, 1.2, 1.0)
    actual[100:180] = np.nan
    model[2000:2003] = np.nan
    r = amplitude_phase(actual, model, FS)
    assert max(errors(r, f, 1.0, 0.2, 1.2, 1.0)) <= 1e-9
    # The FFT method treats them as the mean: still near, no longer exact.
    r_fft = amplitude_phase(actual, model, FS, method="fft")
    assert r_fft.amplitude_ratio == pytest.approx(1.2, rel=0.05)


def test_phase_difference_is_model_minus_actual_wrapped():
    f, n = 100.0, 2048
    lead = amplitude_phase(*pair(n, f, 1.0, 0.0, 1.0, math.radians(30.0)), FS)
    assert lead.phase_difference_deg == pytest.approx(30.0, abs=1e-9)
    wrapped = amplitude_phase(*pair(n, f, 1.0, math.radians(-170.0), 1.0, math.radians(170.0)), FS)
    assert wrapped.phase_difference_deg == pytest.approx(-20.0, abs=1e-9)
    assert wrap_deg(180.0) == -180.0 and wrap_deg(-180.0) == -180.0 and wrap_deg(540.0) == -180.0


def test_no_oscillation_or_too_few_samples_gives_nan():
    flat = amplitude_phase(np.full(1000, 5.0), np.full(1000, 5.0), FS)
    assert all(math.isnan(v) for v in vars(flat).values())
    short = amplitude_phase(np.ones(5), np.ones(5), FS)
    assert math.isnan(short.amplitude_ratio)


def test_bad_arguments_are_refused():
    x = np.cos(np.arange(100.0))
    with pytest.raises(LfwError, match="unknown amplitude_phase method 'welch'"):
        amplitude_phase(x, x, FS, method="welch")
    with pytest.raises(LfwError, match="positive number of Hz"):
        amplitude_phase(x, x, 0.0)
    with pytest.raises(LfwError, match="Nyquist frequency 1024 Hz"):
        amplitude_phase(x, x, FS, f0=2000.0)
    with pytest.raises(LfwError, match="same number of samples"):
        amplitude_phase(x, x[:-1], FS)


@pytest.mark.parametrize("f0", [50.3, None])
def test_pairs_fitted_together_give_each_pair_fitted_alone(f0):
    """The validation's batched fits: noisy and harmonic pairs, one with lost samples (a
    group of its own) and one too short, each as :func:`amplitude_phase` gives it."""
    rng = np.random.default_rng(14)
    n, f = 3000, 50.3
    pairs = []
    for k in range(6):
        a, m = pair(n, f * (1 + 1e-3 * k), 1.0 + k, 0.1 * k, 0.9 + k, 0.2 - 0.1 * k, 3.0, -k)
        a = a + 0.05 * rng.standard_normal(n) + 0.1 * np.cos(2 * np.pi * 3 * f * np.arange(n) / FS)
        pairs.append((a, m))
    gappy = pairs[2][0].copy()
    gappy[500:540] = np.nan
    pairs += [(gappy, pairs[2][1]), (np.ones(5), np.ones(5))]
    together = amplitude_phase_many(pairs, FS, f0=f0)
    for (a, m), got in zip(pairs, together, strict=True):
        alone = amplitude_phase(a, m, FS, f0=f0)
        np.testing.assert_allclose(
            [getattr(got, k) for k in got.__dataclass_fields__],
            [getattr(alone, k) for k in alone.__dataclass_fields__],
            rtol=1e-12, atol=1e-12,
        )  # fmt: skip
