"""Short runs of a model with a term beside the synthetic plant with one effect on.

The plant (:mod:`lfwbatch.synth.plant`) implements its effects on its own; with one effect
at a value and the model's matching term at the same value, the two must give the same
outputs. Both run the same short blisk-a recipe; the plant gets the packaged sheet's
vector (so a term that reads a sheet entry reaches only the model) and the effect in ``ep``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from lfwbatch.machine import load_machine
from lfwbatch.sim import params as P
from lfwbatch.sim.model import OUTPUTS, THESIS_MODEL
from lfwbatch.sim.run import SimResult, run_inputs, setpoint_inputs
from lfwbatch.sim.value import Model
from lfwbatch.synth import effects as E
from lfwbatch.synth.plant import N_AUX, PLANT

from .conftest import short_recipe

#: Agreement asked of model+term against the plant, as a share of each channel's peak
#: (the two differ only by the order of floating-point operations).
TIGHT = 1e-9


@dataclasses.dataclass(frozen=True)
class Pair:
    model: SimResult
    plant: SimResult
    thesis: SimResult

    def worst(self, a: SimResult, b: SimResult) -> tuple[str, float]:
        """The channel where ``a`` and ``b`` differ most, and by what share of its peak."""
        share = {}
        for name in OUTPUTS:
            x, y = a.channels[name], b.channels[name]
            share[name] = float(np.max(np.abs(x - y)) / max(np.max(np.abs(y)), 1e-30))
        name = max(share, key=share.get)
        return name, share[name]


def run_pair(
    model: Model, plant_values: Mapping[str, float], hold_s: float = 0.2, component="blisk-a"
) -> Pair:
    """``model`` (with its terms), the plant with ``plant_values`` (ep entries) and the
    thesis model on one short recipe."""
    machine = load_machine()
    c = machine.component(component)
    sp = short_recipe(machine, component, hold_s)
    t = np.arange(int(sp.duration_s * 2048)) / 2048
    inputs = setpoint_inputs(sp, machine, t)
    pm = model.vector(c, c.amplitude_m, c.frequency_hz, c.forge_force_n)
    p = P.pack(machine, c, c.amplitude_m, c.frequency_hz, c.forge_force_n)
    with_model = run_inputs(model.composition, pm, np.zeros(0), inputs, t)
    ep = E.with_values(E.base_vector(machine), plant_values)
    plant_inputs = dataclasses.replace(inputs, aux=np.zeros((len(inputs.command_m), N_AUX)))
    plant = run_inputs(PLANT, p, ep, plant_inputs, t)
    thesis = run_inputs(THESIS_MODEL, p, np.zeros(0), inputs, t)
    assert with_model.ok and plant.ok and thesis.ok
    return Pair(with_model, plant, thesis)


def assert_term_is_the_effect(pair: Pair, effect_at_least: float = 1e-3) -> None:
    """Model+term equals the plant to :data:`TIGHT` on every channel, while the thesis
    model misses the plant by at least ``effect_at_least`` of a channel's peak (the effect
    is there to be matched)."""
    name, miss = pair.worst(pair.thesis, pair.plant)
    assert miss >= effect_at_least, f"the effect is too small to test: {name} {miss:.2e}"
    name, err = pair.worst(pair.model, pair.plant)
    assert err <= TIGHT, f"model+term misses the plant on {name} by {err:.2e} of its peak"


def assert_zero_is_the_thesis(pair: Pair) -> None:
    """The model with its term at zero gives the thesis model's outputs exactly."""
    for name in OUTPUTS:
        assert np.array_equal(pair.model.channels[name], pair.thesis.channels[name]), name
