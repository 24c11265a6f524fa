"""Recordings made by the thesis model itself plus sensor noise: residuals are then only
noise, so pipeline tests know exactly what a healthy weld looks like."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np

from lfwbatch.channels import REQUIRED_CHANNELS
from lfwbatch.io.recording import write_weld
from lfwbatch.io.weld import Weld
from lfwbatch.machine import load_machine
from lfwbatch.sim import params as P
from lfwbatch.sim.inputs import SetPoints
from lfwbatch.sim.model import THESIS_MODEL
from lfwbatch.sim.run import run_inputs, setpoint_inputs

RATE_HZ = 2048.0
NOISE = {  # rms noise per channel (a fraction of the sheet's)
    "position_m": 0.5e-6, "stroke_m": 1e-6, "force_n": 100.0, "acceleration_m_s2": 0.2,
    "actuator_p1_pa": 1.5e4, "actuator_p2_pa": 1.5e4, "resonator_p1_pa": 1e4,
    "resonator_p2_pa": 1e4, "resonator_load_n": 800.0, "resonator_x1_m": 3e-6,
    "resonator_x2_m": 3e-6, "valve_a_spool_m": 2e-6, "valve_b_spool_m": 2e-6,
    "servo_drive": 1e-4, "forge_force_n": 200.0,
}  # fmt: skip


@cache
def clean_run(
    hold_s: float = 0.8, rate_hz: float = RATE_HZ
) -> tuple[np.ndarray, dict[str, np.ndarray], float]:
    """The model's outputs for a short blisk-a weld sampled at ``rate_hz`` [Hz] (time,
    channels, forging start [s])."""
    m = load_machine()
    c = m.component("blisk-a")
    sp = SetPoints(
        c.frequency_hz, c.amplitude_m, 0.3, c.ramp_up_s, hold_s, c.ramp_down_s, 0.6,
        c.seating_force_n, c.friction_force_n, c.forge_force_n, m.forge.response_time_constant,
    )  # fmt: skip
    t = np.arange(int(sp.duration_s * rate_hz)) / rate_hz
    p = P.pack(m, c, c.amplitude_m, c.frequency_hz, c.forge_force_n)
    res = run_inputs(THESIS_MODEL, p, np.zeros(0), setpoint_inputs(sp, m, t), t)
    assert res.ok, res.reason
    channels = {k: res.channels[k] for k in REQUIRED_CHANNELS}
    b = sp.boundaries()
    burn = b["hold"] + 0.5 * hold_s
    channels["upset_m"] = np.clip((t - burn) * 2e-3, 0.0, None)
    channels["control_mode"] = (t >= b["forging"]).astype(float)
    channels["supply_pressure_pa"] = np.full(t.shape, m.supply.supply_pressure)
    return t, channels, b["forging"]


def model_weld(
    index: int,
    seed: int = 0,
    weld_id: str | None = None,
    noise: bool = True,
    rate_hz: float = RATE_HZ,
    machine_id: str = "LF60-T",
) -> Weld:
    """Weld ``index`` of machine ``machine_id``: the clean run at ``rate_hz`` [Hz] plus
    independent sensor noise (the same rms per sample at any rate; unless ``noise`` is off)."""
    t, clean, _ = clean_run(rate_hz=rate_hz)
    rng = np.random.default_rng([seed, index])
    channels = {k: v.copy() for k, v in clean.items()}
    for name, rms in NOISE.items() if noise else ():
        channels[name] = channels[name] + rng.normal(0.0, rms, t.shape)
    if noise:
        channels["supply_pressure_pa"] += rng.normal(0, 2e4, t.shape)
    meta = {
        "schema_version": 1,
        "weld_id": weld_id or f"{machine_id}_20261201_{seed:02d}{index:03d}",
        "component": "blisk-a",
        "machine_id": machine_id,
        "started_at": f"2026-12-01T08:{index % 60:02d}:00+00:00",
        "frequency_hz": 50.0,
        "amplitude_m": 1.5e-3,
        "weld_kind": "production",
        "sample_rate_hz": rate_hz,
    }
    return Weld(t, channels, meta, rate_hz)


def write_model_welds(
    folder: Path, n: int, seed: int = 0, noise: bool = True, machine_id: str = "LF60-T"
) -> list[Path]:
    """``n`` healthy model welds of ``machine_id`` as Parquet files in ``folder``."""
    return [
        write_weld(
            model_weld(i, seed, noise=noise, machine_id=machine_id),
            folder / f"weld{seed:02d}{i:03d}.parquet",
        )
        for i in range(n)
    ]


def with_added(weld: Weld, signal: str, extra: np.ndarray) -> Weld:
    """A copy with ``extra`` (the signal's unit, one value per sample) added to ``signal``."""
    return Weld(weld.time_s, {**weld.channels, signal: weld[signal] + extra}, weld.metadata,
                weld.sample_rate_hz)  # fmt: skip


def with_forging_oscillation(weld: Weld, amplitude_n: float, freq_hz: float = 30.0) -> Weld:
    """A copy with a force oscillation in the forging hold (an FC2-like footprint)."""
    _, _, t_forge = clean_run()
    t = weld.time_s
    osc = amplitude_n * np.sin(2 * np.pi * freq_hz * t) * (t > t_forge + 0.1)
    channels = dict(weld.channels)
    channels["force_n"] = weld["force_n"] + osc
    channels["actuator_p1_pa"] = weld["actuator_p1_pa"] + osc / 0.04196 / 2
    channels["actuator_p2_pa"] = weld["actuator_p2_pa"] - osc / 0.04196 / 2
    meta = dict(weld.metadata, weld_id=weld.weld_id + "-f")
    return Weld(t, channels, meta, weld.sample_rate_hz)
