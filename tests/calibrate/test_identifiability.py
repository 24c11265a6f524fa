"""Identifiability rules on Jacobians whose answer is known by construction."""

from __future__ import annotations

import numpy as np

from lfwbatch.calibrate.identifiability import (
    JOINT_NOTE,
    PRIOR_SPREAD,
    Fixed,
    assess,
    covariance,
    inflation,
    weld_jackknife,
)

RNG = np.random.default_rng(4)
M = 4000


def _case(columns: np.ndarray, sigma: float = 1e-3):
    n = columns.shape[1]
    r = RNG.normal(0.0, sigma, M)
    x = np.ones(n)
    return columns, r, [slice(0, M)], x, np.full(n, 0.5), np.full(n, 2.0)


def test_independent_parameters_are_identifiable_with_the_textbook_interval():
    jac = RNG.normal(size=(M, 2))
    jac, r, blocks, x, lo, hi = _case(jac)
    a = assess(jac, r, blocks, ["a.x", "b.y"], x, lo, hi, noise_norm=1e-3 * np.sqrt(M))
    assert a.identifiable == (True, True)
    # white residual: no inflation; se = sigma / sqrt(sum of squares of the column)
    expected = 1e-3 / np.linalg.norm(jac, axis=0)
    np.testing.assert_allclose(a.se, expected, rtol=0.05)
    assert abs(a.correlation[0, 1]) < 0.1


def test_a_collinear_pair_is_flagged_and_named_with_its_partner():
    base = RNG.normal(size=M)
    third = RNG.normal(size=M)
    jac = np.column_stack([base, 2.0 * base + 1e-3 * RNG.normal(size=M), third])
    jac, r, blocks, x, lo, hi = _case(jac)
    names = ["mechanics.inner_cage_tooling_mass", "fluid.bulk_modulus", "weld.mu_max"]
    a = assess(jac, r, blocks, names, x, lo, hi, noise_norm=1e-3 * np.sqrt(M))
    assert a.identifiable[2]
    assert a.identifiable[:2].count(False) == 1
    flagged = a.identifiable.index(False)
    partner = names[1 - flagged]
    assert "collinear" in a.reasons[flagged] and partner in a.reasons[flagged]
    assert np.isnan(a.se[flagged])


def test_a_near_null_direction_of_three_parameters_is_flagged():
    u, v = RNG.normal(size=M), RNG.normal(size=M)
    w = u + v + 1e-4 * RNG.normal(size=M)  # no pair is collinear, the three are
    jac, r, blocks, x, lo, hi = _case(np.column_stack([u, v, w]))
    a = assess(jac, r, blocks, ["s.a", "s.b", "s.c"], x, lo, hi, noise_norm=1e-3 * np.sqrt(M))
    assert a.identifiable.count(False) >= 1
    assert any("trades off with" in reason for reason in a.reasons)


def test_a_parameter_without_effect_is_below_noise_and_one_too_uncertain_is_too_wide():
    jac = np.column_stack(
        [RNG.normal(size=M), 1e-9 * RNG.normal(size=M), 0.02 * RNG.normal(size=M)]
    )
    jac, r, blocks, x, lo, hi = _case(jac, sigma=0.5)
    a = assess(jac, r, blocks, ["s.a", "s.b", "s.c"], x, lo, hi, noise_norm=1e-3 * np.sqrt(M))
    assert a.identifiable == (True, False, False)
    assert a.reasons[1].startswith("sensitivity below noise")
    assert "wider than its bounds" in a.reasons[2]


def test_welds_together_separate_what_each_weld_alone_cannot():
    # weld 1 moves a and b together, weld 2 moves a against b: together they separate
    s = RNG.normal(size=M)
    jac = np.concatenate([np.column_stack([s, s]), np.column_stack([s, -s])])
    r = RNG.normal(0.0, 1e-3, 2 * M)
    blocks = [slice(0, M), slice(M, 2 * M)]
    a = assess(jac, r, blocks, ["s.a", "s.b"], np.ones(2), np.full(2, 0.5), np.full(2, 2.0),
               noise_norm=1e-3 * np.sqrt(2 * M))  # fmt: skip
    assert a.identifiable == (True, True)
    assert a.reasons == (JOINT_NOTE, JOINT_NOTE)


def test_correlated_residual_inflates_the_covariance():
    white = RNG.normal(size=20000)
    smooth = np.convolve(white, np.ones(20) / 20, mode="same")
    assert inflation(white, [slice(0, 20000)]) < 1.1
    k = inflation(smooth, [slice(0, 20000)])
    assert k > 10  # AR(1) of a 20-sample moving average: rho ~ 0.95
    jac = RNG.normal(size=(20000, 1))
    assert covariance(jac, smooth, k)[0, 0] > 10 * covariance(jac, smooth, 1.0)[0, 0]


def test_a_value_on_its_bound_is_not_identifiable_and_names_its_partner():
    jac = RNG.normal(size=(M, 2))
    jac[:, 1] += 0.5 * jac[:, 0]
    jac, r, blocks, _, lo, hi = _case(jac)
    x = np.array([0.5, 1.2])  # the first ended on its lower bound
    a = assess(jac, r, blocks, ["s.a", "s.b"], x, lo, hi, noise_norm=1e-3 * np.sqrt(M))
    assert a.identifiable == (False, True)
    assert "lower bound" in a.reasons[0] and "s.b" in a.reasons[0]


