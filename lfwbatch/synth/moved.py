"""The ``moved-plant`` case: a plant whose assumed sheet values are off by 10-30 %.

A real LF60 differs from its sheet by tens of percent in the values the sheet marks as
assumed (cage mass, nitrogen pre-charge, leakage, valve flow gains, pilot dynamics, bulk
modulus, guide and weld friction). This case builds such a plant for calibration studies:
each key of :data:`MOVED_KEYS` (and every component's resonator pre-charge) is multiplied
by ``1 ± U(0.10, 0.30)`` (random sign), drawn from the archive's seed, so every weld of the
archive comes from the same plant. The plant runs on exactly these values: no further
machine spread of plant parameters or valve A/B flow gains is applied (sensor calibration,
the supply setting and the weld-to-weld variation stay), so ``truth/case.json`` holds the
exact true values under ``moved_parameters``. The weld-to-weld variation still scales the
guide friction and the weld friction of each weld by a few percent about the true value
(:data:`lfwbatch.synth.variation.FRICTION_SPREAD`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lfwbatch.machine import Machine
from lfwbatch.synth.variation import MachineSpread

CASE = "moved-plant"
#: Sheet entries (``section.key``) moved, besides every ``components.NAME.resonator_precharge_pa``.
MOVED_KEYS: tuple[str, ...] = (
    "mechanics.inner_cage_tooling_mass",
    "mechanics.friction_constant",
    "fluid.bulk_modulus",
    "fourth_stage.flow_constant",
    "pilot.natural_frequency",
    "actuator.cross_piston_leakage",
    "weld.mu_max",
)
PRECHARGE = "resonator_precharge_pa"
#: Relative move of each value: magnitude uniform in this range, random sign.
MOVE_RANGE = (0.10, 0.30)
#: Entropy word that separates the plant's stream from the case's other streams.
_STREAM = 0x6D6F766564


def moved_keys(machine: Machine) -> list[str]:
    """Every key this case moves on ``machine`` (components' pre-charges included)."""
    return [*MOVED_KEYS, *(f"components.{c}.{PRECHARGE}" for c in sorted(machine.components))]


def sheet_value(machine: Machine, key: str) -> float:
    """The SI value of ``section.key`` or ``components.NAME.key`` in ``machine``."""
    section, _, rest = key.partition(".")
    if section == "components":
        name, _, field = rest.rpartition(".")
        return float(getattr(machine.component(name), field))
    return float(getattr(getattr(machine, section), rest))


def moved_values(machine: Machine, seed: int) -> dict[str, float]:
    """True SI values of the moved plant for archive ``seed`` (see module docstring)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, _STREAM]))
    out = {}
    for key in moved_keys(machine):
        size = rng.uniform(*MOVE_RANGE)
        sign = 1.0 if rng.uniform() < 0.5 else -1.0
        out[key] = sheet_value(machine, key) * (1.0 + sign * size)
    return out


def plant_spread(spread: MachineSpread) -> MachineSpread:
    """The machine spread of a moved plant: parameters and valve flow gains exact."""
    ep = {**spread.ep_values, "flow_gain_a": 0.0, "flow_gain_b": 0.0}
    return dataclasses.replace(spread, parameter_factors={}, ep_values=ep)


def truth_table(machine: Machine, moved: dict[str, float]) -> dict[str, dict[str, float]]:
    """``{key: {"sheet", "true", "factor"}}`` for ``truth/case.json`` (SI values)."""
    return {
        k: {"sheet": sheet_value(machine, k), "true": v, "factor": v / sheet_value(machine, k)}
        for k, v in moved.items()
    }
