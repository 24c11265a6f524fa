"""The residual's rate at any recording rate, and its samples' independence against the
variance of a mean of low-passed noise."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from lfwbatch.calibrate.residual import CUTOFF_HZ, decimation, plan_residuals
from lfwbatch.io.phases import detect_phases
from lfwbatch.machine import load_machine
from tests.modelwelds import model_weld


@pytest.mark.parametrize("rate_hz", [1000.0, 2048.0, 5000.0])
def test_residual_samples_are_independent_at_any_recording_rate(rate_hz):
    # white noise low-passed and decimated as the residual is: the variance of its mean is
    # var / n_independent, so n_independent / n = var / (n · var(mean)), at least 1 here
    rng = np.random.default_rng(4)
    sos = butter(4, CUTOFF_HZ, fs=rate_hz, output="sos")
    noise = sosfiltfilt(sos, rng.standard_normal((400, int(2 * rate_hz))), axis=1)
    series = noise[:, 256 : -256 : decimation(rate_hz)]
    n = series.shape[1]
    measured = float(np.mean(np.var(series, axis=1)) / (n * np.var(series.mean(axis=1))))
    assert measured > 0.9


def test_the_residual_has_one_length_whatever_the_recording_rate():
    machine = load_machine()
    sizes = {}
    for rate in (1000.0, 2048.0, 5000.0):
        weld = model_weld(0, rate_hz=rate)
        sizes[rate] = plan_residuals(weld, detect_phases(weld), machine).size()
    assert sizes[1000.0] == pytest.approx(sizes[2048.0], rel=0.05)
    assert sizes[5000.0] == pytest.approx(sizes[2048.0], rel=0.05)