def test_weld_jackknife_is_the_standard_error_of_the_mean_of_per_weld_values():
    # every weld informs the parameter alike but has its own true value theta_b: the fit is
    # their mean, and its standard error is sd(theta) / sqrt(B) (textbook, not the scatter)
    b, m = 8, 500
    j = RNG.normal(size=m)
    theta = RNG.normal(1.0, 0.05, b)
    jac = np.tile(j, b)[:, None]
    r = np.concatenate([j * (t - theta.mean()) for t in theta])
    blocks = [slice(i * m, (i + 1) * m) for i in range(b)]
    se = weld_jackknife(jac, r, blocks)
    np.testing.assert_allclose(se, np.std(theta, ddof=1) / np.sqrt(b), rtol=1e-9)


def test_a_parameter_that_makes_up_for_a_held_value_is_not_identifiable_and_names_it():
    # the data fit a tightly (tiny scatter), but a moves by 2x any error of the held c:
    # with c off by PRIOR_SPREAD, a is known no better than its own prior
    u, w = RNG.normal(size=M), RNG.normal(size=M)
    jac, r, blocks, x, lo, hi = _case(np.column_stack([u, w]), sigma=1e-4)
    held = Fixed(("weld.falling_slope",), (2.0 * u)[:, None])
    names = ["mechanics.friction_constant", "weld.mu_max"]
    a = assess(jac, r, blocks, names, x, lo, hi, noise_norm=1e-4 * np.sqrt(M), fixed=held)
    assert a.identifiable == (False, True)
    assert "weld.falling_slope" in a.reasons[0] and "no narrower" in a.reasons[0]
    assert a.se[1] < 0.1 * PRIOR_SPREAD  # w is nearly orthogonal to both held columns
    # the welds alone tell it (given c): fitted in c's stead, not put back at its prior
    assert a.conditional == {"mechanics.friction_constant": "weld.falling_slope"}


def test_a_parameter_the_welds_do_not_tell_even_given_the_held_value_is_not_kept():
    # the held c dominates a's interval again, but the residual's scatter alone leaves a
    # wider than the prior's spread: a goes back to its prior, fitted in nobody's stead
    u, w = RNG.normal(size=M), RNG.normal(size=M)
    jac, r, blocks, x, lo, hi = _case(np.column_stack([0.01 * u, w]), sigma=0.2)
    held = Fixed(("weld.falling_slope",), (10.0 * 0.01 * u)[:, None])
    names = ["mechanics.friction_constant", "weld.mu_max"]
    a = assess(jac, r, blocks, names, x, lo, hi, noise_norm=1e-3 * np.sqrt(M), fixed=held)
    assert 0.2 / np.linalg.norm(0.01 * u) > PRIOR_SPREAD  # the welds alone do not tell it
    assert a.identifiable == (False, True) and "weld.falling_slope" in a.reasons[0]
    assert a.conditional == {}


def test_a_held_value_split_off_by_rules_2_3_still_reaches_the_fitted_ones_but_its_partner():
    """h is held, its near-twin a stands in for it; h = 2a + eps*c: a refit with h off by
    delta moves a by -2 delta (the stand-in's own move, not its error) and c by -eps delta
    (exactly: h lies in the span of a and c), so c's held part is eps * PRIOR_SPREAD."""
    a_col, c_col = RNG.normal(size=M), RNG.normal(size=M)
    eps = 0.3
    jac, r, blocks, x, lo, hi = _case(np.column_stack([a_col, c_col]), sigma=1e-4)
    held = Fixed(("h.v",), (2.0 * a_col + eps * c_col)[:, None], stand_ins=(("a.v",),))
    a = assess(jac, r, blocks, ["a.v", "c.v"], x, lo, hi, 1e-4 * np.sqrt(M), fixed=held)
    np.testing.assert_allclose(a.se_parts[2], [0.0, eps * PRIOR_SPREAD], rtol=1e-9, atol=1e-12)
    assert a.identifiable == (True, True) and a.conditional == {}


def test_a_zero_prior_is_sized_by_its_bound_not_by_its_value():
    """A term's parameter at its prior of 0 (scaled by its bound, x = 0): "a 10 % change"
    and "off by 15 %" are of its bound, so a column that moves the model is sensitive and
    its interval is judged against 15 % of the bound; sized by |x| = 0 it would be neither."""
    jac = RNG.normal(size=(M, 2))
    jac, r, blocks, _, _, _ = _case(jac)
    x, lo, hi = np.array([1.0, 0.0]), np.array([0.5, -1.0]), np.array([2.0, 1.0])
    noise = 1e-3 * np.sqrt(M)
    a = assess(jac, r, blocks, ["s.a", "terms.t.gain"], x, lo, hi, noise, zero_prior=[0, 1])
    assert a.identifiable == (True, True)
    blind = assess(jac, r, blocks, ["s.a", "terms.t.gain"], x, lo, hi, noise)
    assert blind.identifiable == (True, False) and "10 % change" in blind.reasons[1]
    # too uncertain against 15 % of its bound: the percentages say what they are of
    weak = jac * [1.0, 0.02]  # se 0.4 of its bound at a residual sigma of 0.5
    wide = assess(weak, 500 * r, blocks, ["s.a", "terms.t.gain"], x, lo, hi, noise,
                  zero_prior=[0, 1])  # fmt: skip
    assert wide.identifiable == (True, False)
    assert "% of its bound is no narrower than the ±29 %" in wide.reasons[1]
