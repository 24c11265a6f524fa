"""The full-band residual: the accelerometer's band above the low-pass, beside the low band.

Checked against a sinusoid's power (A²/2 per sample) rather than against the expression:
an error above the cutoff lands in the high rows only and an error below it in the low rows
only, each with the weight an error of its size has; the transducer gain, one per channel,
takes a recording's gain error out of both bands at once."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.calibrate.residual import (
    CUTOFF_HZ,
    FILTER_ORDER,
    FULL_BAND_SIGNALS,
    PHASE_WEIGHTS,
    plan_residuals,
    sensor_noise,
    weld_residual,
)
from lfwbatch.calibrate.transducers import without_calibration
from lfwbatch.channels import MODEL_OUTPUTS, PHASES
from lfwbatch.io.phases import detect_phases
from lfwbatch.machine import load_machine
from tests.modelwelds import model_weld

SIGNAL = "acceleration_m_s2"


@pytest.fixture(scope="module")
def weld_and_plan():
    weld = model_weld(0)
    return weld, plan_residuals(weld, detect_phases(weld), load_machine())


def _low(plan):
    """Where SIGNAL's low band sits in the weld's vector (the signals' low bands in order)."""
    start = sum(len(plan.low[s].index) for s in plan.signals[: plan.signals.index(SIGNAL)])
    return slice(start, start + len(plan.low[SIGNAL].index))


def _rows(plan, model, full_band=True):
    """(low rows, high rows) of SIGNAL in the weld's vector."""
    r, _ = weld_residual(plan, model, "", full_band)
    return r[_low(plan)], r[plan.size() :]


def _with_error(weld, hz, amplitude):
    model = {s: np.asarray(weld[s], dtype=float) for s in _outputs(weld)}
    model[SIGNAL] = model[SIGNAL] - amplitude * np.sin(2 * np.pi * hz * weld.time_s)
    return model


def _outputs(weld):
    return [s for s in MODEL_OUTPUTS if weld.has(s)]


def test_only_the_accelerometer_has_a_high_band_at_about_a_kilohertz(weld_and_plan):
    weld, plan = weld_and_plan
    assert FULL_BAND_SIGNALS == (SIGNAL,) and set(plan.high) == {SIGNAL}
    # at 1024 Hz over the weld, where the low bands are taken at 256 Hz
    high = len(plan.high[SIGNAL].index)
    assert high == pytest.approx(len(weld.time_s) * 1024 / weld.sample_rate_hz, rel=0.01)
    assert plan.size(True) - plan.size() == high


def test_an_error_counts_in_its_own_band_with_the_weight_of_its_size(weld_and_plan):
    weld, plan = weld_and_plan
    amplitude = 0.02 * float(np.std(weld[SIGNAL]))
    low_a, high_a = _rows(plan, _with_error(weld, 2.25 * CUTOFF_HZ, amplitude))
    low_b, high_b = _rows(plan, _with_error(weld, 0.1 * CUTOFF_HZ, amplitude))
    # recorded = model elsewhere: the rows are the error alone (but for the filter's
    # transient at the weld's two ends, where the sinusoid starts and stops)
    inner = slice(20, -20)
    assert np.linalg.norm(low_a[inner]) < 0.01 * np.linalg.norm(high_a)
    assert np.linalg.norm(high_b[inner]) < 0.01 * np.linalg.norm(low_b)
    # a sinusoid's mean square is A²/2 in either band: the same share of the std squared
    assert float(high_a @ high_a) == pytest.approx(float(low_b @ low_b), rel=0.03)
    # and that share is (A/std)²/2 times the mean phase weight (the vector's normalisation)
    weight = np.mean(np.array([PHASE_WEIGHTS[p] for p in PHASES])[plan.phase])
    expected = 0.5 * (amplitude / np.std(weld[SIGNAL])) ** 2 * weight
    assert float(low_b @ low_b) == pytest.approx(expected, rel=0.03)


def test_without_the_full_band_the_vector_is_the_low_band(weld_and_plan):
    weld, plan = weld_and_plan
    model = _with_error(weld, 450.0, 1.0)
    low, _ = weld_residual(plan, model, "", False)
    full, _ = weld_residual(plan, model, "", True)
    np.testing.assert_array_equal(low, full[: len(low)])
    assert len(full) - len(low) == len(plan.high[SIGNAL].index)


def test_a_zero_error_is_taken_out_of_the_low_band_and_leaves_the_high_band_alone(weld_and_plan):
    weld, plan = weld_and_plan
    model = {s: np.asarray(weld[s], dtype=float) for s in _outputs(weld)}
    model[SIGNAL] = model[SIGNAL] + 0.01 * float(np.std(weld[SIGNAL]))  # the zero 1 % off
    r, columns = weld_residual(plan, model, "LF60-1", True)
    (clean,) = without_calibration([r], [columns])
    high = slice(plan.size(), plan.size(True))
    assert np.linalg.norm(r[_low(plan)]) > 1e-4
    assert np.linalg.norm(clean[_low(plan)]) < 1e-3 * np.linalg.norm(r[_low(plan)])
    # a constant has nothing above the low-pass: no zero is fitted into the high band
    assert np.linalg.norm(clean[high]) < 1e-3 * np.linalg.norm(r[_low(plan)])


def test_at_five_kilohertz_the_high_band_stops_at_a_kilohertz():
    weld = model_weld(0, rate_hz=5000.0)
    plan = plan_residuals(weld, detect_phases(weld), load_machine())
    model = _with_error(weld, 1800.0, 0.02 * float(np.std(weld[SIGNAL])))  # spool-ring range
    _, high = _rows(plan, model)
    _, kept = _rows(plan, _with_error(weld, 450.0, 0.02 * float(np.std(weld[SIGNAL]))))
    # the zero-phase order-4 Butterworth at 1 kHz passes 1/(1 + 1.8^8) = 0.9 % of an
    # 1800 Hz amplitude (the weld's two ends aside, where the sinusoid starts and stops)
    assert np.linalg.norm(high[20:-20]) < 0.015 * np.linalg.norm(kept)


def test_one_gain_per_channel_takes_a_gain_error_out_of_both_bands(weld_and_plan):
    weld, plan = weld_and_plan
    model = {s: np.asarray(weld[s], dtype=float) for s in _outputs(weld)}
    model[SIGNAL] = model[SIGNAL] / 1.004  # the accelerometer reads 0.4 % high
    r, columns = weld_residual(plan, model, "LF60-1", True)
    (clean,) = without_calibration([r], [columns])
    sl = _low(plan)
    high = slice(plan.size(), plan.size(True))
    assert np.linalg.norm(r[high]) > 1e-4
    assert np.linalg.norm(clean[high]) < 1e-3 * np.linalg.norm(r[high])
    assert np.linalg.norm(clean[sl]) < 1e-3 * np.linalg.norm(r[sl])


def test_the_noise_norms_are_what_white_sensor_noise_gives_each_band(weld_and_plan):
    """White noise of the sheet's rms on every signal. The zero-phase Butterworth of order
    n = 4 passes |H|^4 = 1/(1 + (f/fc)^m)^2 of its power (m = 2n), whose integral over f
    is fc (1 - 1/m) (pi/m) / sin(pi/m); the high band (1 - |H|^2)^2 passes the whole band
    but fc (1 + 1/m) (pi/m) / sin(pi/m): the rows' squared norms are those shares of the
    plan's white-noise norms (the upper bounds they are said to be)."""
    weld, plan = weld_and_plan
    machine = load_machine()
    rng = np.random.default_rng(5)
    model = {
        s: np.asarray(weld[s], float) - sensor_noise(machine, s) * rng.standard_normal(len(weld.time_s))
        for s in _outputs(weld)
    }  # fmt: skip
    r, _ = weld_residual(plan, model, "", True)
    low, high = r[: plan.size()], r[plan.size() :]
    nyquist, n = weld.sample_rate_hz / 2, FILTER_ORDER
    one = (np.pi / (2 * n)) / np.sin(np.pi / (2 * n))  # integral of 1/(1 + x^2n)
    two = (1 - 1 / (2 * n)) * one  # of its square
    assert float(low @ low) / plan.noise_norm**2 == pytest.approx(
        CUTOFF_HZ * two / nyquist, rel=0.05
    )
    assert float(high @ high) / plan.high_noise_norm**2 == pytest.approx(
        1 - CUTOFF_HZ * (2 * one - two) / nyquist, rel=0.05
    )
