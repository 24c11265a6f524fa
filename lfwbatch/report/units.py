"""How signals are named and scaled on plots: SI inside, engineering units on the axes."""

from __future__ import annotations

from lfwbatch.channels import ALL_CHANNELS
from lfwbatch.metrics.thesis import THESIS_TABLE6

#: SI unit of the contract → (factor to the displayed unit, displayed unit).
_DISPLAY: dict[str, tuple[float, str]] = {
    "m": (1e3, "mm"),
    "Pa": (1e-5, "bar"),
    "N": (1e-3, "kN"),
    "m/s^2": (1.0, "m/s²"),
    "1": (1.0, "–"),
    "degC": (1.0, "°C"),
}

#: Plot names of the channels the thesis has no validation figure for.
_LABELS: dict[str, str] = {
    "command_position_m": "In-plane position command",
    "stroke_m": "In-plane actuator stroke",
    "valve_b_spool_m": "Valve B 4th stage spool",
    "supply_pressure_pa": "Supply pressure",
    "forge_force_n": "Forge force",
    "upset_m": "Upset (burn-off)",
}


def display_scale(channel: str) -> tuple[float, str]:
    """(factor, unit) that turn the channel's SI values into the unit shown on plots."""
    si = ALL_CHANNELS.get(channel)
    return _DISPLAY.get(si, (1.0, si or ""))


def signal_label(channel: str) -> str:
    """A readable name: the thesis's signal name where it has one (Table 6), else ours."""
    if channel in THESIS_TABLE6:
        return THESIS_TABLE6[channel].thesis_name
    return _LABELS.get(channel, channel)


def axis_label(channel: str) -> str:
    """``"In-plane C1 pressure [bar]"``."""
    return f"{signal_label(channel)} [{display_scale(channel)[1]}]"
