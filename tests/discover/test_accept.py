"""The acceptance rules on constructed fits (no simulation)."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.discover.accept import contradicting, verdict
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


def _cells(acc: float, force: float) -> dict:
    """One weld's cell energies: acceleration in two cells, force in one."""
    return {
        ("acceleration_m_s2", "burn_off", "harmonics"): acc,
        ("acceleration_m_s2", "conditioning", "harmonics"): acc,
        ("force_n", "burn_off", "fundamental-amplitude"): force,
    }


def test_physics_that_moves_the_mismatch_into_another_signal_is_refused():
    # the seal-friction plant fitted with resonator-piston friction (measured, accept.py):
    # acceleration 0.042 -> 0.013, load cell 0.0028 -> 0.021 in both held-out welds
    before = [_cells(0.021, 0.0028), _cells(0.021, 0.0029)]
    after = [_cells(0.0066, 0.021), _cells(0.0066, 0.0215)]
    worse = contradicting(before, after)
    assert [w[0] for w in worse] == ["force_n"]
    assert worse[0][1] == pytest.approx(np.sqrt(0.00285)) and worse[0][2] > 0.14
    v = verdict(_fit(10.0, 2.0), np.array([3.0, 3.2]), np.array([0.6, 0.7]), 0.7, worse)
    assert not v.accepted
    assert "contradicted by force_n" in v.reason


def test_a_signal_slightly_worse_or_worse_in_one_weld_only_does_not_contradict():
    before = [_cells(0.02, 0.003), _cells(0.02, 0.003)]
    small = [_cells(0.005, 0.004), _cells(0.005, 0.004)]  # 0.001 more: below a mismatch's size
    assert contradicting(before, small) == []
    one = [_cells(0.005, 0.03), _cells(0.005, 0.002)]  # one weld worse, the other better
    assert contradicting(before, one) == []
    assert contradicting(before, [_cells(0.005, 0.03), _cells(0.005, 0.0031)])[0][0] == "force_n"
