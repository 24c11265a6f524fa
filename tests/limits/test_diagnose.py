"""diagnose_residuals: the record behind ``lfwbatch diagnose --json`` and the plot arrays."""

from __future__ import annotations

import dataclasses
import json
import time

import numpy as np
import pytest

from lfwbatch.errors import LimitsError
from lfwbatch.limits import diagnose_residuals

from . import synthetic as sy

JSON_FIELDS = [
    "weld_id", "component", "status", "fault_detected", "fault_case", "diagnosis", "action",
    "tripped", "first_trip_s", "spike", "candidates", "leading", "signals",
]  # fmt: skip


def test_no_false_alarm_on_fault_free_welds(limits):
    held_out = sy.healthy_welds(30, seed=31337, start=100)
    training = sy.healthy_welds(12, seed=7)  # the welds the limits were learnt from
    for w in held_out + training:
        d = diagnose_residuals(w.residuals, w.time_s, w.phases, limits)
        worst = max(d.signals.values(), key=lambda s: s.peak_ratio)
        assert d.status == "healthy", (w.weld_id, d.tripped, worst.signal, worst.peak_ratio)
        assert d.fault_case is None and d.candidates == () and d.tripped == ()


def test_healthy_record(limits):
    w = sy.healthy_welds(1, seed=5, start=300)[0]
    d = diagnose_residuals(w.residuals, w.time_s, w.phases, limits)
    record = d.to_record(w.weld_id)
    assert list(record) == JSON_FIELDS
    signals = record.pop("signals")
    # margin to the limit per signal: the largest |r| / limit and when it happened,
    # recomputed here from the residual and the limit the detector returned
    assert set(signals) == set(d.signals)
    for name, rec in signals.items():
        det = d.signals[name]
        ratio = np.abs(w.residuals[name]) / det.limit
        k = int(np.argmax(ratio))
        assert rec["peak_ratio"] == pytest.approx(ratio[k], rel=1e-5) and rec["peak_ratio"] < 1
        assert rec["peak_time_s"] == pytest.approx(w.time_s[k], abs=1e-6)
        assert rec["tripped"] is False and 0 <= rec["spike_peak_ratio"] < 1
        assert rec["first_trip_phase"] is None
    assert record == {
        "weld_id": "W0300",
        "component": "blisk-a",
        "status": "healthy",
        "fault_detected": False,
        "fault_case": None,
        "diagnosis": f"Healthy: all {len(sy.SCALES)} monitored signals stayed within their limits.",
        "action": "None: carry on welding.",
        "tripped": [],
        "first_trip_s": {},
        "spike": False,
        "candidates": [],
        "leading": [],
    }


def test_fault_record_and_four_panel_arrays(limits):
    rng = np.random.default_rng(8)
    t, phases, r = sy.weld(rng, 0)
    sy.fc2(t, phases, r)
    d = diagnose_residuals(r, t, phases, limits)
    record = d.to_record("W0001")
    json.dumps(record, allow_nan=False)  # strict JSON
    assert record["status"] == "fault" and record["fault_detected"] is True
    assert record["fault_case"] == "fc2"
    assert record["diagnosis"].startswith("Valve instabilities: force holding oscillation")
    assert (
        "First out of limits: in-plane force at" in record["diagnosis"]
        and "(forging)" in record["diagnosis"]
    )
    assert record["action"].startswith("Stop welding and call the mechanical engineer")
    assert record["tripped"][0] == "force_n"
    assert set(record["first_trip_s"]) == set(record["tripped"])
    # fc2's signature leads with force and the actuator pressures: the others followed
    assert "force_n" in record["leading"] and set(record["leading"]) <= set(record["tripped"])
    assert set(record["leading"]) <= {"force_n", "actuator_p1_pa", "actuator_p2_pa"}
    assert (
        record["signals"]["force_n"]["tripped"] and record["signals"]["force_n"]["peak_ratio"] > 1
    )
    onset = phases["forging"][0] + 0.3
    assert 0 <= record["first_trip_s"]["force_n"] - onset < 0.05  # within 50 ms of the onset
    assert record["signals"]["force_n"]["first_trip_phase"] == "forging"  # as the text says
    assert [c["fault_case"] for c in record["candidates"]][0] == "fc2"
    assert {c["fault_case"] for c in record["candidates"]} == {"fc1", "fc2", "fc3", "fc4"}
    # the panels: residual, limit, trips and fault detection on the weld's time base
    force = d.signals["force_n"]
    for arr in (
        force.residual,
        force.limit,
        force.trip,
        force.fault,
        force.spike_limit,
        force.spike_fault,
    ):
        assert arr.shape == t.shape
    assert force.trip.dtype == bool and force.fault.dtype == bool
    np.testing.assert_array_equal(force.trip, np.abs(r["force_n"]) > force.limit)
    assert not force.fault[force.trip == 0].any()  # a fault only where the limit is tripped
    rows = {row["signal"]: row for row in d.trip_table()}
    assert rows["force_n"]["tripped"] and rows["force_n"]["label"] == "in-plane force"
    assert not rows["resonator_x1_m"]["tripped"]


def test_missing_signals_are_reported_as_unmonitored(limits):
    w = sy.healthy_welds(1, seed=6, start=400)[0]
    residuals = {k: v for k, v in w.residuals.items() if k != "supply_pressure_pa"}
    residuals["upset_m"] = np.zeros(w.time_s.size)
    d = diagnose_residuals(residuals, w.time_s, w.phases, limits)
    assert d.unmonitored == ("supply_pressure_pa", "upset_m")
    assert "supply_pressure_pa" not in d.signals


