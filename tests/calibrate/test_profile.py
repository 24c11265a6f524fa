"""The profile check on residuals whose valley is known in closed form.

Three parameters act mostly through one combination, a + b/c (as a pilot's delay, damping
and natural frequency act through one lag at weld frequencies): a curved valley, where the
linear interval reads a tangent. Weak terms of their own tell b and c apart. Whether the fit
is as good with c 10 % away is known exactly: with c's own term linear it is not (the
profile rises as the linear model says, once a is refitted along the curve); with c's own
term local to a few percent about c = 1, it is (a broad second minimum, equally good).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from lfwbatch.calibrate.identifiability import Z95, assess
from lfwbatch.calibrate.profile import PROFILE_MOVE, check, inflation_factors, profiles

M = 3000
RNG = np.random.default_rng(11)
U, W1, W2, V = RNG.normal(size=(4, M))
NOISE = RNG.normal(0.0, 1e-3, M)
EPS_B, EPS_C = 0.5, 0.25  # pairwise |r| <= 0.87; inflation factors of a and c 21 and 17
NAMES = ("s.a", "s.b", "s.c")
C = 2  # the probed parameter


def _own_linear(c: float) -> float:
    return c - 1.0


def _own_local(c: float) -> float:
    """Tells c near 1 only: linear there, gone beyond a few percent, so that 10 % away
    the welds fit as well (a broad second minimum)."""
    return (c - 1.0) * np.exp(-(((c - 1.0) / 0.02) ** 2))


def _lower_away(c: float) -> float:
    """A term that is 1 near c = 1 (flat: it does not move the fit) and 0 from 1.05 on, so
    that with :func:`_own_local` the minimum 10 % away is the lower one."""
    return 1.0 / (1.0 + np.exp((c - 1.05) / 0.005))


def _problem(own, lower_away: bool = False):
    def residual(x: np.ndarray) -> np.ndarray:
        a, b, c = x
        r = (a + b / c - 2.0) * U + EPS_B * (b - 1.0) * W1 + EPS_C * own(c) * W2 + NOISE
        return r + 3e-3 * _lower_away(c) * V if lower_away else r

    def jacobian(x: np.ndarray) -> np.ndarray:
        h = 1e-7
        r0 = residual(x)
        return np.column_stack([(residual(x + h * e) - r0) / h for e in np.eye(3)])

    x = least_squares(residual, np.ones(3), xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    r, jac = residual(x), jacobian(x)
    lo, hi = np.full(3, 0.5), np.full(3, 2.0)
    a = assess(jac, r, [slice(0, M)], NAMES, x, lo, hi, noise_norm=1e-3 * np.sqrt(M))
    return residual, x, r, jac, lo, hi, a


def _residuals(residual):
    return lambda xs: [residual(x) for x in xs]


def test_the_group_is_collinear_enough_to_be_probed_yet_passes_the_linear_rules():
    *_, jac, _, _, a = _problem(_own_linear)
    assert a.identifiable == (True, True, True)
    vif = inflation_factors(jac)
    assert vif[0] > 10.0 and vif[C] > 10.0 and vif[1] < 10.0  # b, with its own term, is not probed


def test_along_a_curved_valley_the_refit_follows_the_curve_and_matches_the_linear_interval():
    residual, x, r, jac, lo, hi, a = _problem(_own_linear)
    prof = min(
        profiles(_residuals(residual), x, r, jac, [C], np.abs(x), lo, hi)[C], key=lambda q: q.rise
    )
    c = x[C] + prof.move
    # along a + b/c = const with b kept, the rise is c's own term alone (noise aside)
    exact = (EPS_C * prof.move) ** 2 * float(W2 @ W2)
    assert prof.rise == pytest.approx(exact, rel=0.05)
    # a was refitted onto the curve, not the tangent (which leaves (move^2/c) U behind)
    b = x[1] + prof.shift[1]
    assert x[0] + prof.shift[0] + b / c == pytest.approx(x[0] + x[1] / x[C], abs=1e-4)
    widened, flat = check(_residuals(residual), x, r, jac, a, lo, hi, [False] * 3)
    assert flat == {}
    np.testing.assert_allclose(widened.se[C], a.se[C], rtol=0.1)


def test_an_equally_good_minimum_ten_percent_away_is_a_trade_off_with_its_partner():
    residual, x, r, jac, lo, hi, a = _problem(_own_local)
    assert a.identifiable == (True, True, True)  # the linear rules do not see it
    assert 100 * 1.96 * a.se[C] < 0.1  # their interval: ±0.01 %
    widened, flat = check(_residuals(residual), x, r, jac, a, lo, hi, [False] * 3)
    # along the valley a and c trade off; b, with its own term, is not probed
    assert set(flat) <= {"s.a", "s.c"} and "s.c" in flat
    partner, why = flat["s.c"]
    assert partner == "s.a"
    assert "inside the 95 % region" in why and "s.a" in why
    assert not widened.identifiable[C]
    assert 1.96 * widened.se[C] > PROFILE_MOVE * x[C]  # the interval reaches the other minimum


def test_a_better_minimum_ten_percent_away_is_said_and_its_interval_spans_the_bounds():
    residual, x, r, jac, lo, hi, a = _problem(_own_local, lower_away=True)
    assert a.identifiable == (True, True, True)
    assert x[C] == pytest.approx(1.0, abs=1e-3)  # the fit sits in the local minimum
    widened, flat = check(_residuals(residual), x, r, jac, a, lo, hi, [False] * 3)
    partner, why = flat["s.c"]
    assert partner == "s.a" and "falls by" in why and "not the lowest" in why
    assert not widened.identifiable[C] and widened.reasons[C] == why
    # no finite profile interval: half the bounds' span either way (finite, for JSON)
    assert Z95 * widened.se[C] == pytest.approx((hi[C] - lo[C]) / 2)


def test_a_refit_step_solves_the_least_squares_problem_of_the_updated_jacobian():
    from lfwbatch.calibrate.profile import _Point, _refit_step

    rng = np.random.default_rng(3)
    jac, r = rng.normal(size=(200, 4)), rng.normal(size=200)
    p = _Point(1, 0.1, np.ones(4))
    p.u = [rng.normal(size=200), rng.normal(size=200)]
    p.v = [rng.normal(size=4), rng.normal(size=4)]
    full = jac + np.column_stack(p.u) @ np.column_stack(p.v).T
    rest = [0, 2, 3]
    expected = np.linalg.lstsq(full[:, rest], -r, rcond=None)[0]
    got = _refit_step(jac, jac.T @ jac, p, r, np.full(4, -10.0), np.full(4, 10.0))
    np.testing.assert_allclose(got[rest] - 1.0, expected, rtol=1e-8)
    assert got[1] == 1.0  # the probed column is held


def test_a_held_value_whose_error_along_the_valley_dominates_makes_a_stand_in():
    from lfwbatch.calibrate.profile import with_held

    *_, x, r, jac, lo, hi, a = _problem(_own_linear)
    shifts = np.array([[0.2], [0.0], [0.001]])  # d's ±15 % moves a by 0.2, c a little
    counted = np.ones((3, 1), dtype=bool)
    out = with_held(a, shifts, counted, ["s.d"], x, lo, hi, [False] * 3)
    assert out.se_parts[2, 0] == pytest.approx(0.2)
    assert not out.identifiable[0] and out.conditional == {"s.a": "s.d"}
    assert "hangs on s.d" in out.reasons[0]
    assert out.identifiable[1:] == (True, True)
    assert out.se_parts[2, 2] == pytest.approx(0.001)
    # not counted against its own stand-in
    spared = with_held(a, shifts, np.array([[False], [True], [True]]), ["s.d"], x, lo, hi,
                       [False] * 3)  # fmt: skip
    assert spared.identifiable == (True, True, True)


WELDS = 3


def _rounds(names, residual, notes=None, high=None, full_noise=None):
    """_fit_rounds over WELDS welds that each have ``residual(full x)``, the parameters
    ``names`` (prior 1, bounds 0.5-2): the Evaluator's interface, a value left out of a
    layout at its prior. With ``high`` (full x -> more rows), the full-band rounds are on
    and a full-band evaluator appends those rows."""
    from types import SimpleNamespace

    from lfwbatch.calibrate import run
    from lfwbatch.calibrate.evaluate import Evaluation
    from lfwbatch.calibrate.parameters import Parameter

    class Welds:
        runs, cpu_s = 0, 0.0

        def __init__(self, lay, full=False):
            self.free = [names.index(p.name) for p in lay.params]
            self.problem = SimpleNamespace(
                shared=len(self.free), names=tuple(p.name for p in lay.params), welds=WELDS,
                index=None, full_band=full,
            )  # fmt: skip
            rows = M + (len(high(np.ones(len(names)))) if full else 0)
            self.blocks = tuple(slice(w * rows, (w + 1) * rows) for w in range(WELDS))

        def rows(self, x):
            return np.concatenate([residual(x), high(x)]) if self.problem.full_band else residual(x)

        def evaluate(self, xs):
            self.runs += len(xs) * WELDS
            out = []
            for i, x in enumerate(xs):
                full = np.ones(len(names))
                full[self.free] = x
                out.append([Evaluation((i, w), f"w{w}", self.rows(full)) for w in range(WELDS)])
            return out

    params = [Parameter(n, 1.0, 0.5, 2.0, "1", "1", 1.0) for n in names]
    say = notes.append if notes is not None else (lambda _: None)
    low_noise = 1e-3 * np.sqrt(WELDS * M)
    noise = run.Noise(low_noise, low_noise if full_noise is None else full_noise)
    return run._fit_rounds(Welds, params, WELDS, noise, say, run._Tally(), high is not None)


def test_the_fit_rounds_keep_a_trade_off_fitted_and_say_with_which_parameter():
    """_fit_rounds on three welds of the equally-good-minimum problem: the linear rules
    call all three identifiable; the profile finds c (and a) along the curved valley: they
    keep their fitted values and are reported as trading off, b stays identifiable."""
    notes = []
    rounds = _rounds(NAMES, _problem(_own_local)[0], notes)
    assert rounds.reasons == {}  # nothing held: a trade-off keeps its fitted value
    assert "s.c" in rounds.valley and "s.b" not in rounds.valley
    assert rounds.valley["s.c"][0] == "s.a" and "curved valley" in rounds.valley["s.c"][1]
    np.testing.assert_allclose([rounds.values[n][0] for n in NAMES], 1.0, atol=1e-3)
    assert any(note.startswith("profiles") for note in notes)


def test_a_trade_off_is_fitted_and_the_sheet_and_json_say_so():
    from lfwbatch.calibrate.parameters import Parameter
    from lfwbatch.calibrate.run import ParameterResult
    from lfwbatch.calibrate.sheet import Change

    p = ParameterResult("pilot.natural_frequency", "pilot", 4712.0, 4154.0, (3528.0, 4780.0),
                        "rad/s", False, "not identifiable", 2356.0, 9424.0,
                        trades_with=("pilot.delay",))  # fmt: skip
    assert p.fitted
    assert p.to_json()["trades_with"] == ["pilot.delay"]
    from lfwbatch.cli.calibrate import parameter_rows

    assert parameter_rows([p])[0][5] == "trade-off"
    par = Parameter("pilot.natural_frequency", 4712.0, 2356.0, 9424.0, "rad/s", "rad/s", 1.0)
    source = Change(par, 4154.0, (3528.0, 4780.0), (), ("pilot.delay",)).source("calibrated")
    assert "trades off with pilot.delay along a curved valley" in source


def test_a_held_value_moves_the_fitted_ones_along_the_curve_not_the_tangent():
    """c held at its prior 1 and moved by ±15 %: a refits along a + b/c = const (about
    1/0.85 − 1 = 0.176 on the lower side), where the tangent says 0.15. The reference is
    scipy's least squares at c = 0.85 and 1.15, to 1e-15."""
    from lfwbatch.calibrate.identifiability import PRIOR_SPREAD
    from lfwbatch.calibrate.profile import held_shift

    residual = _problem(_own_linear)[0]

    def at(c: float) -> np.ndarray:
        return least_squares(lambda v: residual(np.array([v[0], v[1], c])), np.ones(2),
                             xtol=1e-15, ftol=1e-15, gtol=1e-15).x  # fmt: skip

    x = np.array([*at(1.0), 1.0])
    h = 1e-7
    r = residual(x)
    jac = np.column_stack([(residual(x + h * e) - r) / h for e in np.eye(3)])
    lo, hi = np.full(3, 0.5), np.full(3, 2.0)
    shift = held_shift(_residuals(residual), x, r, jac, 2, lo, hi)
    exact = np.max([np.abs(at(1.0 + d) - x[:2]) for d in (PRIOR_SPREAD, -PRIOR_SPREAD)], axis=0)
    assert shift[2] == pytest.approx(PRIOR_SPREAD)
    np.testing.assert_allclose(shift[:2], exact, rtol=1e-6)
    assert exact[0] > 0.17
    tangent = np.linalg.lstsq(jac[:, :2], -jac[:, 2] * PRIOR_SPREAD, rcond=None)[0]
    assert abs(tangent[0]) < 0.151  # what the linear rules would have said


