"""The recording chain: sensor calibration, noise and quantisation per channel ([sensors]).

Each recorded channel gets the machine's calibration (gain and offset, fixed per machine;
the position feedback and the load cell are calibrated inside the plant instead, because
the controller reads them), white Gaussian noise of the sheet's rms and 16-bit quantisation
over the channel's full scale (saturating there). ``force_n`` is made as the machine makes
it, from the load-cell reading minus ``mass_compensation`` x the recorded acceleration, and
``resonator_load_n`` from the two recorded resonator pressures; so their noise follows.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from lfwbatch.machine import Machine

#: Recorded channel -> (sheet noise key or None, sheet full-scale key or None).
SENSORS: dict[str, tuple[str | None, str | None]] = {
    "command_position_m": (None, "full_scale_position"),
    "position_m": ("noise_position", "full_scale_position"),
    "stroke_m": ("noise_stroke", "full_scale_stroke"),
    "acceleration_m_s2": ("noise_acceleration", "full_scale_acceleration"),
    "actuator_p1_pa": ("noise_actuator_pressure", "full_scale_pressure"),
    "actuator_p2_pa": ("noise_actuator_pressure", "full_scale_pressure"),
    "resonator_p1_pa": ("noise_resonator_pressure", "full_scale_pressure"),
    "resonator_p2_pa": ("noise_resonator_pressure", "full_scale_pressure"),
    "resonator_x1_m": ("noise_resonator_position", "full_scale_resonator_position"),
    "resonator_x2_m": ("noise_resonator_position", "full_scale_resonator_position"),
    "valve_a_spool_m": ("noise_spool", "full_scale_spool"),
    "valve_b_spool_m": ("noise_spool", "full_scale_spool"),
    "forge_force_n": ("noise_forge_force", "full_scale_force"),
    "upset_m": ("noise_upset", "full_scale_upset"),
    "supply_pressure_pa": ("noise_supply_pressure", "full_scale_pressure"),
    "valve_a_temp_c": ("noise_temperature", None),
    "valve_b_temp_c": ("noise_temperature", None),
    "servo_drive": (None, None),  # digital: quantised over the drive limit
    "control_mode": (None, None),  # exact 0/1
}
#: Channels that get a per-machine calibration gain and offset here.
CALIBRATED: tuple[str, ...] = (
    "stroke_m", "actuator_p1_pa", "actuator_p2_pa", "resonator_p1_pa", "resonator_p2_pa",
    "resonator_x1_m", "resonator_x2_m", "valve_a_spool_m", "valve_b_spool_m",
    "forge_force_n", "upset_m", "supply_pressure_pa",
)  # fmt: skip


def full_scale(machine: Machine, channel: str) -> float | None:
    """The +- full scale of ``channel`` [its unit], or None when it is not quantised."""
    if channel == "servo_drive":
        return machine.controller.drive_limit
    key = SENSORS[channel][1]
    return None if key is None else float(getattr(machine.sensors, key))


def lsb(machine: Machine, channel: str) -> float:
    """One quantisation step of ``channel`` [its unit] (0 when it is not quantised)."""
    fs = full_scale(machine, channel)
    return 0.0 if fs is None else 2.0 * fs / 2.0**machine.sensors.quantisation_bits


def quantise(x: np.ndarray, full_scale_value: float, bits: float) -> np.ndarray:
    """``x`` rounded to ``bits`` bits over +-``full_scale_value``, saturating there."""
    step = 2.0 * full_scale_value / 2.0**bits
    return np.clip(np.round(x / step) * step, -full_scale_value, full_scale_value) + 0.0  # no -0


def channel_noise(machine: Machine) -> dict[str, float]:
    """The rms noise of every recorded channel and of the derived footprint quantities
    ``stroke_minus_position`` and ``force_balance`` [their units]: the sheet's noise, or
    the quantisation noise (step / sqrt 12) where that is larger or the sheet gives none."""
    s = machine.sensors
    out: dict[str, float] = {}
    for name, (noise_key, _) in SENSORS.items():
        sigma = 0.0 if noise_key is None else float(getattr(s, noise_key))
        out[name] = max(sigma, lsb(machine, name) / np.sqrt(12.0))
    out["force_n"] = float(np.hypot(s.noise_load_cell, s.mass_compensation * s.noise_acceleration))
    a1 = machine.resonator.piston_area
    out["resonator_load_n"] = float(a1 * np.sqrt(2.0) * s.noise_resonator_pressure)
    out["stroke_minus_position"] = float(np.hypot(s.noise_position, s.noise_stroke))
    a = machine.actuator.piston_area
    mass = machine.actuator.piston_mass + machine.resonator.piston_mass
    mass += machine.mechanics.inner_cage_tooling_mass
    out["force_balance"] = float(
        np.sqrt(
            (a * np.sqrt(2.0) * s.noise_actuator_pressure) ** 2
            + s.noise_load_cell**2
            + ((mass - s.mass_compensation) * s.noise_acceleration) ** 2
        )
    )
    return out


def record(
    clean: Mapping[str, np.ndarray],
    machine: Machine,
    calibration: Mapping[str, tuple[float, float]],
    rng: np.random.Generator,
) -> dict[str, np.ndarray]:
    """The recorded channels from the plant's ``clean`` ones: calibration (channel ->
    (gain error, offset)), noise and quantisation; ``force_n`` and ``resonator_load_n``
    derived as the machine derives them."""
    s = machine.sensors
    bits = s.quantisation_bits
    out: dict[str, np.ndarray] = {}
    for name, (noise_key, _) in SENSORS.items():
        if name not in clean:
            continue
        x = np.asarray(clean[name], dtype=np.float64)
        if name == "control_mode":
            out[name] = x.copy()
            continue
        gain, offset = calibration.get(name, (0.0, 0.0))
        x = x * (1.0 + gain) + offset
        if noise_key is not None:
            x = x + rng.normal(0.0, float(getattr(s, noise_key)), x.shape)
        fs = full_scale(machine, name)
        out[name] = x if fs is None else quantise(x, fs, bits)
    cell = clean["force_n"] + s.mass_compensation * clean["acceleration_m_s2"]
    cell = quantise(cell + rng.normal(0.0, s.noise_load_cell, cell.shape), s.full_scale_force, bits)
    out["force_n"] = cell - s.mass_compensation * out["acceleration_m_s2"]
    a1 = machine.resonator.piston_area
    out["resonator_load_n"] = a1 * (out["resonator_p1_pa"] - out["resonator_p2_pa"])
    return out
