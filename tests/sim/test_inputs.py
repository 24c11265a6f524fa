"""The recorded inputs on the controller grid."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.sim.inputs import step_mode


@pytest.mark.parametrize("rate_hz", [1000.0, 2048.0, 10_000.0])
def test_a_recorded_control_mode_is_held_from_each_sample_to_the_next(rate_hz):
    """Each controller sample takes the last recorded sample at or before it (a direct
    search per sample), on a grid that is neither the controller's nor uniform."""
    rng = np.random.default_rng(int(rate_hz))
    time_s = np.cumsum(rng.uniform(0.5, 1.5, int(rate_hz)) / rate_hz) + 0.3e-3
    mode = (rng.random(time_s.size) > 0.5).astype(float)
    mode[::11] = np.nan  # a lost sample holds position control
    t_ctrl = np.arange(int(time_s[-1] * 8192.0) + 2) / 8192.0
    expected = np.empty(t_ctrl.size, dtype=np.int8)
    for i, t in enumerate(t_ctrl):
        before = np.flatnonzero(time_s <= t + 1e-12)
        j = before[-1] if before.size else 0
        expected[i] = 1 if mode[j] > 0.5 else 0
    np.testing.assert_array_equal(step_mode(time_s, mode, t_ctrl), expected)
