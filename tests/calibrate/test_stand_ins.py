"""Stand-ins for held partners, and notes on held-out signals (lfwbatch.calibrate.run)."""

from __future__ import annotations

from lfwbatch.calibrate.run import _Rounds


def _rounds(trades, held):
    return _Rounds(
        {}, None, dict.fromkeys(held, "collinear"), [], frozenset(map(frozenset, trades))
    )


def test_the_fitted_partner_of_a_held_one_stands_in_for_it():
    pairs = [("pilot.damping_ratio", "pilot.natural_frequency"),
             ("pilot.damping_ratio", "pilot.delay")]  # fmt: skip
    got = _rounds(pairs, {"pilot.natural_frequency", "pilot.delay"}).stand_ins()
    assert got == {"pilot.damping_ratio": ("pilot.delay", "pilot.natural_frequency")}


def test_no_stand_in_when_both_are_held_or_both_fitted():
    pair = [("a", "b")]
    assert _rounds(pair, {"a", "b"}).stand_ins() == {}
    assert _rounds(pair, set()).stand_ins() == {}  # the held one came back (readmitted)


def test_a_parameter_that_hangs_on_a_held_value_stands_in_for_it():
    from types import SimpleNamespace

    last = SimpleNamespace(conditional={"pilot.delay": "pilot.flow_constant"})
    rounds = _Rounds({}, last, {"pilot.flow_constant": "collinear"}, [], frozenset())
    assert rounds.stand_ins() == {"pilot.delay": ("pilot.flow_constant",)}


def test_a_held_out_signal_fitted_worse_than_the_prior_is_named():
    from lfwbatch.calibrate.run import worse_signals

    before = {"force_n": 0.30, "servo_drive": 0.010, "position_m": 0.0070}
    after = {"force_n": 0.03, "servo_drive": 0.026, "position_m": 0.0075}  # +160 %, +7 %
    notes = worse_signals(before, after)
    assert len(notes) == 1 and notes[0].startswith("held-out NRMSE of servo_drive rose")
    assert worse_signals(before, before) == []


def test_a_parameter_that_hangs_on_a_held_value_stays_fitted_through_the_rounds(monkeypatch):
    """_fit_rounds on a linear problem whose assessment calls ``c.v`` conditional (it hangs
    on a held value): ``c.v`` keeps its fitted value (the truth, 1.2 of its prior) and is
    reported as a stand-in, instead of going back to its prior with a reason."""
    from types import SimpleNamespace

    import numpy as np

    from lfwbatch.calibrate import run
    from lfwbatch.calibrate.evaluate import Evaluation
    from lfwbatch.calibrate.parameters import Parameter
    from tests.calibrate.forced import forcing

    rng = np.random.default_rng(7)
    names, truth, welds, m = ("a.v", "b.v", "c.v"), np.array([0.9, 1.1, 1.2]), 3, 400
    cols = [rng.normal(size=(m, 3)) for _ in range(welds)]
    noise = [rng.normal(0.0, 1e-4, m) for _ in range(welds)]

    class Linear:  # the Evaluator's interface on r_w(x) = A_w (x - truth) + noise_w
        problem = SimpleNamespace(shared=3, names=names, welds=welds, index=None, full_band=False)
        blocks = tuple(slice(w * m, (w + 1) * m) for w in range(welds))
        runs, cpu_s = 0, 0.0

        def evaluate(self, xs):
            self.runs += len(xs) * welds
            return [
                [Evaluation((i, w), f"w{w}", cols[w] @ (np.asarray(x) - truth) + noise[w])
                 for w in range(welds)]
                for i, x in enumerate(xs)
            ]  # fmt: skip

    forcing(monkeypatch, "c.v", lambda a, i: {"conditional": {"c.v": "h.v"}})
    params = [Parameter(n, 1.0, 0.5, 2.0, "1", "1", 1.0) for n in names]
    rounds = run._fit_rounds(
        lambda lay, full=False: Linear(), params, welds, run.Noise(*[1e-4 * np.sqrt(welds * m)] * 2),
        lambda _: None, run._Tally(),
    )  # fmt: skip
    assert "c.v" not in rounds.reasons
    np.testing.assert_allclose([rounds.values[n][0] for n in names], truth, rtol=1e-4)
    assert rounds.stand_ins() == {"c.v": ("h.v",)}
