"""The synthetic plant: its parameter layout, and with every effect off it is the model."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lfwbatch.sim import params as P
from lfwbatch.sim.inputs import SetPoints
from lfwbatch.sim.model import OUTPUTS, THESIS_MODEL
from lfwbatch.sim.run import run_inputs, setpoint_inputs
from lfwbatch.synth import effects as E
from lfwbatch.synth.plant import N_AUX, PLANT


def test_effect_indices_follow_the_names():
    assert [getattr(E, name.upper()) for name in E.EP_NAMES] == list(range(E.N_EP))


def test_every_effect_names_known_parameters():
    for effect in E.EFFECTS.values():
        assert set(effect.values()) <= set(E.EP_NAMES), effect.name


@pytest.fixture(scope="module")
def model_and_plant(machine):
    c = machine.component("blisk-a")
    sp = SetPoints(c.frequency_hz, c.amplitude_m, 0.1, c.ramp_up_s, 0.5, c.ramp_down_s, 0.4,
                   c.seating_force_n, c.friction_force_n, c.forge_force_n,
                   machine.forge.response_time_constant)  # fmt: skip
    t = np.arange(int(sp.duration_s * 2048)) / 2048
    p = P.pack(machine, c, c.amplitude_m, c.frequency_hz, c.forge_force_n)
    inputs = setpoint_inputs(sp, machine, t)
    model = run_inputs(THESIS_MODEL, p, np.zeros(0), inputs, t)
    inputs = dataclasses.replace(inputs, aux=np.zeros((len(inputs.command_m), N_AUX)))
    plant = run_inputs(PLANT, p, E.base_vector(machine), inputs, t)
    return model, plant


@pytest.mark.parametrize("channel", OUTPUTS)
def test_plant_with_effects_off_is_the_model(model_and_plant, channel):
    model, plant = model_and_plant
    assert model.ok and plant.ok
    a, b = model.channels[channel], plant.channels[channel]
    scale = max(float(np.max(np.abs(a))), 1e-30)
    assert np.max(np.abs(a - b)) <= 1e-12 * scale  # tolerance: 1e-12 of the channel's peak
