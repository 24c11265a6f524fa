"""Weld-cycle phases from the recording: correct within one period, whatever the durations."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lfwbatch.channels import OSCILLATION, PHASES
from lfwbatch.errors import RecordingError
from lfwbatch.io.phases import detect_phases
from lfwbatch.io.weld import Weld
from tests.weldfactory import Cycle, make_weld

#: Duration factors (contact, ramp up, conditioning, burn-off, ramp down, forging): the
#: corners of +-20 % that stress the rules most, and a few mixed cases.
FACTORS = [
    (0.8, 0.8, 0.8, 0.8, 0.8, 0.8),
    (1.2, 1.2, 1.2, 1.2, 1.2, 1.2),
    (0.8, 1.2, 0.8, 1.2, 0.8, 1.2),
    (1.2, 0.8, 1.2, 0.8, 1.2, 0.8),
    (1.0, 1.2, 1.2, 0.8, 0.8, 1.0),
    (1.1, 0.9, 0.8, 1.2, 1.2, 0.9),
]


def _true_edges(cycle: Cycle, combined: bool = False) -> np.ndarray:
    edges = np.array(cycle.edges())
    if combined:  # burn_off is empty and starts where ramp down starts
        edges[3] = edges[4]
    return edges


@pytest.mark.parametrize("factors", FACTORS)
@pytest.mark.parametrize(
    ("frequency_hz", "amplitude_m"), [(50.0, 1.5e-3), (60.0, 1.3e-3), (40.0, 1.7e-3)]
)
def test_boundaries_within_one_period_without_ramp_metadata(factors, frequency_hz, amplitude_m):
    cycle = Cycle().scaled(factors)
    weld = make_weld(
        cycle=cycle, frequency_hz=frequency_hz, amplitude_m=amplitude_m, ramp_metadata=False, seed=7
    )
    assert "ramp_up_s" not in weld.metadata and "ramp_down_s" not in weld.metadata
    phases = detect_phases(weld)
    period = 1.0 / frequency_hz
    # tolerance: one oscillation period [s]
    np.testing.assert_allclose(phases.edges, _true_edges(cycle), rtol=0, atol=period)
    assert not phases.combined_burn_off
    assert phases.frequency_hz == frequency_hz
    assert phases.amplitude_m == pytest.approx(amplitude_m, rel=0.01)  # sampled peaks, 1 %


@pytest.mark.parametrize("factors", FACTORS[:3])
def test_forging_from_the_command_when_control_mode_is_absent(factors):
    cycle = Cycle().scaled(factors)
    weld = make_weld(cycle=cycle, control_mode=False, ramp_metadata=False, seed=3)
    phases = detect_phases(weld)
    np.testing.assert_allclose(phases.edges, _true_edges(cycle), rtol=0, atol=1 / 50)  # 1 period
    # forging starts where the digital command holds still: within one sample, not the
    # ramp-down line's 2.5-2.8 ms (a late switch in the model trips a false loose wire)
    assert abs(phases.edges[5] - cycle.edges()[5]) < 1.0 / weld.sample_rate_hz


def test_a_command_that_never_holds_still_falls_back_to_the_ramp_down_line():
    cycle = Cycle()
    weld = make_weld(cycle=cycle, control_mode=False, ramp_metadata=False, seed=3)
    c = np.asarray(weld["command_position_m"], dtype=np.float64)
    noisy = c + np.random.default_rng(0).normal(0.0, 1e-7, len(c))  # an analogue command
    weld = dataclasses.replace(weld, channels={**weld.channels, "command_position_m": noisy})
    forging = detect_phases(weld).edges[5]
    assert abs(forging - cycle.edges()[5]) < 1 / 50  # one period, as the line gives
    assert abs(forging - cycle.edges()[5]) > 1.0 / weld.sample_rate_hz  # not the still point


@pytest.mark.parametrize("factors", FACTORS[:3])
def test_without_upset_conditioning_and_burn_off_are_one_phase(factors):
    cycle = Cycle().scaled(factors)
    weld = make_weld(cycle=cycle, upset=False, ramp_metadata=False)
    phases = detect_phases(weld)
    assert phases.combined_burn_off
    assert any("'conditioning' (burn_off is empty)" in n for n in phases.notes)
    start, end = phases.span("burn_off")
    assert start == end == phases.span("ramp_down")[0]
    np.testing.assert_allclose(phases.edges, _true_edges(cycle, combined=True), rtol=0, atol=1 / 50)


def test_flat_upset_is_reported_as_combined(weld):
    channels = {**weld.channels, "upset_m": np.zeros_like(weld.time_s)}
    phases = detect_phases(Weld(weld.time_s, channels, weld.metadata, weld.sample_rate_hz))
    assert phases.combined_burn_off
    assert any("upset_m grows only 0 µm" in n for n in phases.notes)


def test_recipe_metadata_has_no_influence(weld_factory):
    misleading = weld_factory(ramp_metadata=False)
    misleading.metadata.update(ramp_up_s=1.0, ramp_down_s=0.05)
    assert detect_phases(misleading).edges == detect_phases(weld_factory(ramp_metadata=False)).edges


def test_wrong_or_missing_frequency_falls_back_to_the_command(weld):
    wrong = Weld(weld.time_s, weld.channels, {**weld.metadata, "frequency_hz": 80.0}, 2048.0)
    phases = detect_phases(wrong)
    assert phases.frequency_hz == pytest.approx(50.0, rel=0.01)  # crossings over ~3.3 s, 1 %
    assert "disagrees with the command" in phases.notes[0]
    meta = {k: v for k, v in weld.metadata.items() if k != "frequency_hz"}
    phases = detect_phases(Weld(weld.time_s, weld.channels, meta, 2048.0))
    assert phases.frequency_hz == pytest.approx(50.0, rel=0.01)
    np.testing.assert_allclose(phases.edges, Cycle().edges(), rtol=0, atol=1 / 50)  # 1 period


def test_no_oscillation_is_an_error(weld):
    channels = {**weld.channels, "command_position_m": np.zeros_like(weld.time_s)}
    with pytest.raises(RecordingError, match="never leaves zero"):
        detect_phases(Weld(weld.time_s, channels, weld.metadata, 2048.0, source="w.csv"))


def test_masks_and_ranges_agree_with_a_scalar_loop(weld):
    phases = detect_phases(weld)
    t = weld.time_s
    ranges = phases.index_ranges(t)
    edges = phases.edges
    expected = []
    for x in t:  # scalar reference: the last phase whose start is <= x
        k = 0
        for i in range(1, 6):
            if x >= edges[i]:
                k = i
        expected.append(k)
    expected = np.array(expected)
    np.testing.assert_array_equal(phases.phase_index(t), expected)
    total = 0
    for k, name in enumerate(PHASES):
        mask = phases.mask(name, t)
        np.testing.assert_array_equal(mask, expected == k)
        i0, i1 = ranges[name]
        assert mask[i0:i1].all() and mask.sum() == i1 - i0
        total += mask.sum()
    assert total == len(t)
    osc = phases.mask(OSCILLATION, t)
    np.testing.assert_array_equal(osc, (expected >= 1) & (expected <= 4))
    assert ranges[OSCILLATION] == (ranges["ramp_up"][0], ranges["ramp_down"][1])
    with pytest.raises(RecordingError, match="unknown phase 'welding'"):
        phases.mask("welding", t)


def test_aligned_time_maps_each_phase_onto_its_unit_interval(weld):
    phases = detect_phases(weld)
    aligned = phases.aligned_time(weld.time_s)
    assert np.all(np.diff(aligned) >= 0)
    assert aligned[0] == 0.0 and aligned[-1] == pytest.approx(6.0, abs=1e-12)
    index = phases.phase_index(weld.time_s)
    np.testing.assert_array_equal(np.floor(aligned[:-1]).astype(int), index[:-1])


def test_to_dict_is_json_ready(weld):
    d = detect_phases(weld).to_dict()
    assert list(d["phases"]) == list(PHASES)
    assert d[OSCILLATION]["start_s"] == d["phases"]["ramp_up"]["start_s"]
    assert d["combined_burn_off"] is False


def test_phases_are_found_once_per_weld_and_again_for_a_changed_weld():
    """The nightly chain asks for a weld's phases five times: the first answer is kept with
    the weld object, and a weld made from it with other samples gets its own."""
    import dataclasses

    cycle = Cycle()
    weld = make_weld(cycle=cycle, ramp_metadata=False, seed=11)
    first = detect_phases(weld)
    assert detect_phases(weld) is first
    later = 0.5  # [s] the same recording with its command delayed
    shift = int(round(later * weld.sample_rate_hz))
    command = np.concatenate((np.zeros(shift), weld["command_position_m"][:-shift]))
    moved = dataclasses.replace(weld, channels={**weld.channels, "command_position_m": command})
    again = detect_phases(moved)
    assert again is not first
    assert again.edges[1] == pytest.approx(first.edges[1] + later, abs=1 / 50)
    assert detect_phases(weld) is first
