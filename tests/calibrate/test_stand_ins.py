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
