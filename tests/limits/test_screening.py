"""Screening: which welds of an unlabelled archive are fault-free."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.errors import LimitsError
from lfwbatch.limits import screen, summarise

from .synthetic import fc3, weld, weld_residuals


def faulty_summary(settings, magnitude: float = 1.0, index: int = 500):
    """A weld with FC3 at its default magnitude: its forging position RMS is 17 times the
    median. (At half the magnitude, 8.7 times, it passes: the spread floor of 0.3 in log
    scale accepts up to about 11 times the median, because healthy synthetic-plant welds
    differ by up to 9 times in forging peaks, at the switch to load control; see
    docs/fdi-benchmark.md.)"""
    rng = np.random.default_rng(1234)
    t, phases, r = weld(rng, index)
    fc3(t, phases, r, magnitude=magnitude)
    return summarise(weld_residuals(t, phases, r, index), settings)


def test_fault_free_welds_are_all_accepted(summaries, settings):
    verdicts = screen(summaries, [], settings, "blisk-a")
    assert [v.weld_id for v in verdicts] == [s.weld_id for s in summaries]
    assert all(v.accepted for v in verdicts), [v.reason for v in verdicts if not v.accepted]


def test_an_injected_faulty_weld_is_excluded_with_a_reason(summaries, settings):
    bad = faulty_summary(settings)
    verdicts = screen([*summaries[:7], bad], [], settings, "blisk-a")  # 8 welds, one faulty
    assert all(v.accepted for v in verdicts[:7])
    v = verdicts[-1]
    assert not v.accepted
    assert v.phase == "forging"
    assert v.signal in ("position_m", "stroke_m", "servo_drive")
    assert v.z > settings.screen_z
    assert v.reason.startswith(f"{v.signal} ")
    assert "in forging is" in v.reason and "times the median of 8 welds" in v.reason
    assert f"> {settings.screen_z:g}" in v.reason


def test_a_new_weld_is_judged_against_the_accepted_ones(summaries, settings):
    bad = faulty_summary(settings)
    verdicts = screen([bad, summaries[-1]], summaries[:10], settings, "blisk-a")
    assert [v.accepted for v in verdicts] == [False, True]


def test_screening_is_deterministic_and_independent_of_order(summaries, settings):
    pool = [*summaries, faulty_summary(settings)]
    first = {v.weld_id: (v.accepted, v.reason) for v in screen(pool, [], settings)}
    again = {v.weld_id: (v.accepted, v.reason) for v in screen(pool[::-1], [], settings)}
    assert first == again
    assert sum(not a for a, _ in first.values()) == 1


def test_too_few_welds_are_refused_with_how_many_more(summaries, settings):
    with pytest.raises(
        LimitsError, match="at least 8 welds of component 'blisk-a'.*got 5: add 3 more"
    ):
        screen(summaries[:5], [], settings, "blisk-a")
