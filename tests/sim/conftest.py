"""Shared set-ups for the model tests: a short blisk-a recipe and its parameter vector."""

from __future__ import annotations

import numpy as np
import pytest

from lfwbatch.machine import load_machine
from lfwbatch.sim import params as P
from lfwbatch.sim.inputs import SetPoints


def short_recipe(machine, component: str = "blisk-a", hold_s: float = 0.6) -> SetPoints:
    """A weld cycle with the component's set points and a short contact, hold and forging."""
    c = machine.component(component)
    return SetPoints(
        c.frequency_hz, c.amplitude_m, 0.05, c.ramp_up_s, hold_s, c.ramp_down_s, 0.4,
        c.seating_force_n, c.friction_force_n, c.forge_force_n, machine.forge.response_time_constant,
    )  # fmt: skip


@pytest.fixture(scope="session")
def machine():
    return load_machine()


@pytest.fixture(scope="session")
def blisk_a(machine):
    c = machine.component("blisk-a")
    return P.pack(machine, c, c.amplitude_m, c.frequency_hz, c.forge_force_n)


@pytest.fixture(scope="session")
def record_time():
    def make(duration_s: float, rate_hz: float = 2048.0) -> np.ndarray:
        return np.arange(int(duration_s * rate_hz)) / rate_hz

    return make
