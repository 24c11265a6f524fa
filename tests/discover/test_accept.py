"""The acceptance rules on constructed fits (no simulation)."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.channels import PHASES
from lfwbatch.discover.accept import contradicting, verdict
from lfwbatch.discover.explain import Fit, PhaseEstimate, by_phase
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


def _phased(ratio: float, se: float, share: float) -> Fit:
    """A clear fit whose conditioning puts its magnitude at ``ratio`` x the fit."""
    phases = {
        "conditioning": PhaseEstimate(ratio, se, share),
        "burn_off": PhaseEstimate(1.0, 0.01, 1.0 - share),
    }
    return Fit(CAND, (0.5,), ((0.4, 0.6),), 10.0, 2.0, 30000, 5, {}, phases)


def _judged(f: Fit):
    return verdict(f, np.array([3.0, 3.2, 2.9]), np.array([0.6, 0.7, 0.5]), 0.8)


def test_a_magnitude_that_an_informative_phase_puts_elsewhere_is_refused():
    # cross-port leakage standing in for a spool overlap (measured, accept.py): ramp up
    # alone put it at 1.16 x the fit, 0.022 weld-to-weld over 7 welds
    v = _judged(_phased(1.16, 0.008, 0.17))
    assert not v.accepted
    assert "not a constant of the machine" in v.reason and "conditioning alone 1.16" in v.reason


def test_phases_that_agree_within_the_tolerance_or_their_noise_or_carry_little_are_accepted():
    assert _judged(_phased(1.06, 0.01, 0.4)).accepted  # within 10 %
    assert _judged(_phased(1.3, 0.2, 0.4)).accepted  # 1.5 standard errors off
    assert _judged(_phased(1.5, 0.01, 0.05)).accepted  # 5 % of the information


def test_each_phase_alone_recovers_its_own_value_of_a_linear_parameter():
    # residual r(z) = y - a*z, the data of phase k made with z = theta_k: one Gauss-Newton
    # step from any z on a linear residual lands on the phase's own least-squares value
    rng = np.random.default_rng(4)
    theta = {1: 0.8, 2: 1.1, 3: 1.3}
    sizes, labels, jac, res = [], [], [], []
    z_fit = 1.05
    for _ in range(3):  # welds
        lab = rng.integers(1, 4, 200)
        a = rng.normal(size=200)
        y = a * np.array([theta[k] for k in lab])
        sizes.append(200)
        labels.append(lab)
        jac.append(np.column_stack([-a, rng.normal(size=200)]))  # a second parameter, held
        res.append(y - a * z_fit)
    got = by_phase(np.vstack(jac), np.concatenate(res), sizes, labels, z_fit)
    assert set(got) == {PHASES[k] for k in theta}
    for k, t in theta.items():
        assert got[PHASES[k]].ratio == pytest.approx(t / z_fit, rel=1e-12)
        assert got[PHASES[k]].se == pytest.approx(0.0, abs=1e-12)
    assert sum(e.share for e in got.values()) == pytest.approx(1.0)
