"""Isolation: fault signatures as data, scored against detected patterns."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.errors import LimitsError
from lfwbatch.limits import diagnose_residuals, load_signatures

from . import synthetic as sy


def diagnose(limits, inject=None, seed: int = 2024, signatures=None, **kw):
    rng = np.random.default_rng(seed)
    t, phases, r = sy.weld(rng, 0)
    if inject is not None:
        inject(t, phases, r, **kw)
    return diagnose_residuals(r, t, phases, limits, signatures=signatures)


def test_the_shipped_table_holds_the_four_thesis_faults():
    table = load_signatures()
    assert [f.id for f in table.faults] == ["fc1", "fc2", "fc3", "fc4"]
    texts = {f.id: f.diagnosis for f in table.faults}
    assert texts == {
        "fc1": "Check hydraulic service manifold",
        "fc2": "Valve instabilities",
        "fc3": "Check wiring connections",
        "fc4": "Electronics failure",
    }
    assert table.get("fc4").detector == "spike"
    assert "relief valve" in table.get("fc1").action
    assert all("mechanical engineer" in f.action for f in table.faults)
    with pytest.raises(LimitsError, match="no fault signature 'fc9'; known: fc1, fc2, fc3, fc4"):
        table.get("fc9")


def fc1_without_supply_channel(t, phases, r, magnitude=1.0):
    """FC1 on a machine that does not record the supply pressure."""
    sy.fc1(t, phases, r, magnitude=magnitude)
    del r["supply_pressure_pa"]


@pytest.mark.parametrize(
    ("inject", "magnitude", "expected"),
    [
        (sy.fc1, 1.0, "fc1"),
        (fc1_without_supply_channel, 0.5, "fc1"),
        (sy.fc2, 1.0, "fc2"),
        (sy.fc2_null_pressures, 1.0, "fc2"),
        (sy.fc3, 1.0, "fc3"),
        (sy.fc3, 0.5, "fc3"),  # the first, weak appearance
        (sy.fc4, 1.0, "fc4"),
    ],
)
def test_each_fault_case_is_isolated(limits, inject, magnitude, expected):
    d = diagnose(limits, inject, magnitude=magnitude)
    assert d.fault_detected and d.status == "fault"
    assert d.fault_case == expected
    scores = [c.score for c in d.candidates]
    assert scores == sorted(scores, reverse=True)
    assert all(0.0 <= s <= 1.0 for s in scores)
    assert d.candidates[0].fault_case == expected and scores[0] >= limits.settings.min_score
    assert scores[1] < scores[0] - 0.2  # clearly ahead of the runner-up
    if expected == "fc4":
        assert d.spike  # found by the spike detector


def fc1_other_secondaries(t, phases, r, magnitude=1.0):
    """FC1 where the actuator pressures stay within limits but a resonator position trips
    (Table 10 says the opposite for both)."""
    on = (t >= phases["ramp_up"][0]) & (t < phases["ramp_down"][1])
    wave = np.sin(2 * np.pi * 12.0 * t) * on
    r["supply_pressure_pa"] = r["supply_pressure_pa"] + 15e5 * wave
    r["position_m"] = r["position_m"] + 12e-6 * wave
    r["resonator_x1_m"] = r["resonator_x1_m"] + 5e-5 * wave


def fc3_other_secondaries(t, phases, r, magnitude=1.0):
    """FC3 where the in-plane force also trips (Table 12: not tripped)."""
    sy.fc3(t, phases, r, magnitude=magnitude)
    f0 = phases["forging"][0]
    burst = (t >= f0 + 0.2) & (t < f0 + 0.7)
    r["force_n"] = r["force_n"] + 4e3 * np.sin(2 * np.pi * 4.0 * (t - f0)) * burst


def fc2_other_secondaries(t, phases, r, magnitude=1.0):
    """FC2 where the in-plane position also trips (Table 11: not tripped)."""
    sy.fc2(t, phases, r)
    on = t >= phases["forging"][0] + 0.3
    r["position_m"] = r["position_m"] + 2e-5 * np.sin(2 * np.pi * 80.0 * t) * on


@pytest.mark.parametrize(
    ("inject", "expected", "extra", "missing"),
    [
        (fc1_other_secondaries, "fc1", "resonator_x1_m", "actuator_p1_pa"),
        (fc3_other_secondaries, "fc3", "force_n", None),
        (fc2_other_secondaries, "fc2", "position_m", None),
    ],
)
def test_isolation_holds_when_secondary_signals_trip_differently_from_the_thesis_tables(
    limits, inject, expected, extra, missing
):
    d = diagnose(limits, inject)
    table = load_signatures().get(expected).table
    assert extra in d.tripped and table[extra] is False
    if missing is not None:
        assert missing not in d.tripped and table[missing] is True
    assert d.fault_case == expected


def test_a_leading_signal_counts_where_the_signature_says_it_shows(limits):
    """FC2's actuator pressures lead in the holds (valves at null): the same offset during
    conditioning is not worn-valve evidence."""
    held = diagnose(limits, sy.fc2_null_pressures)

    def offset_in_conditioning(t, phases, r, magnitude=1.0):
        sy.fc2(t, phases, r)
        on = (t >= phases["conditioning"][0]) & (t < phases["conditioning"][1])
        r["actuator_p1_pa"] = r["actuator_p1_pa"] - 10e5 * on
        r["actuator_p2_pa"] = r["actuator_p2_pa"] - 10e5 * on

    moved = diagnose(limits, offset_in_conditioning)
    parts = {d: {c.fault_case: c for c in d.candidates}["fc2"].parts for d in (held, moved)}
    assert {"actuator_p1_pa", "actuator_p2_pa"} <= set(moved.tripped)
    assert parts[held]["leading"] == pytest.approx(1.0, abs=0.02)
    # force (weight 2 of 4) still leads in forging; of the pressures only C1's forging
    # oscillation (sy.fc2) counts, not their offset in conditioning
    assert 0.5 - 0.02 <= parts[moved]["leading"] <= 0.75


def test_a_quiet_signal_that_trips_counts_against_the_signature(limits):
    """A loose connection cannot move the supply pressure: FC4 with a supply disturbance
    loses its quiet part (and nothing else)."""

    def fc4_and_supply(t, phases, r, magnitude=1.0):
        sy.fc4(t, phases, r)
        start = phases["conditioning"][0]
        on = (t >= start + 0.1) & (t < start + 0.3)
        r["supply_pressure_pa"] = r["supply_pressure_pa"] - 5e5 * on

    clean, disturbed = diagnose(limits, sy.fc4), diagnose(limits, fc4_and_supply)
    assert "supply_pressure_pa" in disturbed.tripped and "supply_pressure_pa" not in clean.tripped
    a, b = ({c.fault_case: c for c in d.candidates}["fc4"] for d in (clean, disturbed))
    assert a.parts["quiet"] == 1.0 and b.parts["quiet"] == 0.0
    assert {k: v for k, v in b.parts.items() if k != "quiet"} == pytest.approx(
        {k: v for k, v in a.parts.items() if k != "quiet"}, abs=1e-12
    )
    weights = load_signatures().get("fc4").weights
    norm = sum(weights[k] for k in a.parts)
    assert a.score - b.score == pytest.approx(weights["quiet"] / norm, abs=1e-9)


def resonator_only(t, phases, r, magnitude=1.0):
    start, end = phases["conditioning"]
    on = (t >= start + 0.2) & (t < start + 0.6)
    r["resonator_x1_m"] = r["resonator_x1_m"] + 8e-5 * np.sin(2 * np.pi * 7.0 * t) * on


def test_a_pattern_no_signature_matches_is_an_unknown_fault(limits):
    d = diagnose(limits, resonator_only)
    assert d.status == "fault" and d.fault_case is None
    assert d.tripped == ("resonator_x1_m",)
    assert d.diagnosis.startswith("Unknown fault pattern: resonator C1 position out of limits")
    assert "closest known fault" in d.diagnosis
    assert d.action == load_signatures().unknown_action
    assert d.candidates[0].score < limits.settings.min_score


def p2_re_zeroed(t, phases, r, magnitude=1.0):
    r["actuator_p2_pa"] = r["actuator_p2_pa"] + 2.0e5  # a transducer's zero moved 2 bar


def test_an_unknown_pattern_of_unread_transducers_from_contact_points_to_calibration(limits):
    """A transducer re-zeroed after the limits were built (a field review's foreign export:
    actuator p2 +2 %, every healthy weld an unknown fault, closest fc2): the words say what
    that pattern most likely is. A pattern that starts later, or trips a signal the loop
    reads, does not get them."""
    d = diagnose(limits, p2_re_zeroed)
    assert d.status == "fault" and d.fault_case is None and d.tripped == ("actuator_p2_pa",)
    assert "check its calibration" in d.diagnosis
    assert "check its calibration" not in diagnose(limits, resonator_only).diagnosis


SITE = """
[fault.site-accumulator]
name = "Resonator accumulator fault"
diagnosis = "Check resonator accumulator"
cause = "a nitrogen piston sticks"
action = "Call the mechanical engineer; maintenance checks the resonator accumulators."
detector = "level"
phases = ["conditioning"]
leading = { resonator_x1_m = 1.0, resonator_x2_m = 1.0 }

