"""Level limits never fall below the recording's resolution (settled holds)."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.batch.residuals import resolution_floors
from lfwbatch.limits.detect import detect_signal
from lfwbatch.machine import load_machine


def test_floors_are_two_quantisation_steps_of_each_channel():
    m = load_machine()
    floors = resolution_floors(m)
    step = 2.0 / 2**16
    assert floors["servo_drive"] == pytest.approx(2 * step)
    assert floors["position_m"] == pytest.approx(2 * 5e-3 * step)
    assert floors["actuator_p1_pa"] == pytest.approx(2 * 350e5 * step)
    assert floors["resonator_load_n"] == pytest.approx(2 * 2 * 350e5 * step * 57e-3)


class _TinyLimits:
    """A component whose learnt level envelope is far below one quantisation step."""

    class grid:  # noqa: N801 - mimics ComponentLimits.grid
        @staticmethod
        def phase_at(t, phases):
            return "forging"

    def limit(self, signal, kind, time_s, phases, margin=None, coordinate=None):
        return np.full(time_s.shape, 3e-8 if kind == "level" else 1.0)


def test_one_quantisation_step_does_not_trip_a_floored_limit():
    from lfwbatch.limits import LimitSettings

    t = np.arange(2048) / 2048.0
    r = np.zeros_like(t)
    r[1000:1020] = 2.0 / 2**16  # one step of the servo drive for 10 ms
    settings = LimitSettings()
    phases = {"forging": (0.0, 1.0)}
    bare = detect_signal("servo_drive", r, t, phases, _TinyLimits(), settings)
    floored = detect_signal("servo_drive", r, t, phases, _TinyLimits(), settings, floor=6.1e-5)
    assert bare.fault.any() and not floored.fault.any()