def test_the_fit_rounds_take_a_held_values_error_along_the_valley(monkeypatch):
    """s.d is below noise, so it is held at its prior; its error along the valley (here
    made large by a stand-in for held_shift) reaches the last round's assessment, which
    then reports s.a as hanging on it (a stand-in for s.d, fitted)."""
    from lfwbatch.calibrate import run

    residual = _problem(_own_linear)[0]
    moved = []

    def shift(residuals, x, r, jac, index, lower, upper):
        moved.append(index)
        out = np.zeros(len(x))
        out[0] = 0.2  # s.d's ±15 % would move s.a by 0.2
        return out

    monkeypatch.setattr(run, "held_shift", shift)
    # each weld: the problem above, plus a term of s.d far below the noise
    rounds = _rounds((*NAMES, "s.d"), lambda x: residual(x[:3]) + 1e-9 * (x[3] - 1.0) * W1)
    assert "below noise" in rounds.reasons["s.d"]
    assert moved == [3]  # the held value, after the three fitted ones
    assert rounds.stand_ins() == {"s.a": ("s.d",)}
    assert "hangs on s.d" in rounds.assessment.reasons[0]
    assert rounds.values["s.a"][0] == pytest.approx(1.0, abs=1e-3)  # fitted, not put back


def test_the_last_round_fits_the_full_band_where_the_low_band_is_biased():
    """c's low band is lowest 1 % off (a bias, as the bulk modulus's from the sensors'
    calibration) and tells it weakly; the full band's extra rows tell it strongly at 1.
    The rounds end on the full band: c at 1, where the low band alone leaves it at 1.01."""

    def low(x):
        a, b, c = x
        return (a - 1.0) * U + EPS_B * (b - 1.0) * W1 + 0.05 * (c - 1.01) * W2 + NOISE

    def high(x):
        return 2.0 * (x[2] - 1.0) * V

    notes = []
    alone = _rounds(NAMES, low)
    full = _rounds(NAMES, low, notes, high=high)
    assert alone.values["s.c"][0] == pytest.approx(1.01, abs=1e-3)
    assert full.values["s.c"][0] == pytest.approx(1.0, abs=1e-4)
    assert full.reasons == {} and alone.reasons == {}
    assert any(n.startswith("Jacobian of the full band") for n in notes)
    assert any("(full band)" in n for n in notes)
    # the full-band rounds judge against the full band's noise, the first against the low's
    deaf = _rounds(NAMES, low, high=high, full_noise=1e6)
    assert set(deaf.reasons) == set(NAMES)
    assert all("below noise" in why for why in deaf.reasons.values())