[fault.site-accumulator.character]
band_hz = [2.0, 20.0]
"""


def test_a_site_adds_its_own_fault_without_code(limits, tmp_path):
    site = tmp_path / "site.toml"
    site.write_text(SITE)
    table = load_signatures(site)
    assert [f.id for f in table.faults][-1] == "site-accumulator"
    d = diagnose(limits, resonator_only, signatures=table)
    assert d.fault_case == "site-accumulator"
    assert d.diagnosis.startswith("Check resonator accumulator")
    # the shipped faults are still isolated with the extended table
    assert diagnose(limits, sy.fc2, signatures=table).fault_case == "fc2"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            '[fault.x]\nname = "n"\ncolour = "red"\n',
            "unknown key\\(s\\) colour; allowed: action, cause",
        ),
        ('[fault.x]\nname = "n"\n', "missing key 'diagnosis'"),
        (SITE.replace('"conditioning"', '"welding"'), "unknown phase\\(s\\) \\['welding'\\]"),
        (
            SITE.replace("resonator_x1_m = 1.0", "resonator_x9 = 1.0"),
            "unknown signal 'resonator_x9'",
        ),
        (SITE.replace("[2.0, 20.0]", "[20.0, 2.0]"), "character.band_hz: must be \\[low, high\\]"),
        (SITE.replace("band_hz", "loudness"), "character: unknown key 'loudness'"),
        (SITE.replace('"level"', '"magic"'), "detector 'magic' must be one of level, spike, any"),
        ("[fault.x\n", "not valid TOML"),
        ("colour = 1\n" + SITE, "unknown top-level key\\(s\\) colour"),
        (
            SITE.replace(
                "resonator_x1_m = 1.0", 'resonator_x1_m = { weight = 1.0, phase = ["contact"] }'
            ),
            "leading.resonator_x1_m: needs 'weight' and may have 'phases'; unknown key\\(s\\) phase",
        ),
        (
            SITE.replace(
                "resonator_x1_m = 1.0", 'resonator_x1_m = { weight = 1.0, phases = ["hold"] }'
            ),
            "leading.resonator_x1_m phases: unknown phase\\(s\\) \\['hold'\\]",
        ),
        (
            SITE.replace('detector = "level"', 'detector = "level"\nquiet = ["supply_pressure"]'),
            "quiet: unknown signal 'supply_pressure'",
        ),
    ],
)
def test_a_malformed_signature_file_is_an_error_naming_the_key(tmp_path, text, message):
    site = tmp_path / "bad.toml"
    site.write_text(text)
    with pytest.raises(LimitsError, match=message):
        load_signatures(site)


def test_several_problems_are_reported_at_once(tmp_path):
    site = tmp_path / "bad.toml"
    site.write_text(SITE.replace('"conditioning"', '"welding"').replace("[2.0, 20.0]", "[3]"))
    with pytest.raises(LimitsError, match="unknown phase.*; .*band_hz"):
        load_signatures(site)
