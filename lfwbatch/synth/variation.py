"""Realism of the synthetic archive: machine-to-machine spread and weld-to-weld variation.

A machine's spread (plant parameters, valve A/B flow gains, supply setting, sensor
calibration, valve temperatures) is drawn from a generator seeded by the SHA-256 of its
machine id, so it is the same for every archive and every ``--seed``. A weld's variation
(set-point trims, weld friction, phase durations with burn-off ending on upset, forge-force
ripple, valve temperatures) comes from the weld's own generator.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.signal import butter, sosfilt

from lfwbatch.machine import Component, Machine
from lfwbatch.sim import params as P
from lfwbatch.sim.inputs import SetPoints
from lfwbatch.synth.sensors import CALIBRATED, channel_noise

#: Plant parameter (lfwbatch.sim.params name) -> relative 1-sigma spread between machines.
PARAMETER_SPREAD: dict[str, float] = {
    "bulk_modulus_pa": 0.04, "kv_pilot": 0.03, "pilot_wn": 0.03, "pilot_zeta": 0.05,
    "kv3": 0.03, "leak4": 0.2, "act_leak": 0.2, "res_leak": 0.2, "act_v0_m3": 0.03,
    "fric_c_n": 0.15, "moving_mass_kg": 0.01, "res_p0_pa": 0.02, "res_v3_m3": 0.02,
    "res_n": 0.01, "m4_kg": 0.01,
}  # fmt: skip
VALVE_FLOW_GAIN_SPREAD = 0.02  # valves A and B, relative 1-sigma
SUPPLY_SETTING_SPREAD_PA = 1e5
CALIBRATION_GAIN_SPREAD = 2e-3  # relative 1-sigma of every calibrated channel
CALIBRATION_OFFSET_NOISE = 0.5  # offset 1-sigma in units of the channel's noise
POSITION_GAIN_SPREAD = 1e-3
POSITION_OFFSET_SPREAD_M = 2e-6
FORCE_GAIN_SPREAD = 2e-3
FORCE_OFFSET_SPREAD_N = 150.0
VALVE_TEMP_OFFSET_C = 0.8  # 1-sigma per valve around the sheet's body temperature
TRUNCATE = 2.5  # draws are clipped at this many sigma

#: Weld-to-weld relative 1-sigma of the set points, the weld friction and the durations.
SET_POINT_SPREAD = {"frequency_hz": 0.003, "amplitude_m": 0.01, "friction_force_n": 0.015,
                    "forge_force_n": 0.015}  # fmt: skip
FRICTION_SPREAD = {"mu_max": 0.03, "mu_v0": 0.05, "mu_floor": 0.03, "mu_falling": 0.05,
                   "fric_c_n": 0.05}  # fmt: skip
DURATION_SPREAD = {"contact_s": 0.05, "conditioning_s": 0.05, "forging_s": 0.02}
BURNOFF_RATE_SPREAD = 0.08
CONDITIONING_UPSET_FRACTION = 0.05  # of burnoff_m, reached at the end of conditioning
FORGE_UPSET_TAU_S = 0.25
RIPPLE_CUTOFF_HZ = 3.0  # forge-force ripple: low-pass filtered noise below this


def machine_seed(machine_id: str) -> int:
    """A stable 64-bit seed for ``machine_id`` (SHA-256, never Python's ``hash``)."""
    return int.from_bytes(hashlib.sha256(machine_id.encode("utf-8")).digest()[:8], "little")


def _normal(rng: np.random.Generator, sigma: float) -> float:
    return float(np.clip(rng.normal(), -TRUNCATE, TRUNCATE) * sigma)


@dataclass(frozen=True)
class MachineSpread:
    """One machine's departures from the sheet (see module docstring)."""

    machine_id: str
    parameter_factors: dict[str, float]
    ep_values: dict[str, float]
    supply_pa: float
    calibration: dict[str, tuple[float, float]]
    valve_temp_offsets_c: tuple[float, float]

    def apply(self, p: np.ndarray) -> np.ndarray:
        """The plant's parameter vector from the model's ``p`` [SI]."""
        out = p.copy()
        for name, factor in self.parameter_factors.items():
            for i in P.indices(name):  # a valve entry: both valves alike
                out[i] *= factor
        out[P.SUPPLY_PA] = self.supply_pa
        return out

    def to_dict(self) -> dict:
        return {
            "machine_id": self.machine_id,
            "parameter_factors": self.parameter_factors,
            "plant_parameters": self.ep_values,
            "supply_pressure_pa": self.supply_pa,
            "sensor_calibration": {
                k: {"gain": g, "offset": o} for k, (g, o) in self.calibration.items()
            },
            "valve_temperature_offsets_c": list(self.valve_temp_offsets_c),
        }


@lru_cache(maxsize=64)
def _spread(
    machine_id: str, supply_pa: float, noise: tuple[tuple[str, float], ...]
) -> MachineSpread:
    rng = np.random.default_rng(machine_seed(machine_id))
    factors = {k: 1.0 + _normal(rng, s) for k, s in PARAMETER_SPREAD.items()}
    ep_values = {
        "flow_gain_a": _normal(rng, VALVE_FLOW_GAIN_SPREAD),
        "flow_gain_b": _normal(rng, VALVE_FLOW_GAIN_SPREAD),
        "position_gain": _normal(rng, POSITION_GAIN_SPREAD),
        "position_offset_m": _normal(rng, POSITION_OFFSET_SPREAD_M),
        "force_gain": _normal(rng, FORCE_GAIN_SPREAD),
        "force_offset_n": _normal(rng, FORCE_OFFSET_SPREAD_N),
    }
    supply = supply_pa + _normal(rng, SUPPLY_SETTING_SPREAD_PA)
    sigma = dict(noise)
    calibration = {
        ch: (
            _normal(rng, CALIBRATION_GAIN_SPREAD),
            _normal(rng, CALIBRATION_OFFSET_NOISE * sigma[ch]),
        )
        for ch in CALIBRATED
    }
    calibration["upset_m"] = (calibration["upset_m"][0], 0.0)  # upset is zeroed each weld
    temps = (_normal(rng, VALVE_TEMP_OFFSET_C), _normal(rng, VALVE_TEMP_OFFSET_C))
    return MachineSpread(machine_id, factors, ep_values, supply, calibration, temps)


def machine_spread(machine: Machine, machine_id: str) -> MachineSpread:
    """The spread of machine ``machine_id`` around the sheet ``machine`` (cached)."""
    noise = tuple(sorted(channel_noise(machine).items()))
    return _spread(machine_id, machine.supply.supply_pressure, noise)


@dataclass(frozen=True)
class WeldPlan:
    """One weld's recipe as welded: set points, durations [s] and burn-off rate [m/s]."""

    set_points: SetPoints
    conditioning_s: float
    burnoff_s: float
    burnoff_rate_m_s: float
    friction_factors: dict[str, float]

    def phases(self) -> dict[str, tuple[float, float]]:
        """True (start, end) [s] of the six phases (contract 'Weld cycle')."""
        b = self.set_points.boundaries()
        burn = b["hold"] + self.conditioning_s
        return {
            "contact": (0.0, b["ramp_up"]),
            "ramp_up": (b["ramp_up"], b["hold"]),
            "conditioning": (b["hold"], burn),
            "burn_off": (burn, b["ramp_down"]),
            "ramp_down": (b["ramp_down"], b["forging"]),
            "forging": (b["forging"], self.set_points.duration_s),
        }


def plan_weld(
    machine: Machine, component: Component, rng: np.random.Generator, duration_scale: float = 1.0
) -> WeldPlan:
    """Draw one weld's set points, weld friction and durations; burn-off lasts until the
    upset reaches the recipe's ``burnoff_m`` at this weld's rate. ``duration_scale``
    shortens every phase but the ramps (for tests)."""
    sp = {k: getattr(component, k) * (1.0 + _normal(rng, s)) for k, s in SET_POINT_SPREAD.items()}
    friction = {k: 1.0 + _normal(rng, s) for k, s in FRICTION_SPREAD.items()}
    dur = {k: getattr(component, k) * (1.0 + _normal(rng, s)) * duration_scale
           for k, s in DURATION_SPREAD.items()}  # fmt: skip
    to_burn = (1.0 - CONDITIONING_UPSET_FRACTION) * component.burnoff_m
    nominal_rate = to_burn / component.burnoff_s
    rate = nominal_rate * (1.0 + _normal(rng, BURNOFF_RATE_SPREAD)) / duration_scale
    burnoff_s = to_burn / rate
    set_points = SetPoints(
        frequency_hz=sp["frequency_hz"],
        amplitude_m=sp["amplitude_m"],
        contact_s=dur["contact_s"],
        ramp_up_s=component.ramp_up_s,
        hold_s=dur["conditioning_s"] + burnoff_s,
        ramp_down_s=component.ramp_down_s,
        forging_s=dur["forging_s"],
        seating_force_n=component.seating_force_n,
        friction_force_n=sp["friction_force_n"],
        forge_force_n=sp["forge_force_n"],
        forge_time_constant_s=machine.forge.response_time_constant,
    )
    return WeldPlan(set_points, dur["conditioning_s"], burnoff_s, rate, friction)


def apply_friction(p: np.ndarray, factors: dict[str, float]) -> np.ndarray:
    """``p`` with this weld's weld-friction (and guide-friction) scalings."""
    out = p.copy()
    for name, factor in factors.items():
        out[P.IDX[name]] *= factor
    return out


def upset(t: np.ndarray, plan: WeldPlan, component: Component) -> np.ndarray:
    """The forge axis upset [m]: a little in conditioning, the weld's rate in burn-off up to
    ``burnoff_m``, a decaying rate in ramp down, then ``forge_upset_m`` in forging."""
    ph = plan.phases()
    c0, c1 = ph["conditioning"]
    r0, r1 = ph["ramp_down"]
    f0 = ph["forging"][0]
    cond = CONDITIONING_UPSET_FRACTION * component.burnoff_m
    u = cond * np.clip((t - c0) / (c1 - c0), 0.0, 1.0) ** 2
    u += plan.burnoff_rate_m_s * np.clip(t - c1, 0.0, plan.burnoff_s)
    tau = np.clip(t - r0, 0.0, r1 - r0)
    u += plan.burnoff_rate_m_s * (tau - tau**2 / (2.0 * (r1 - r0)))
    u += component.forge_upset_m * (1.0 - np.exp(-np.clip(t - f0, 0.0, None) / FORGE_UPSET_TAU_S))
    return u


def forge_ripple(
    fz: np.ndarray, rate_hz: float, ripple: float, rng: np.random.Generator
) -> np.ndarray:
    """``fz`` [N] with a slow random fluctuation of relative rms ``ripple`` (below 3 Hz)."""
    sos = butter(2, RIPPLE_CUTOFF_HZ, fs=rate_hz, output="sos")
    noise = sosfilt(sos, rng.normal(size=len(fz) + int(rate_hz)))[int(rate_hz) :]
    noise /= max(float(np.std(noise)), 1e-12)
    return fz * (1.0 + ripple * noise)


def valve_temperatures(
    t: np.ndarray, machine: Machine, spread: MachineSpread, start_c: float, plan: WeldPlan
) -> tuple[np.ndarray, np.ndarray]:
    """Valve A and B body temperatures [degC]: the weld's start temperature plus the
    machine's offsets, rising by the sheet's rise over the oscillation."""
    ph = plan.phases()
    s0, s1 = ph["ramp_up"][0], ph["forging"][0]
    rise = machine.thermal.valve_temperature_rise * np.clip((t - s0) / (s1 - s0), 0.0, 1.0)
    a = start_c + spread.valve_temp_offsets_c[0] + rise
    b = start_c + spread.valve_temp_offsets_c[1] + rise
    return a, b
