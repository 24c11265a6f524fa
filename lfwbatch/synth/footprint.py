"""Footprints: how much an effect or a fault changes the recorded channels.

A footprint compares two simulations of the same weld spec (same variation, same noise
stream), one with the effect or fault and one without, on the clean plant outputs: the rms
of the change of each channel over the effect's window, beside the channel's sensor noise
(:func:`lfwbatch.synth.sensors.channel_noise`) and its standard deviation over the
oscillation phase of the weld without the effect. Two derived quantities show effects no
single channel shows well: ``stroke_minus_position`` (rod against cage) and
``force_balance`` = A (P1 - P2) - force_n - M a (eq 32 with the rigid moving mass M).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from lfwbatch.channels import MODEL_OUTPUTS
from lfwbatch.machine import Machine
from lfwbatch.synth.generate import Simulated
from lfwbatch.synth.sensors import channel_noise

DERIVED: tuple[str, ...] = ("stroke_minus_position", "force_balance")
#: Channels a footprint looks at: the model's outputs (the residual signals) and the
#: derived quantities.
CHANNELS: tuple[str, ...] = (*MODEL_OUTPUTS, *DERIVED)
#: Where the oscillation standard deviation of a derived quantity is taken from.
SCALE_OF = {"stroke_minus_position": "position_m", "force_balance": "force_n"}


def moving_mass_kg(machine: Machine) -> float:
    """The rigid moving mass of the sheet [kg] (actuator + resonator pistons, cage)."""
    return (
        machine.actuator.piston_mass
        + machine.resonator.piston_mass
        + machine.mechanics.inner_cage_tooling_mass
    )


def with_derived(channels: Mapping[str, np.ndarray], machine: Machine) -> dict[str, np.ndarray]:
    """``channels`` plus :data:`DERIVED` [m, N]."""
    out = dict(channels)
    out["stroke_minus_position"] = channels["stroke_m"] - channels["position_m"]
    dp = channels["actuator_p1_pa"] - channels["actuator_p2_pa"]
    out["force_balance"] = (
        machine.actuator.piston_area * dp
        - channels["force_n"]
        - moving_mass_kg(machine) * channels["acceleration_m_s2"]
    )
    return out


def span(sim: Simulated, window: str) -> tuple[float, float]:
    """(start, end) [s] of ``window``: ``oscillation`` (ramp up to forging) or ``forging``."""
    ph = sim.plan.phases()
    if window == "forging":
        return ph["forging"]
    return ph["ramp_up"][0], ph["forging"][0]


@dataclass(frozen=True)
class Footprint:
    """Per channel: rms change over the window, sensor noise, oscillation std [units]."""

    window: str
    change: dict[str, float]
    noise: dict[str, float]
    scale: dict[str, float]

    def above_noise(self, channel: str) -> float:
        """Change / noise of ``channel``."""
        return self.change[channel] / self.noise[channel]

    def of_scale(self, channel: str) -> float:
        """Change / oscillation std of ``channel`` (inf where that std is 0)."""
        s = self.scale[channel]
        return self.change[channel] / s if s > 0 else float("inf")

    def most_affected(self, exclude: tuple[str, ...] = ("servo_drive",)) -> str:
        """The channel whose change is largest against its noise (``servo_drive`` has no
        analog noise, only quantisation, so it is left out by default)."""
        names = [c for c in self.change if c not in exclude]
        return max(names, key=self.above_noise)


def footprint(base: Simulated, other: Simulated, machine: Machine, window: str) -> Footprint:
    """The footprint of what ``other`` adds to ``base`` (same spec otherwise) over ``window``."""
    if not np.array_equal(base.time_s, other.time_s):
        raise ValueError("footprints compare two simulations of the same weld spec")
    a = with_derived(base.clean, machine)
    b = with_derived(other.clean, machine)
    t = base.time_s
    t0, t1 = span(base, window)
    w = (t >= t0) & (t < t1)
    o0, o1 = span(base, "oscillation")
    osc = (t >= o0) & (t < o1)
    noise = channel_noise(machine)
    change, scale = {}, {}
    for ch in CHANNELS:
        change[ch] = float(np.sqrt(np.mean((b[ch][w] - a[ch][w]) ** 2)))
        scale[ch] = float(np.std(a[SCALE_OF.get(ch, ch)][osc]))
    return Footprint(window, change, {c: noise[c] for c in CHANNELS}, scale)
