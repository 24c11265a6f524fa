"""The recording contract's channel names, units and roles (docs/recording.md, v1)."""

from __future__ import annotations

CONTRACT_VERSION = 1

TIME = "time_s"

#: Required channels in contract order, with their SI unit.
REQUIRED_CHANNELS: dict[str, str] = {
    "command_position_m": "m",
    "position_m": "m",
    "force_n": "N",
    "acceleration_m_s2": "m/s^2",
    "actuator_p1_pa": "Pa",
    "actuator_p2_pa": "Pa",
    "resonator_load_n": "N",
    "resonator_p1_pa": "Pa",
    "resonator_p2_pa": "Pa",
    "resonator_x1_m": "m",
    "resonator_x2_m": "m",
    "stroke_m": "m",
    "valve_a_spool_m": "m",
    "valve_b_spool_m": "m",
    "servo_drive": "1",
    "forge_force_n": "N",
}

#: Optional channels with their SI unit.
OPTIONAL_CHANNELS: dict[str, str] = {
    "upset_m": "m",
    "supply_pressure_pa": "Pa",
    "control_mode": "1",
    "valve_a_temp_c": "degC",
    "valve_b_temp_c": "degC",
}

ALL_CHANNELS: dict[str, str] = {**REQUIRED_CHANNELS, **OPTIONAL_CHANNELS}

#: Channels the model takes as inputs in a trace-driven run.
MODEL_INPUTS: tuple[str, ...] = ("command_position_m", "forge_force_n", "control_mode")

#: Channels the model produces and that are compared with the recording (residual signals).
MODEL_OUTPUTS: tuple[str, ...] = (
    "position_m",
    "force_n",
    "acceleration_m_s2",
    "actuator_p1_pa",
    "actuator_p2_pa",
    "resonator_load_n",
    "resonator_p1_pa",
    "resonator_p2_pa",
    "resonator_x1_m",
    "resonator_x2_m",
    "stroke_m",
    "valve_a_spool_m",
    "valve_b_spool_m",
    "servo_drive",
)

PRESSURE_CHANNELS: tuple[str, ...] = tuple(c for c in ALL_CHANNELS if c.endswith("_pa"))

#: Transducers no controller reads (the loops read the position feedback, the load cell and
#: the spool LVDTs): a gain or zero error of one of them changes its recording, never the
#: weld. ``resonator_load_n`` is made of two of them.
UNREAD_TRANSDUCERS: tuple[str, ...] = (
    "stroke_m", "acceleration_m_s2", "actuator_p1_pa", "actuator_p2_pa", "resonator_load_n",
    "resonator_p1_pa", "resonator_p2_pa", "resonator_x1_m", "resonator_x2_m",
)  # fmt: skip

#: Required metadata keys and their Python types.
REQUIRED_METADATA: dict[str, type | tuple[type, ...]] = {
    "schema_version": int,
    "weld_id": str,
    "component": str,
    "machine_id": str,
    "started_at": str,
    "frequency_hz": (int, float),
    "amplitude_m": (int, float),
}

OPTIONAL_METADATA: dict[str, type | tuple[type, ...]] = {
    "blisk_serial": str,
    "blade_index": int,
    "friction_force_n": (int, float),
    "forge_force_n": (int, float),
    "ramp_up_s": (int, float),
    "ramp_down_s": (int, float),
    "weld_kind": str,
    "sample_rate_hz": (int, float),
    "generator": str,
}

#: Metadata ``generator`` of every weld ``lfwbatch synth`` writes: the weld comes from the
#: synthetic plant (built from the model's own subsystems), not from a machine. Reports
#: say so, because its figures are then not comparable with the thesis's real-LF60 ones.
SYNTH_GENERATOR = "lfwbatch synth"

WELD_KINDS: tuple[str, ...] = ("production", "cap", "plate")

#: Phase ids used in every result, report and JSON (contract "Weld cycle").
PHASES: tuple[str, ...] = ("contact", "ramp_up", "conditioning", "burn_off", "ramp_down", "forging")
#: Aggregate phase: ramp_up through ramp_down inclusive.
OSCILLATION = "oscillation"
OSCILLATION_PHASES: tuple[str, ...] = ("ramp_up", "conditioning", "burn_off", "ramp_down")
