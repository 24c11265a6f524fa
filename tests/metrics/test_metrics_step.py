"""Step figures against python-control's step_info with the same thresholds."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfwbatch.errors import LfwError
from lfwbatch.metrics import step_metrics


def reference(t, y):
    return control.step_info(y, T=t, SettlingTimeThreshold=0.05, RiseTimeLimits=(0.1, 0.9))


def second_order(zeta, wn, gain, t):
    sys = control.tf([gain * wn**2], [1.0, 2.0 * zeta * wn, wn**2])
    return control.step_response(sys, T=t).outputs


def assert_agrees(ours, ref):
    assert ours.rise_time_s == pytest.approx(ref["RiseTime"], abs=1e-12)
    assert ours.settling_time_s == pytest.approx(ref["SettlingTime"], abs=1e-12)
    assert ours.overshoot_pct == pytest.approx(ref["Overshoot"], rel=1e-9, abs=1e-9)
    assert ours.peak_time_s == pytest.approx(ref["PeakTime"], abs=1e-12)


@pytest.mark.parametrize("zeta", [0.15, 0.4, 0.7, 1.0, 2.0])
@pytest.mark.parametrize("gain", [1.0, -3.5])
def test_agrees_with_python_control_on_second_order_steps(zeta, gain):
    t = np.linspace(0.0, 12.0, 4001)
    y = second_order(zeta, 2.0, gain, t)
    assert_agrees(step_metrics(t, y), reference(t, y))


@settings(max_examples=30, deadline=None)
@given(
    zeta=st.floats(0.1, 1.5),
    wn=st.floats(1.0, 40.0),
    gain=st.floats(0.1, 10.0) | st.floats(-10.0, -0.1),
)
def test_agrees_with_python_control_on_random_steps(zeta, wn, gain):
    t = np.linspace(0.0, 30.0 / (zeta * wn), 3001)
    y = second_order(zeta, wn, gain, t)
    assert_agrees(step_metrics(t, y), reference(t, y))


def test_a_step_from_an_offset_is_measured_from_its_initial_value():
    t = np.linspace(0.0, 6.0, 3001)
    y = second_order(0.3, 3.0, 1.5e-3, t)  # a position step [m]
    shifted = step_metrics(t + 2.0, y + 4e-3)  # starts at 4 mm, 2 s into a weld
    ref = reference(t, y)
    assert shifted.rise_time_s == pytest.approx(ref["RiseTime"], abs=1e-12)
    assert shifted.settling_time_s == pytest.approx(ref["SettlingTime"], abs=1e-12)
    assert shifted.overshoot_pct == pytest.approx(ref["Overshoot"], rel=1e-9)
    assert shifted.initial_value == pytest.approx(4e-3, abs=1e-15)


def test_first_order_reference_values():
    tau = 0.2
    t = np.linspace(0.0, 3.0, 300001)
    y = 1.0 - np.exp(-t / tau)
    m = step_metrics(t, y)
    # Analytic: rise tau·ln 9, settling −tau·ln 0.05 (relative to the final sample), no overshoot.
    assert m.rise_time_s == pytest.approx(tau * math.log(9.0), abs=2e-5)
    y_final = y[-1]
    assert m.settling_time_s == pytest.approx(-tau * math.log(1 - 0.95 * y_final), abs=2e-5)
    assert m.overshoot_pct == 0.0


def test_nan_samples_are_left_out():
    t = np.linspace(0.0, 10.0, 2001)
    y = second_order(0.3, 2.0, 1.0, t)
    lost = np.arange(300, 320)
    y_lost = y.copy()
    y_lost[lost] = np.nan
    keep = np.ones(t.size, bool)
    keep[lost] = False
    assert step_metrics(t, y_lost) == step_metrics(t[keep], y[keep])


def test_no_step_gives_nan_and_bad_input_is_refused():
    m = step_metrics(np.arange(10.0), np.ones(10))
    assert math.isnan(m.rise_time_s) and math.isnan(m.overshoot_pct)
    with pytest.raises(LfwError, match="same number of samples"):
        step_metrics(np.arange(3.0), np.arange(4.0))
    with pytest.raises(LfwError, match="rise_limits"):
        step_metrics(np.arange(3.0), np.arange(3.0), rise_limits=(0.9, 0.1))
