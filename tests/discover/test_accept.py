"""The acceptance rules on constructed fits (no simulation)."""

from __future__ import annotations

import numpy as np

from lfwbatch.discover.accept import verdict
from lfwbatch.discover.explain import Fit
from lfwbatch.discover.library import library

CAND = library()[0]


def _fit(before: float, after: float, n: int = 30000) -> Fit:
    return Fit(CAND, (0.5,), ((0.4, 0.6),), before, after, n, 5)


def test_a_clear_improvement_that_explains_the_mismatch_is_accepted():
    v = verdict(_fit(10.0, 2.0), np.array([3.0, 3.2, 2.9]), np.array([0.6, 0.7, 0.5]), 0.8)
    assert v.accepted, v.reason


def test_physics_that_leaves_the_located_mismatch_in_place_is_refused():
    v = verdict(_fit(10.0, 2.0), np.array([3.0, 3.2, 2.9]), np.array([0.6, 0.7, 0.5]), 0.3)
    assert not v.accepted
    assert "located mismatch" in v.reason


def test_an_improvement_within_the_weld_to_weld_spread_is_refused():
    before = np.array([3.0, 3.0, 3.0, 3.0])
    after = np.array([0.1, 2.99, 2.99, 2.99])  # one weld carries it all
    v = verdict(_fit(10.0, 9.0), before, after, 0.9)
    assert not v.accepted
    assert "spread" in v.reason


def test_a_held_out_weld_that_gets_worse_is_refused():
    v = verdict(_fit(10.0, 2.0), np.array([3.0, 3.0]), np.array([1.0, 3.5]), 0.9)
    assert not v.accepted
    assert "do not improve" in v.reason


def test_a_parameter_must_earn_its_keep_in_the_information_criterion():
    v = verdict(_fit(10.0, 9.9999, n=100), np.array([3.0, 3.1]), np.array([2.0, 2.1]), 0.9)
    assert v.delta_bic > 0
    assert not v.accepted