def test_when_the_rounds_run_out_the_others_are_refitted_without_the_one_just_held(monkeypatch):
    """c fails in the only round allowed: it goes back to its prior (1, the truth 1.1) and
    a and b are refitted without it (a + b·c = 2.1 then wants a = 1.1), not left at the
    values fitted beside it free (a = 1), which pair with no sheet the welds fit."""
    from lfwbatch.calibrate import run
    from tests.calibrate.forced import forcing

    forcing(monkeypatch, "s.c", lambda a, i: {
        "reasons": tuple("forced" if j == i else w for j, w in enumerate(a.reasons))
    })  # fmt: skip

    def residual(x):
        a, b, c = x
        return (a + b * c - 2.1) * U + EPS_B * (b - 1.0) * W1 + EPS_C * (c - 1.1) * W2 + NOISE

    monkeypatch.setattr(run, "MAX_ROUNDS", 1)
    notes = []
    rounds = _rounds(NAMES, residual, notes)
    assert rounds.reasons == {"s.c": "forced"}
    assert rounds.values["s.c"][0] == 1.0
    assert rounds.values["s.a"][0] == pytest.approx(1.1, abs=2e-3)
    assert rounds.values["s.b"][0] == pytest.approx(1.0, abs=2e-3)
    assert any(n.startswith("fit without s.c") for n in notes)
