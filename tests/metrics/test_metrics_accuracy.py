"""NRMSE (thesis eq 1) and NRMSE over std."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lfwbatch.errors import LfwError
from lfwbatch.metrics import nrmse, nrmse_std

finite = st.floats(-1e6, 1e6, allow_nan=False)


def nrmse_loop(actual, model):
    """Thesis eq 1 written as the sums it shows, one sample at a time."""
    num = den = 0.0
    n = 0
    for x1, x2 in zip(actual, model, strict=True):
        if math.isnan(x1) or math.isnan(x2):
            continue
        num += (x1 - x2) ** 2
        den += x1**2
        n += 1
    return math.sqrt(num / n) / math.sqrt(den / n)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, 50, elements=finite), arrays(np.float64, 50, elements=finite))
def test_nrmse_matches_equation_1_term_by_term(actual, model):
    actual[0] = 1.0  # a non-zero actual: eq 1 is defined
    assert nrmse(actual, model) == pytest.approx(nrmse_loop(actual, model), rel=1e-12, abs=1e-300)


def test_nrmse_reference_values():
    t = np.linspace(0.0, 1.0, 1001)
    actual = np.sin(2 * np.pi * 5 * t)
    assert nrmse(actual, actual) == 0.0
    assert nrmse(actual, np.zeros_like(actual)) == pytest.approx(1.0, rel=1e-15)
    assert nrmse(actual, 1.1 * actual) == pytest.approx(0.1, rel=1e-12)


def test_nan_samples_are_left_out():
    rng = np.random.default_rng(3)
    actual, model = rng.normal(1.0, 1.0, 500), rng.normal(1.0, 1.0, 500)
    lost_a, lost_m = rng.choice(500, 40, replace=False), rng.choice(500, 30, replace=False)
    a, m = actual.copy(), model.copy()
    a[lost_a], m[lost_m] = np.nan, np.nan
    keep = np.ones(500, bool)
    keep[lost_a] = keep[lost_m] = False
    assert nrmse(a, m) == pytest.approx(nrmse(actual[keep], model[keep]), rel=1e-14)
    assert nrmse_std(a, m) == pytest.approx(nrmse_std(actual[keep], model[keep]), rel=1e-14)
    assert nrmse(a, m) == pytest.approx(nrmse_loop(a, m), rel=1e-12)


def test_nrmse_std_shows_the_dynamics_of_a_signal_on_a_large_mean():
    t = np.arange(2048) / 1024.0
    actual = 100e5 + 5e5 * np.cos(2 * np.pi * 30 * t)  # a pressure [Pa]
    model = 100e5 + 4e5 * np.cos(2 * np.pi * 30 * t)
    # Error RMS 1e5/sqrt(2); actual std 5e5/sqrt(2): 20 %, while eq 1 gives under 1 %.
    assert nrmse_std(actual, model) == pytest.approx(0.2, rel=1e-9)
    assert nrmse(actual, model) < 0.01
    # A model that only knows the mean explains none of the dynamics.
    assert nrmse_std(actual, np.full_like(actual, actual.mean())) == pytest.approx(1.0, rel=1e-12)


def test_undefined_cases_are_nan():
    assert math.isnan(nrmse(np.zeros(10), np.ones(10)))
    assert math.isnan(nrmse_std(np.full(10, 3.0), np.ones(10)))
    assert math.isnan(nrmse(np.full(5, np.nan), np.ones(5)))
    assert math.isnan(nrmse([], []))


def test_bad_shapes_are_refused_with_the_sizes():
    with pytest.raises(LfwError, match="same number of samples, got 3 and 4"):
        nrmse(np.ones(3), np.ones(4))
    with pytest.raises(LfwError, match=r"1-D array.*\(2, 2\)"):
        nrmse_std(np.ones((2, 2)), np.ones((2, 2)))
