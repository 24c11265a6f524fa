"""Weld friction (Appendix 1) and its amplitude tracker."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.sim import params as P
from lfwbatch.sim.model import THESIS_MODEL
from lfwbatch.sim.run import run_inputs, setpoint_inputs
from lfwbatch.sim.weld import track_amplitude, weld_friction_coefficient

from .conftest import short_recipe


def test_friction_coefficient_follows_appendix_1(blisk_a):
    p = blisk_a
    amp = p[P.AMP_SET_M]
    v1 = 0.05 + 0.37  # at full tracked amplitude
    assert weld_friction_coefficient(0.5 * v1, amp, p) == pytest.approx(0.55 / v1 * 0.5 * v1)
    assert weld_friction_coefficient(v1, amp, p) == pytest.approx(0.55)
    assert weld_friction_coefficient(v1 + 0.1, amp, p) == pytest.approx(0.55 - 1.5 * 0.1)
    assert weld_friction_coefficient(5.0, amp, p) == pytest.approx(0.3)  # floor
    for v in (0.01, 0.3, 0.6, 2.0):  # odd in velocity
        assert weld_friction_coefficient(-v, amp, p) == -weld_friction_coefficient(v, amp, p)


def test_tracker_reports_the_true_peak_not_a_threshold_step():
    t = np.arange(0, 0.2, 1 / 8192)
    x = 1.5e-3 * np.sin(2 * np.pi * 50 * t + 0.3)
    state = (0.0, False, 0.0, 0.0)
    for xi in x:
        state = track_amplitude(xi, state[0], state[1], state[2], state[3], 0.5e-4)
    # each cycle's sampled peak differs from the global one by < 1 um; the thesis's stepped
    # x_old would be up to the 50 um threshold low
    assert state[3] == pytest.approx(x.max(), abs=1e-6)


def test_weld_force_is_continuous_in_the_forge_force(machine, blisk_a, record_time):
    """A 10 N change of forge force changes the in-plane force by about mu*10 N, not by the
    kilonewtons a quantised amplitude tracker would give."""
    t = record_time(1.6)
    base = setpoint_inputs(short_recipe(machine), machine, t)
    bumped = setpoint_inputs(short_recipe(machine), machine, t)
    bumped.forge_force_n[:] += 10.0
    a = run_inputs(THESIS_MODEL, blisk_a, np.zeros(0), base, t)
    b = run_inputs(THESIS_MODEL, blisk_a, np.zeros(0), bumped, t)
    assert np.max(np.abs(a.channels["force_n"] - b.channels["force_n"])) < 100.0
