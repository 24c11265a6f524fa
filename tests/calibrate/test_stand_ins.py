"""Which fitted parameter stands in for a partner held by rules 2-3 (lfwbatch.calibrate.run)."""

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
