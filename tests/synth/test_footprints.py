"""Each plant effect and each fault leaves a footprint: its most affected channel changes by
at least 3x that channel's noise and at most 10 % of its oscillation std (FC1 may exceed
it, as the thesis's machine limits caught it); and for FC3 and FC4 the loop reacts."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.synth.effects import EFFECTS
from lfwbatch.synth.faults import FAULTS
from lfwbatch.synth.footprint import footprint, span
from lfwbatch.synth.generate import simulate
from lfwbatch.synth.plant import AUX_DRIVE
from lfwbatch.synth.sensors import channel_noise, lsb
from tests.synth.conftest import with_effect, with_fault

SUBJECTS = [f"effect-{e}" for e in EFFECTS] + list(FAULTS)
MAY_EXCEED_SCALE = {"fc1"}


@pytest.fixture(scope="module")
def runs(machine, short_spec):
    """The short nominal weld and the same weld with each effect and each fault, simulated."""
    out = {"nominal": simulate(short_spec, machine)}
    for name in EFFECTS:
        out[f"effect-{name}"] = simulate(with_effect(short_spec, name), machine)
    for name in FAULTS:
        out[name] = simulate(with_fault(short_spec, name), machine)
    return out


def _footprint(runs, machine, subject):
    window = FAULTS[subject].window if subject in FAULTS else "oscillation"
    return footprint(runs["nominal"], runs[subject], machine, window)


def _declared(subject):
    if subject in FAULTS:
        return FAULTS[subject].footprint
    return EFFECTS[subject.removeprefix("effect-")].footprint


@pytest.mark.parametrize("subject", SUBJECTS)
def test_most_affected_channel_is_above_noise_and_small(runs, machine, subject):
    fp = _footprint(runs, machine, subject)
    channel = fp.most_affected()
    assert fp.above_noise(channel) >= 3.0, channel  # tolerance: 3x the sensor noise
    if subject not in MAY_EXCEED_SCALE:
        assert fp.of_scale(channel) <= 0.10, channel  # tolerance: 10 % of the oscillation std


@pytest.mark.parametrize("subject", SUBJECTS)
def test_declared_footprint_channel_is_above_noise_and_small(runs, machine, subject):
    fp = _footprint(runs, machine, subject)
    channel = _declared(subject)
    assert fp.above_noise(channel) >= 3.0  # tolerance: 3x the sensor noise
    if subject not in MAY_EXCEED_SCALE:
        assert fp.of_scale(channel) <= 0.10  # tolerance: 10 % of the oscillation std


def test_fc1_supply_fluctuates_by_10_to_20_bar(runs):
    sim = runs["fc1"]
    t0, t1 = span(sim, "oscillation")
    w = (sim.time_s >= t0 + 0.05) & (sim.time_s < t1 - 0.05)
    swing = np.ptp(sim.clean["supply_pressure_pa"][w])
    assert 10e5 <= swing <= 20e5  # tolerance: the 10-20 bar


def test_fc2_force_oscillates_by_kilonewtons_in_the_hold(runs):
    sim = runs["fc2"]
    t0, t1 = span(sim, "forging")
    late = sim.time_s >= t0 + 0.4 * (t1 - t0)
    amplitude = 0.5 * np.ptp(sim.clean["force_n"][late])
    assert 1e3 <= amplitude <= 10e3  # tolerance: "a few kN"
    assert (
        np.ptp(runs["nominal"].clean["force_n"][late]) < 0.02 * amplitude
    )  # nominal hold is quiet


def test_supply_drop_lowers_the_recorded_manifold_pressure(runs, machine):
    sim = runs["effect-supply-drop"]
    t0, t1 = span(sim, "oscillation")
    w = (sim.time_s >= t0) & (sim.time_s < t1)
    drop = runs["nominal"].clean["supply_pressure_pa"][w] - sim.clean["supply_pressure_pa"][w]
    assert np.sqrt(np.mean(drop**2)) >= 3 * channel_noise(machine)["supply_pressure_pa"]
    assert np.min(drop) >= 0.0  # tolerance: exact, a drop never raises the pressure


#: Valve hysteresis (a play) in the load loop with integral action makes the hold hunt.
HUNTING = {"effect-valve-hysteresis": 3e3}


@pytest.mark.parametrize("subject", [f"effect-{e}" for e in EFFECTS])
def test_effects_leave_the_forging_hold_quiet(runs, machine, subject):
    sim = runs[subject]
    t0, t1 = span(sim, "forging")
    late = sim.time_s >= t0 + 0.4 * (t1 - t0)
    amplitude = 0.5 * np.ptp(sim.clean["force_n"][late])
    # tolerance: 3x the force noise; a hunting effect its documented bound
    assert amplitude <= HUNTING.get(subject, 3 * channel_noise(machine)["force_n"])


def _change(runs, subject, channel):
    return runs[subject].clean[channel] - runs["nominal"].clean[channel]


def test_fc3_loop_fights_the_drive_disturbance(runs):
    sim = runs["fc3"]
    disturbance = np.interp(sim.time_s, np.arange(len(sim.inputs.aux)) / 8192.0,
                            sim.inputs.aux[:, AUX_DRIVE])  # fmt: skip
    on = np.abs(disturbance) > 0.2 * np.max(np.abs(disturbance))
    drive = _change(runs, "fc3", "servo_drive")[on]
    # the load loop answers the injected signal with the opposite drive
    assert np.corrcoef(drive, disturbance[on])[0, 1] < -0.8  # tolerance: strong anticorrelation
    assert np.std(drive) >= 0.5 * np.std(disturbance[on])  # tolerance: half the disturbance


def test_fc3_moves_the_axis_by_tens_of_micrometres(runs):
    t0, _ = span(runs["fc3"], "forging")
    w = runs["fc3"].time_s >= t0
    dx = _change(runs, "fc3", "stroke_m")[w]
    assert 10e-6 <= 0.5 * np.ptp(dx) <= 100e-6  # tolerance: "tens of um"


def test_fc4_spikes_propagate_through_the_loop(runs, machine):
    sim = runs["fc4"]
    spikes = sim.fault_truth[0]["parameters"]["spikes"]
    drive = _change(runs, "fc4", "servo_drive")
    stroke = _change(runs, "fc4", "stroke_m")
    step = lsb(machine, "servo_drive")
    for s in spikes:
        after = (sim.time_s >= s["time_s"]) & (sim.time_s < s["time_s"] + s["width_s"] + 0.01)
        assert np.max(np.abs(drive[after])) >= 100 * step  # tolerance: 100 quantisation steps
        # the rod (LVDT, not the faulty feedback) really moves: the spike is not painted on
        assert np.max(np.abs(stroke[after])) >= 3 * machine.sensors.noise_stroke