def test_diagnosis_is_fast_with_warm_caches(limits):
    w = sy.healthy_welds(1, seed=9, start=500)[0]
    diagnose_residuals(w.residuals, w.time_s, w.phases, limits)  # warm
    start = time.perf_counter()
    diagnose_residuals(w.residuals, w.time_s, w.phases, limits)
    assert time.perf_counter() - start < 1.0  # issue target: under 1 s in-process


def test_an_unknown_pattern_of_many_signals_reads_as_a_sentence():
    from lfwbatch.limits.diagnose import _signals_words

    many = ("force_n", "position_m", "actuator_p1_pa", "actuator_p2_pa", "servo_drive")
    assert _signals_words(many) == "5 signals"
    assert _signals_words(many[:3]) == "in-plane force, in-plane position and actuator C1 pressure"
    assert _signals_words(many[:1]) == "in-plane force"


def test_a_weld_of_a_machine_the_limits_were_not_learnt_from_is_refused(limits, weld):
    """Machines differ: a weld is diagnosed only against limits learnt on its machine
    (before: any machine's, and healthy LF60-2 welds came out as FC3); limits of two
    machines take both; a weld or limits that do not say, any (as before)."""
    from lfwbatch.api import check_machine

    def of(machine_id):
        return dataclasses.replace(weld, metadata={**weld.metadata, "machine_id": machine_id})

    both = dataclasses.replace(limits, machines=("LF60-1", "LF60-2"))
    assert check_machine(of("LF60-1"), both, "DB") is None
    assert check_machine(of("LF60-2"), both, "DB") is None
    one = dataclasses.replace(limits, machines=("LF60-1",))
    with pytest.raises(LimitsError) as refused:
        check_machine(of("LF60-2"), one, "DB")
    assert str(refused.value) == (
        "no limits for machine LF60-2 in DB for blisk-a (learnt from LF60-1): build limits "
        "from fault-free welds of LF60-2 (`lfwbatch limits build WELDS --out DB` adds them), "
        "or pass --any-machine to diagnose against another machine's limits"
    )
    note = check_machine(of("LF60-2"), one, "DB", any_machine=True)
    assert "LF60-2" in note and "LF60-1" in note and "--any-machine" in note
    assert check_machine(of(None), one, "DB") is None  # the weld does not say
    assert check_machine(of("LF60-2"), limits, "DB") is None  # nor do the limits
    with pytest.raises(LimitsError) as spelt:  # one machine, two spellings: say so
        check_machine(of("lf60-1 "), one, "DB")
    assert "learnt from LF60-1, which differs only in letter case or spaces" in str(spelt.value)
    assert "make the exports' machine_id agree" in str(spelt.value)


def test_a_weld_of_another_recipe_is_refused(limits, weld):
    """A weld whose frequency is off its limits' welds' by more than 5 % is another recipe
    (a blisk-b weld labelled blisk-a read as FC4, "Stop welding"); within it, diagnosed;
    limits that do not know their welds' frequency, as before."""
    from lfwbatch.api import check_frequency

    def at(hz):
        return dataclasses.replace(weld, metadata={**weld.metadata, "frequency_hz": hz})

    learnt = dataclasses.replace(limits, frequency_hz=50.0)
    check_frequency(at(51.5), learnt)
    with pytest.raises(LimitsError, match=r"60 Hz.*50 Hz.*Is its component right"):
        check_frequency(at(60.0), learnt)
    check_frequency(at(60.0), dataclasses.replace(limits, frequency_hz=float("nan")))


def test_resampling_on_read_does_not_make_a_slower_recording_comparable(limits, weld):
    """A 1024 Hz recording read with --resample 2048 is still a 1024 Hz recording (read so,
    a healthy weld was diagnosed FC4); a 4096 Hz one is decimated as before; limits learnt
    from welds recorded at 2000 Hz and resampled take welds recorded and read alike."""
    from lfwbatch.api import check_recorded_rate
    from lfwbatch.errors import RecordingError

    def read_from(hz):
        note = f"resample:rate_hz=2048:from={hz:g}"
        return dataclasses.replace(weld, processing=(*weld.processing, note))

    with pytest.raises(RecordingError, match=r"--resample.*recorded at 1024 Hz"):
        check_recorded_rate(read_from(1024), limits)
    with pytest.raises(RecordingError, match=r"recorded at 2000 Hz"):
        check_recorded_rate(read_from(2000), limits)
    check_recorded_rate(read_from(4096), limits)
    check_recorded_rate(weld, limits)  # not resampled: the rate check of diagnose as before
    check_recorded_rate(read_from(2000), dataclasses.replace(limits, recorded_at_hz=2000.0))


def test_samples_that_went_unjudged_are_named_in_the_text(limits):
    """A lost stretch of position (NaN residual) cannot trip: "within limits" must not be
    read as covering it (a field review: 21 lost samples, no word of them)."""
    w = sy.healthy_welds(1, seed=5, start=300)[0]
    r = {s: v.copy() for s, v in w.residuals.items()}
    r["position_m"][1000:1021] = np.nan
    d = diagnose_residuals(r, w.time_s, w.phases, limits)
    assert d.status == "healthy"
    assert d.diagnosis.endswith(
        "Not judged: 21 samples (10.3 ms) of the in-plane position, lost in the recording or "
        "next to a gap --repair filled."
    )
    assert "Not judged" not in diagnose_residuals(w.residuals, w.time_s, w.phases, limits).diagnosis
