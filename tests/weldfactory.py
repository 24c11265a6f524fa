"""Synthetic, contract-conformant weld recordings for tests (plausible signals, not simulated).

``make_weld`` builds one LF60 weld cycle in memory: contact with a zero command, a linear
ramp of a sinusoidal command up to its amplitude, conditioning, burn-off in which ``upset_m``
grows linearly at its steady rate, a linear ramp down, then forging in load control
(``control_mode`` = 1). All required channels carry plausible SI values with small seeded
noise, so the same arguments always give the same weld.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from lfwbatch.io.recording import write_weld
from lfwbatch.io.weld import Weld

PISTON_AREA_M2 = 4.196e-2  # actuator, sheet [actuator]
RESONATOR_AREA_M2 = 57e-3  # sheet [resonator] A1
NITROGEN_AREA_M2 = 0.024885  # sheet [resonator] A2
MOVING_MASS_KG = 631.0  # sheet [sensors] mass_compensation
SUPPLY_PA = 200e5


@dataclass(frozen=True)
class Cycle:
    """Durations of the six phases [s] (defaults: the sheet's blisk-a recipe)."""

    contact_s: float = 0.5
    ramp_up_s: float = 0.3
    conditioning_s: float = 1.5
    burn_off_s: float = 1.5
    ramp_down_s: float = 0.2
    forging_s: float = 2.0

    def edges(self) -> tuple[float, ...]:
        """The 7 phase boundaries [s]: 0, ramp-up start, ..., forging start, end."""
        d = [getattr(self, f.name) for f in fields(self)]
        return tuple(float(x) for x in np.concatenate(([0.0], np.cumsum(d))))

    def scaled(self, factors: tuple[float, ...]) -> Cycle:
        """Each duration times its factor (six factors, in phase order)."""
        return Cycle(
            *(getattr(self, f.name) * k for f, k in zip(fields(self), factors, strict=True))
        )


def make_weld(
    *,
    weld_id: str = "lf60-01-20240506-0001",
    cycle: Cycle | None = None,
    frequency_hz: float = 50.0,
    amplitude_m: float = 1.5e-3,
    sample_rate_hz: float = 2048.0,
    burn_off_m: float = 2.0e-3,
    seed: int = 0,
    upset: bool = True,
    control_mode: bool = True,
    optional: bool = True,
    ramp_metadata: bool = True,
    component: str = "blisk-a",
) -> Weld:
    """One synthetic weld; ``upset``/``control_mode``/``optional`` switch optional channels,
    ``ramp_metadata`` writes ``ramp_up_s``/``ramp_down_s`` into the metadata."""
    cyc = cycle or Cycle()
    e = cyc.edges()
    rng = np.random.default_rng(seed)
    n = int(np.floor(e[6] * sample_rate_hz + 1e-9)) + 1
    t = np.arange(n) / sample_rate_hz

    def noise(sigma: float) -> np.ndarray:
        return rng.normal(0.0, sigma, n)

    w = 2 * np.pi * frequency_hz
    env = np.interp(t, [0, e[1], e[2], e[4], e[5], e[6]], [0, 0, amplitude_m, amplitude_m, 0, 0])
    theta = w * (t - e[1])
    command = env * np.sin(theta)
    lag, gain = 0.15, 0.97
    position = gain * env * np.sin(theta - lag)
    velocity = gain * env * w * np.cos(theta - lag)
    acceleration = -gain * env * w**2 * np.sin(theta - lag)
    seat, friction, forge = 15e3, 110e3, 180e3
    forge_force = np.interp(
        t,
        [0, 0.4 * e[1], e[1], e[2], e[4], e[5], e[6]],
        [0, seat, seat, friction, friction, forge, forge],
    )
    resonator_load = MOVING_MASS_KG * w**2 * position
    force = 0.4 * forge_force * np.tanh(velocity / 0.05) * (env > 0) + resonator_load
    dp = (MOVING_MASS_KG * acceleration + force) / PISTON_AREA_M2
    spool = 2e-3 * velocity / (gain * amplitude_m * w)
    precharge = 15.7e5
    rate = burn_off_m / cyc.burn_off_s
    tau_rd = np.clip(t - e[4], 0.0, cyc.ramp_down_s)
    upset_m = (
        rate * np.clip(t - e[3], 0.0, cyc.burn_off_s)
        + rate * (tau_rd - tau_rd**2 / (2 * cyc.ramp_down_s))
        + 0.4e-3 * (1 - np.exp(-np.clip(t - e[5], 0.0, None) / 0.1))
    )
    channels = {
        "command_position_m": command,
        "position_m": position + noise(0.5e-6),
        "force_n": force + noise(100.0),
        "acceleration_m_s2": acceleration + noise(0.2),
        "actuator_p1_pa": 100e5 + dp / 2 + noise(1.5e4),
        "actuator_p2_pa": 100e5 - dp / 2 + noise(1.5e4),
        "resonator_load_n": resonator_load + noise(150.0),
        "resonator_p1_pa": precharge + resonator_load / (2 * RESONATOR_AREA_M2) + noise(1e4),
        "resonator_p2_pa": precharge - resonator_load / (2 * RESONATOR_AREA_M2) + noise(1e4),
        "resonator_x1_m": -position * RESONATOR_AREA_M2 / NITROGEN_AREA_M2 + noise(3e-6),
        "resonator_x2_m": position * RESONATOR_AREA_M2 / NITROGEN_AREA_M2 + noise(3e-6),
        "stroke_m": position + noise(1e-6),
        "valve_a_spool_m": spool + noise(2e-6),
        "valve_b_spool_m": spool + noise(2e-6),
        "servo_drive": spool / 6.5e-3,
        "forge_force_n": forge_force + noise(200.0),
    }
    if upset:
        channels["upset_m"] = upset_m + noise(1e-6)
    if optional:
        channels["supply_pressure_pa"] = SUPPLY_PA - 3e5 * (env / amplitude_m) + noise(2e4)
    if control_mode:
        channels["control_mode"] = (t >= e[5]).astype(np.float64)
    if optional:
        channels["valve_a_temp_c"] = 45.0 + 0.4 * t / e[6] + noise(0.05)
        channels["valve_b_temp_c"] = 44.5 + 0.4 * t / e[6] + noise(0.05)
    metadata = {
        "schema_version": 1,
        "weld_id": weld_id,
        "component": component,
        "machine_id": "lf60-01",
        "started_at": "2024-05-06T08:30:00+02:00",
        "blisk_serial": "BK-0001",
        "blade_index": 3,
        "frequency_hz": float(frequency_hz),
        "amplitude_m": float(amplitude_m),
        "friction_force_n": friction,
        "forge_force_n": forge,
        "weld_kind": "production",
        "sample_rate_hz": float(sample_rate_hz),
    }
    if ramp_metadata:
        metadata["ramp_up_s"] = cyc.ramp_up_s
        metadata["ramp_down_s"] = cyc.ramp_down_s
    return Weld(
        time_s=t, channels=channels, metadata=metadata, sample_rate_hz=float(sample_rate_hz)
    )


def write_pair(weld: Weld, folder: Path, stem: str = "weld") -> tuple[Path, Path]:
    """Write ``weld`` as ``folder/stem.parquet`` and ``folder/stem.csv`` (+ ``stem.json``)."""
    folder.mkdir(parents=True, exist_ok=True)
    return (
        write_weld(weld, folder / f"{stem}.parquet"),
        write_weld(weld, folder / f"{stem}.csv"),
    )
