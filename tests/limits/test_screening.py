"""Screening: which welds of an unlabelled archive are fault-free."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from lfwbatch.errors import LimitsError
from lfwbatch.limits import LimitSettings, build_limits, screen, summarise

from .conftest import MODEL, SHEET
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


def quiet_forging(rng, index: int, burst: float = 0.0, noise: float = 1e-6):
    """A weld whose servo-drive residual in forging is as on the synthetic plant: almost
    zero (``noise`` [1] rms), but for the switch to load control (0.05 for 20 ms, its size
    differing up to 9 times between welds); ``burst`` [1] adds FC3's 4 Hz bursts of that
    amplitude."""
    t, phases, r = weld(rng, index)
    f0, f1 = phases["forging"]
    hold = (t >= f0) & (t < f1)
    drive = np.where(hold, noise * rng.standard_normal(t.size), r["servo_drive"])
    drive[(t >= f0) & (t < f0 + 0.02)] += 0.05 * rng.uniform(1 / 3, 3)
    on = ((t >= f0 + 0.4) & (t < f0 + 0.9)) | ((t >= f0 + 1.1) & (t < f0 + 1.4))
    r["servo_drive"] = drive + burst * on * np.sin(2 * np.pi * 4.0 * (t - f0))
    return t, phases, r


@pytest.fixture(scope="module")
def quiet(settings):
    """12 fault-free welds of that kind and one with 0.01 bursts (the faulty one last)."""
    rng = np.random.default_rng(31)
    welds = [quiet_forging(rng, i) for i in range(12)] + [quiet_forging(rng, 12, 0.01)]
    return [summarise(weld_residuals(*w, i), settings) for i, w in enumerate(welds)]


def test_a_burst_the_phase_statistics_miss_is_found_on_the_aligned_envelopes(quiet, settings):
    *healthy, bad = screen(quiet, [], settings, "blisk-a")
    assert all(v.accepted for v in healthy), [v.reason for v in healthy if not v.accepted]
    assert not bad.accepted
    assert (bad.signal, bad.kind, bad.phase, bad.statistic) == (
        "servo_drive", "level", "forging", "envelope",
    )  # fmt: skip
    assert bad.z > settings.screen_envelope_z
    # the bursts cover 27-60 % and 73-93 % of forging; the stretch named is one of them
    start, end = bad.where
    assert (0.2 < start < 0.3 and 0.55 < end < 0.7) or (0.65 < start < 0.75 and 0.9 < end < 1)
    assert bad.reason.startswith("servo_drive residual envelope in forging is up to ")
    assert f"times the median of 13 welds from {100 * start:.0f} % to {100 * end:.0f} %" in (
        bad.reason
    )
    assert f"robust z > {settings.screen_envelope_z:g} on " in bad.reason
    # the whole-phase statistics alone do not see it (the switch transient dominates them)
    alone = dataclasses.replace(settings, screen_envelope_z=1e9)
    assert screen(quiet, [], alone, "blisk-a")[-1].accepted


def test_welds_that_scatter_by_decades_do_not_hide_a_burst(settings):
    """The synthetic plant's forging servo-drive residual is numerical noise, 1e-11 to 1e-8
    from weld to weld: a MAD of decades would hide a burst 10^5 times their median."""
    rng = np.random.default_rng(5)
    noise = 10.0 ** rng.uniform(-10, -7, 13)
    welds = [quiet_forging(rng, i, 0.01 * (i == 12), noise[i]) for i in range(13)]
    pool = [summarise(weld_residuals(*w, i), settings) for i, w in enumerate(welds)]
    *healthy, bad = screen(pool, [], settings)
    assert all(v.accepted for v in healthy) and not bad.accepted
    assert (bad.signal, bad.phase, bad.statistic) == ("servo_drive", "forging", "envelope")
    wide = dataclasses.replace(settings, screen_envelope_max_spread=100.0)
    assert screen(pool, [], wide)[-1].accepted  # the MAD alone: z below the threshold


def with_burst(summary, points: int, factor: float = 1e4):
    """``summary`` with its position-sensor level envelope ``factor`` times higher on
    ``points`` aligned points from the middle of burn-off."""
    env = summary.envelopes.copy()
    i, j = summary.signals.index("position_m"), 0
    first = 3 * 256 + 128
    env[i, j, first : first + points] *= factor
    return dataclasses.replace(summary, weld_id="W0999", envelopes=env)


def test_an_envelope_stretch_shorter_than_the_persistence_does_not_screen(summaries, settings):
    n = settings.screen_envelope_points
    short = screen([*summaries, with_burst(summaries[0], n - 1)], [], settings)
    assert all(v.accepted for v in short), [v.reason for v in short if not v.accepted]
    *healthy, bad = screen([*summaries, with_burst(summaries[0], n)], [], settings)
    assert all(v.accepted for v in healthy) and not bad.accepted
    assert (bad.signal, bad.phase, bad.where) == ("position_m", "burn_off", (0.5, 0.5 + n / 256))
    found = re.search(
        r"up to (\d+) times the median of 13 welds from 50 % to 56 % of the ph", bad.reason
    )
    assert found and 1e4 <= int(found[1]) < 2e4, bad.reason  # 1e4 x a weld near the median


def test_a_new_weld_is_judged_against_the_stored_envelopes(tmp_path, quiet, settings):
    path = tmp_path / "db"
    build_limits(path, quiet[:12], component="blisk-a", sheet_sha256=SHEET, model_sha256=MODEL)
    report = build_limits(
        path, quiet[12:], component="blisk-a", sheet_sha256=SHEET, model_sha256=MODEL
    )
    assert [w for w, _ in report.screened_out] == [quiet[12].weld_id]
    assert "servo_drive residual envelope in forging" in report.screened_out[0][1]


def test_envelope_screening_is_independent_of_order(quiet, settings):
    first = {v.weld_id: (v.accepted, v.reason) for v in screen(quiet, [], settings)}
    again = {v.weld_id: (v.accepted, v.reason) for v in screen(quiet[::-1], [], settings)}
    assert first == again and [w for w, (a, _) in first.items() if not a] == ["W0012"]


def test_envelope_persistence_must_fit_in_a_phase():
    with pytest.raises(LimitsError, match="screen_envelope_points must be an integer from 1 to "
                       r"points_per_phase \(64\), got 65"):  # fmt: skip
        LimitSettings(points_per_phase=64, screen_envelope_points=65)


def test_new_welds_are_screened_against_the_last_welds_added_only(
    tmp_path, quiet, settings, monkeypatch
):
    """A database that nightly --learn grows is not read whole at every run: new welds
    meet the last SCREEN_REFERENCE welds added (here 9 of 12), and still the burst."""
    from lfwbatch.limits import database

    path = tmp_path / "db"
    build_limits(path, quiet[:8], component="blisk-a", sheet_sha256=SHEET, model_sha256=MODEL)
    build_limits(path, quiet[8:12], component="blisk-a", sheet_sha256=SHEET, model_sha256=MODEL)
    monkeypatch.setattr(database, "SCREEN_REFERENCE", 9)
    seen = []
    real = database.screen
    monkeypatch.setattr(
        database,
        "screen",
        lambda new, ref, *a: seen.append([w.weld_id for w in ref]) or real(new, ref, *a),
    )
    report = build_limits(
        path, quiet[12:], component="blisk-a", sheet_sha256=SHEET, model_sha256=MODEL
    )
    assert seen == [[w.weld_id for w in quiet[3:12]]]  # the last 9 added, in weld-id order
    assert [w for w, _ in report.screened_out] == [quiet[12].weld_id]
