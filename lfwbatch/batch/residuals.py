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


def resolution_floors(machine: Machine, lsb: float = 2.0) -> dict[str, float]:
    """Lowest level limit per signal [signal unit]: ``lsb`` quantisation steps of its
    channel (the sheet's [sensors]: full scale +-FS over 2^bits; the resonator load is a
    difference of two pressures times A1; the servo drive spans +-1)."""
    s = machine.sensors
    step = 2.0 / 2.0**s.quantisation_bits  # one step of a +-1 full scale
    pressure = s.full_scale_pressure * step
    scale = {
        "position_m": s.full_scale_position, "stroke_m": s.full_scale_stroke,
        "force_n": s.full_scale_force, "acceleration_m_s2": s.full_scale_acceleration,
        "resonator_x1_m": s.full_scale_resonator_position,
        "resonator_x2_m": s.full_scale_resonator_position,
        "valve_a_spool_m": s.full_scale_spool, "valve_b_spool_m": s.full_scale_spool,
        "servo_drive": 1.0,
    }  # fmt: skip
    floors = {name: lsb * fs * step for name, fs in scale.items()}
    for name in ("actuator_p1_pa", "actuator_p2_pa", "resonator_p1_pa", "resonator_p2_pa", SUPPLY):
        floors[name] = lsb * pressure
    floors["resonator_load_n"] = lsb * 2.0 * pressure * machine.resonator.piston_area
    return floors
