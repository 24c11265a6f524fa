"""Detection: trips, persistence and the spike detector (thesis 6.3)."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest

from lfwbatch.channels import PHASES
from lfwbatch.errors import LimitsError
from lfwbatch.limits import (
    ComponentLimits,
    LimitSettings,
    PhaseGrid,
    WeldResiduals,
    detect,
)
from lfwbatch.limits.detect import detect_signal, persist, required_samples, runs
from lfwbatch.limits.spike import reach_samples, spike_signal

from .synthetic import learnt_limits

FS = 2048.0


def cycle(burn_off_s: float = 1.0):
    edges = np.concatenate([[0.0], np.cumsum([0.3, 0.2, 0.8, burn_off_s, 0.2, 0.8])])
    t = np.arange(0.0, edges[-1], 1 / FS)
    return t, {p: (float(edges[k]), float(edges[k + 1])) for k, p in enumerate(PHASES)}


def flat_limits(
    level: float = 1.0, spike: float = 1e12, signals=("position_m",)
) -> ComponentLimits:
    s = LimitSettings()
    size = PhaseGrid(s.points_per_phase).size
    env = {}
    for name in signals:
        env[(name, "level")] = np.full(size, level)
        env[(name, "spike")] = np.full(size, spike)
    return ComponentLimits("blisk-a", s, "s" * 64, "m" * 64, 8, dict.fromkeys(signals, 8), env)


def test_required_samples_at_2048_hz():
    assert required_samples(0.003, FS) == 7  # 6 samples are 2.93 ms, 7 are 3.42 ms
    assert required_samples(0.0, FS) == 1
    assert required_samples(1 / FS, FS) == 1


def test_runs_and_persistence_filter():
    trip = np.array([0, 1, 1, 0, 1, 1, 1, 1, 0, 1], dtype=bool)
    starts, ends = runs(trip)
    assert starts.tolist() == [1, 4, 9] and ends.tolist() == [3, 8, 10]
    fault, s, e = persist(trip, 3)
    assert s.tolist() == [4] and e.tolist() == [8]
    # the fault is raised once the trip has lasted 3 samples and held until it ends
    assert fault.tolist() == [0, 0, 0, 0, 0, 0, 1, 1, 0, 0]


@pytest.mark.parametrize(("duration_s", "faulted"), [(0.002, False), (0.004, True)])
def test_a_2_ms_trip_does_not_fault_a_4_ms_trip_does(duration_s, faulted):
    t, phases = cycle()
    limits = flat_limits(level=1.0)  # limit = margin x 1.0 (margin < 2, so 2.0 trips)
    r = np.zeros(t.size)
    i0 = np.searchsorted(t, 1.5)
    n = int(duration_s * FS)  # 4 or 8 samples
    r[i0 : i0 + n] = 2.0
    d = detect_signal("position_m", r, t, phases, limits, limits.settings)
    assert d.trip.sum() == n
    assert d.level_fault is faulted
    assert bool(d.fault.any()) is faulted
    if faulted:
        assert d.first_trip_s == pytest.approx(t[i0], abs=0)
        assert d.first_trip_phase == "burn_off"  # burn-off runs from 1.3 s to 2.3 s
        assert np.flatnonzero(d.fault)[0] == i0 + 6  # confirmed on the 7th sample (3.4 ms)
    else:
        assert d.first_trip_s is None and d.first_trip_phase is None
    assert d.peak_ratio == pytest.approx(2.0 / limits.settings.margin, rel=1e-12)


def test_persistence_is_configurable():
    t, phases = cycle()
    limits = flat_limits()
    r = np.zeros(t.size)
    r[3000:3008] = 2.0  # 3.9 ms
    lenient = dataclasses.replace(limits.settings, persistence_s=0.005)
    assert detect_signal("position_m", r, t, phases, limits, limits.settings).level_fault
    assert not detect_signal("position_m", r, t, phases, limits, lenient).level_fault


def test_lost_samples_never_trip():
    t, phases = cycle()
    limits = flat_limits()
    r = np.full(t.size, np.nan)
    d = detect_signal("position_m", r, t, phases, limits, limits.settings)
    assert not d.trip.any() and not d.spike_trip.any() and not d.tripped


def ripple_weld(rng, index: int, spike_amplitude: float = 0.0):
    """A residual of 1.0 (+-5 %) at 50 Hz during oscillation, 0.005 noise, welds +-20 % long."""
    t, phases = cycle(burn_off_s=rng.uniform(0.8, 1.2))
    osc = (t >= phases["ramp_up"][0]) & (t < phases["ramp_down"][1])
    r = rng.uniform(0.95, 1.05) * np.sin(2 * np.pi * 50 * t) * osc + 0.005 * rng.standard_normal(
        t.size
    )
    at = None
    if spike_amplitude:
        # 3 ms spike starting at a zero crossing of the ripple, in burn-off
        at = phases["burn_off"][0] + 0.3
        i0 = np.searchsorted(t, at)
        r[i0 : i0 + 6] += spike_amplitude
    residuals = {"position_m": r}
    sha = hashlib.sha256(r.tobytes()).hexdigest()
    return WeldResiduals(f"R{index}", "blisk-a", sha, t, residuals, phases), at


@pytest.fixture(scope="module")
def ripple_limits(tmp_path_factory):
    rng = np.random.default_rng(5)
    welds = [ripple_weld(rng, i)[0] for i in range(8)]
    return learnt_limits(tmp_path_factory.mktemp("ripple") / "db", welds)


def test_spike_detector_catches_a_small_spike_the_level_detector_misses(ripple_limits):
    rng = np.random.default_rng(99)
    for k in range(3):
        weld, at = ripple_weld(rng, 100 + k, spike_amplitude=0.2)  # 20 % of the ripple
        d = detect_signal(
            "position_m",
            weld.residuals["position_m"],
            weld.time_s,
            weld.phases,
            ripple_limits,
            ripple_limits.settings,
        )
        assert not d.level_fault  # |r| stays under the level limit (about 1.3)
        assert d.peak_ratio < 1.0
        assert d.spike_detected
        assert d.first_trip_s == pytest.approx(at, abs=0.004)  # zero-phase filter: no delay
        assert d.first_trip_phase == "burn_off"
    clean, _ = ripple_weld(rng, 200)
    d = detect_signal(
        "position_m",
        clean.residuals["position_m"],
        clean.time_s,
        clean.phases,
        ripple_limits,
        ripple_limits.settings,
    )
    assert not d.tripped  # no false alarm on a held-out fault-free weld


def test_a_stretch_left_out_near_a_fill_raises_no_spike_and_a_spike_after_it_trips(ripple_limits):
    """``--repair``'s unjudged stretch (NaN 20 ms before to 60 ms after a filled sample) in a
    50 Hz residual: bridged by a line, its kinks passed the forward-backward high-pass ~20 ms
    either way and tripped the spike detector just outside (a false FC4 in healthy welds)."""
    rng = np.random.default_rng(7)
    for k in range(3):
        weld, _ = ripple_weld(rng, 300 + k)
        t, r = weld.time_s, weld.residuals["position_m"].copy()
        gap = weld.phases["burn_off"][0] + 0.3 + 0.004 * k
        r[(t >= gap - 0.02) & (t < gap + 0.0015 + 0.06)] = np.nan
        d = detect_signal("position_m", r, t, weld.phases, ripple_limits, ripple_limits.settings)
        assert not d.spike_trip.any() and not d.tripped
        i0 = np.searchsorted(t, gap + 0.2)  # a real spike 0.14 s after the stretch still trips
        r[i0 : i0 + 6] += 0.2
        d = detect_signal("position_m", r, t, weld.phases, ripple_limits, ripple_limits.settings)
        assert d.spike_detected and d.first_trip_s == pytest.approx(t[i0], abs=0.004)


def test_the_spike_signal_is_0_within_its_filters_reach_of_lost_samples():
    assert reach_samples(4, 100.0, 2048.0) == 47  # 23 ms: its step response below 1e-3
    for fs in (1024.0, 4096.0, 8192.0):  # a time [s], about the same at any rate
        assert reach_samples(4, 100.0, fs) / fs == pytest.approx(0.023, abs=0.004)
    assert reach_samples(4, 50.0, 2048.0) == pytest.approx(2 * 47, abs=2)  # 1 / corner
    sine = np.sin(2 * np.pi * 50 * np.arange(4096) / 2048.0)
    r = sine.copy()
    r[2000:2010] = np.nan
    x = spike_signal(r, 2048.0)
    assert not x[2000 - 47 : 2010 + 47].any() and x[2000 - 48] > 0 and x[2010 + 47] > 0
    # the bridge's kinks: 39x the sine's own spike signal before (it sat just outside)
    assert x[100:-100].max() <= 1.2 * spike_signal(sine, 2048.0)[100:-100].max()


def test_detect_reports_unmonitored_signals_and_refuses_other_envelope_settings():
    t, phases = cycle()
    limits = flat_limits(signals=("position_m", "force_n"))
    detections, unmonitored = detect(
        {"position_m": np.zeros(t.size), "stroke_m": np.zeros(t.size)}, t, phases, limits
    )
    assert list(detections) == ["position_m"]
    assert unmonitored == ("force_n", "stroke_m")
    other = dataclasses.replace(limits.settings, hold_s=0.05)
    with pytest.raises(LimitsError, match="limits rebuild"):
        detect({"position_m": np.zeros(t.size)}, t, phases, limits, other)
    with pytest.raises(LimitsError, match="samples"):
        detect({"position_m": np.zeros(5)}, t, phases, limits)


def test_detect_shares_the_time_base_work_and_gives_each_signal_detected_alone():
    """``detect`` computes the sample rate and the grid coordinate once per weld and hands
    them to every signal: the detections are exactly those of ``detect_signal`` alone."""
    t, phases = cycle()
    rng = np.random.default_rng(4)
    grid = PhaseGrid(LimitSettings().points_per_phase)
    limits = flat_limits(level=1.0, spike=40.0, signals=("position_m", "force_n"))
    limits = dataclasses.replace(
        limits, envelopes={k: v * (1 + rng.random(grid.size)) for k, v in limits.envelopes.items()}
    )
    residuals = {s: 1.5 * rng.standard_normal(t.size) for s in ("position_m", "force_n")}
    together, _ = detect(residuals, t, phases, limits)
    for s, r in residuals.items():
        alone = detect_signal(s, r, t, phases, limits, limits.settings)
        for f in dataclasses.fields(alone):
            a, b = getattr(together[s], f.name), getattr(alone, f.name)
            assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b, f.name
