"""Physics checks: the model reproduces the thesis's data (Table 4, 4.2.5.2, eq 32)."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.sim import params as P
from lfwbatch.sim.checks import (
    force_balance_residual,
    rated_flow,
    resonator_frequency,
    three_stage_response,
)
from lfwbatch.sim.model import THESIS_MODEL
from lfwbatch.sim.run import run_inputs, setpoint_inputs

from .conftest import short_recipe


def test_three_stage_valve_lags_90_degrees_near_150_hz_at_minus_8_db(blisk_a):
    gain_db, phase_deg = three_stage_response(blisk_a, 150.0)
    assert phase_deg == pytest.approx(-90.0, abs=5.0)  # Table 4: 90 deg lag at 150 Hz
    assert gain_db == pytest.approx(-8.0, abs=1.0)  # Table 4: -8 dB there


def test_three_stage_valve_passes_low_frequencies(blisk_a):
    gain_db, phase_deg = three_stage_response(blisk_a, 10.0)
    assert abs(gain_db) < 0.5 and -20.0 < phase_deg < 0.0


@pytest.mark.parametrize(
    ("stage", "kv", "rated"),
    [("pilot", P.KV_PILOT, 6.309e-5), ("third", P.KV3, 2.5e-3), ("fourth", P.KV4, 2.5e-2)],
)
def test_rated_flow_at_35_bar_per_land(blisk_a, stage, kv, rated):
    # regularised sqrt: within 0.1 % of the rating at 35 bar (dp_reg = 1 bar)
    assert rated_flow(blisk_a[P.VALVE_A_PARAMS + kv], blisk_a, 35e5) == pytest.approx(
        rated, rel=1e-3
    )


def test_every_component_resonator_is_tuned_near_its_weld_frequency(machine):
    for comp in machine.components.values():
        p = P.pack(machine, comp, comp.amplitude_m, comp.frequency_hz, comp.forge_force_n)
        f = resonator_frequency(p)
        assert f == pytest.approx(comp.frequency_hz, rel=0.10), comp.name


def test_actuator_force_balance_closes_on_model_outputs(machine, blisk_a, record_time):
    t = record_time(1.6)
    inputs = setpoint_inputs(short_recipe(machine), machine, t)
    res = run_inputs(THESIS_MODEL, blisk_a, np.zeros(0), inputs, t)
    assert res.ok
    inside = np.abs(res.channels["position_m"]) < machine.actuator.working_stroke / 2
    residual = force_balance_residual(res.channels, blisk_a)[inside]
    scale = np.std(res.channels["force_n"])
    assert np.max(np.abs(residual)) < 1e-9 * scale + 1e-6


def test_position_follows_command_after_apc_converges(machine, blisk_a, record_time):
    t = record_time(1.6)
    inputs = setpoint_inputs(short_recipe(machine, hold_s=1.0), machine, t)
    res = run_inputs(THESIS_MODEL, blisk_a, np.zeros(0), inputs, t)
    hold = (t > 0.9) & (t < 1.3)
    err = res.channels["position_m"][hold] - res.channels["command_position_m"][hold]
    amp = machine.component("blisk-a").amplitude_m
    assert np.sqrt(np.mean(err**2)) < 0.05 * amp / np.sqrt(2)
