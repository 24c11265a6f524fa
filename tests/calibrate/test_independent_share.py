"""Independent residual samples, against the variance of a mean of low-passed noise."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from lfwbatch.calibrate.residual import CUTOFF_HZ, DECIMATION, independent_share


def test_every_sample_counts_at_the_archive_rate():
    assert independent_share(2048.0) == 1.0


@pytest.mark.parametrize("rate_hz", [5000.0, 8192.0])
def test_above_twice_the_cutoff_the_share_is_what_the_mean_of_noise_shows(rate_hz):
    # white noise low-passed and decimated as the residual is: the variance of its mean is
    # var / n_independent, so n_independent / n = var / (n · var(mean))
    rng = np.random.default_rng(4)
    sos = butter(4, CUTOFF_HZ, fs=rate_hz, output="sos")
    series = sosfiltfilt(sos, rng.standard_normal((400, 4096)), axis=1)[:, 512:-512:DECIMATION]
    n = series.shape[1]
    measured = float(np.mean(np.var(series, axis=1)) / (n * np.var(series.mean(axis=1))))
    assert measured == pytest.approx(independent_share(rate_hz), rel=0.15)
