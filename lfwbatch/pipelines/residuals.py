"""Residuals r = recording - model per signal (thesis 6.2 eq 5), on the weld's time base."""

from __future__ import annotations

import numpy as np

from lfwbatch.channels import MODEL_OUTPUTS
from lfwbatch.io.weld import Weld
from lfwbatch.machine import Machine

SUPPLY = "supply_pressure_pa"


def residuals(weld: Weld, model: dict[str, np.ndarray], machine: Machine) -> dict[str, np.ndarray]:
    """Recording minus model for every model output the weld records; the supply pressure,
    where recorded, against the sheet's supply pressure (the model's assumption, 4.2.3), so a
    supply fault shows in its residual."""
    out = {s: weld[s] - model[s] for s in MODEL_OUTPUTS if weld.has(s) and s in model}
    if weld.has(SUPPLY):
        out[SUPPLY] = weld[SUPPLY] - machine.supply.supply_pressure
    return out


def model_view(model: dict[str, np.ndarray], machine: Machine, n: int) -> dict[str, np.ndarray]:
    """The model's side of every residual (the sheet's constant for the supply pressure)."""
    view = {s: model[s] for s in MODEL_OUTPUTS if s in model}
    view[SUPPLY] = np.full(n, machine.supply.supply_pressure)
    return view
