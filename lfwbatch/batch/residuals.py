"""Residuals r = recording - model per signal (thesis 6.2 eq 5), on the weld's time base."""

from __future__ import annotations

import numpy as np

from lfwbatch.channels import MODEL_OUTPUTS
from lfwbatch.dsp.masks import widen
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
    unjudged = near_filled(weld)
    if unjudged is not None:
        out = {s: np.where(unjudged, np.nan, r) for s, r in out.items()}
    return out


#: How long [s] before and after a sample ``--repair`` filled in an input the model's run
#: is not judged: the model answers the filled stretch, not what the machine was given (a
#: command filled 0.7 % off over 4 ms tripped the servo drive's limits), and its position
#: and pressure loops settle within a few cycles of 50 Hz; before, a margin (the model is
#: causal). This is the level detector's window; the spike detector's signal is 0 a further
#: :func:`lfwbatch.limits.spike.reach_samples` (23 ms at 100 Hz) either side, the reach of
#: its forward-backward high-pass (at 20 ms / 60 ms alone, 1.5 ms of command lost and filled
#: in a healthy weld tripped it just outside: a false FC4).
FILLED_BEFORE_S, FILLED_AFTER_S = 0.02, 0.06


def near_filled(weld: Weld) -> np.ndarray | None:
    """The samples within :data:`FILLED_BEFORE_S` / :data:`FILLED_AFTER_S` of one that
    ``--repair`` filled (``Weld.filled``), or None when none was; their residuals are NaN,
    which the spike detector widens by its filter's reach."""
    if weld.filled is None or not weld.filled.any():
        return None
    fs = weld.sample_rate_hz
    before, after = int(np.ceil(FILLED_BEFORE_S * fs)), int(np.ceil(FILLED_AFTER_S * fs))
    return widen(np.asarray(weld.filled, dtype=bool), before, after)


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
