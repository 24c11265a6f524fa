"""Synthetic residuals for the limits tests (no simulation needed).

A weld's residual per signal is Gaussian sensor noise plus a ripple at the weld frequency
(50 Hz) during oscillation whose amplitude and phase vary from weld to weld, plus a slow
model error; burn-off lasts 1.5 s ± 20 %, so welds differ in length. Fault injectors add
the four thesis faults with the character the signatures expect.
"""

from __future__ import annotations

import hashlib

import numpy as np

from lfwbatch.channels import PHASES
from lfwbatch.limits import (
    ComponentLimits,
    LimitSettings,
    WeldResiduals,
    build_limits,
    open_limits,
    summarise,
)

FS = 2048.0
#: Nominal phase durations [s]; burn-off is varied per weld.
DURATIONS = {
    "contact": 0.5,
    "ramp_up": 0.3,
    "conditioning": 1.2,
    "burn_off": 1.2,
    "ramp_down": 0.2,
    "forging": 1.5,
}
#: signal -> (noise rms, 50 Hz ripple amplitude during oscillation) [signal unit]
SCALES = {
    "position_m": (0.5e-6, 4e-6),
    "stroke_m": (1e-6, 4e-6),
    "servo_drive": (2e-3, 2e-2),
    "force_n": (100.0, 2e3),
    "acceleration_m_s2": (0.2, 5.0),
    "actuator_p1_pa": (1.5e4, 2e5),
    "actuator_p2_pa": (1.5e4, 2e5),
    "resonator_x1_m": (3e-6, 1e-5),
    "supply_pressure_pa": (2e4, 1e4),
}


def weld(
    rng: np.random.Generator,
    index: int,
    component: str = "blisk-a",
    burn_off_s: float | None = None,
):
    """(time_s, phases, residuals) of one fault-free weld."""
    d = dict(DURATIONS)
    d["burn_off"] = (
        burn_off_s if burn_off_s is not None else DURATIONS["burn_off"] * rng.uniform(0.8, 1.2)
    )
    edges = np.concatenate([[0.0], np.cumsum([d[p] for p in PHASES])])
    t = np.arange(0.0, edges[-1], 1.0 / FS)
    phases = {p: (float(edges[k]), float(edges[k + 1])) for k, p in enumerate(PHASES)}
    osc = (t >= edges[1]) & (t < edges[5])
    ramp = np.clip((t - edges[1]) / d["ramp_up"], 0, 1) * np.clip(
        (edges[5] - t) / d["ramp_down"], 0, 1
    )
    residuals = {}
    for name, (noise, ripple) in SCALES.items():
        amp = ripple * rng.uniform(0.9, 1.1)
        r = noise * rng.standard_normal(t.size)
        r += amp * ramp * osc * np.sin(2 * np.pi * 50.0 * t + rng.uniform(0, 2 * np.pi))
        r += 2 * noise * np.sin(2 * np.pi * 0.3 * t + rng.uniform(0, 2 * np.pi))  # slow model error
        residuals[name] = r
    return t, phases, residuals


def weld_residuals(t, phases, residuals, index: int, component: str = "blisk-a") -> WeldResiduals:
    digest = hashlib.sha256(b"".join(residuals[k].tobytes() for k in sorted(residuals))).hexdigest()
    return WeldResiduals(f"W{index:04d}", component, digest, t, residuals, phases)


def learnt_limits(path, welds, settings: LimitSettings | None = None) -> ComponentLimits:
    """blisk-a's limits built at ``path`` from ``welds`` (WeldResiduals), opened."""
    settings = settings or LimitSettings()
    summaries = [summarise(w, settings) for w in welds]
    build_limits(path, summaries, component="blisk-a", sheet_sha256="s" * 64, model_sha256="m" * 64)
    return open_limits(path).component_limits("blisk-a")


def healthy_welds(
    n: int, seed: int = 0, component: str = "blisk-a", start: int = 0
) -> list[WeldResiduals]:
    rng = np.random.default_rng(seed)
    return [weld_residuals(*weld(rng, i), i, component) for i in range(start, start + n)]


# ---------------------------------------------------------------------- faults
def _span(t, phases, first: str, last: str):
    return (t >= phases[first][0]) & (t < phases[last][1])


def fc1(t, phases, r, magnitude: float = 1.0):
    """Relief valve: supply pressure fluctuates (12 Hz, 15 bar) from ramp up to the hold."""
    on = _span(t, phases, "ramp_up", "ramp_down")
    wave = np.sin(2 * np.pi * 12.0 * t) * on * magnitude
    r["supply_pressure_pa"] = r["supply_pressure_pa"] + 15e5 * wave
    r["position_m"] = r["position_m"] + 12e-6 * wave
    r["actuator_p1_pa"] = r["actuator_p1_pa"] + 6e5 * wave
    r["actuator_p2_pa"] = r["actuator_p2_pa"] - 6e5 * wave


def fc2(t, phases, r, magnitude: float = 1.0, onset_s: float = 0.3):
    """Worn valves: sustained in-plane force oscillation (80 Hz, 3 kN) in the forging hold."""
    t0 = phases["forging"][0] + onset_s
    on = t >= t0
    r["force_n"] = r["force_n"] + 3e3 * magnitude * np.sin(2 * np.pi * 80.0 * (t - t0)) * on
    r["actuator_p1_pa"] = (
        r["actuator_p1_pa"] + 1e5 * magnitude * np.sin(2 * np.pi * 80.0 * (t - t0)) * on
    )


def fc2_null_pressures(t, phases, r, magnitude: float = 1.0):
    """Worn valves as they also show: the force oscillation of :func:`fc2` and, while the
    valves sit at null (contact and forging holds), the actuator chamber pressures offset
    by 10 bar from where the model holds them."""
    fc2(t, phases, r, magnitude=magnitude)
    held = (t < phases["contact"][1]) | (t >= phases["forging"][0])
    r["actuator_p1_pa"] = r["actuator_p1_pa"] - 10e5 * magnitude * held
    r["actuator_p2_pa"] = r["actuator_p2_pa"] - 10e5 * magnitude * held


def fc3(t, phases, r, magnitude: float = 1.0):
    """Loose wire: intermittent 4 Hz position oscillation (30 um) in the forging hold."""
    f0 = phases["forging"][0]
    burst = ((t >= f0 + 0.2) & (t < f0 + 0.7)) | ((t >= f0 + 1.0) & (t < f0 + 1.3))
    wave = np.sin(2 * np.pi * 4.0 * (t - f0)) * burst * magnitude
    r["position_m"] = r["position_m"] + 30e-6 * wave
    r["stroke_m"] = r["stroke_m"] + 30e-6 * wave
    r["servo_drive"] = r["servo_drive"] + 0.08 * wave


def spike(t, r, signal: str, at_s: float, amplitude: float, width_s: float = 0.003):
    """Add a rectangular spike of ``amplitude`` lasting ``width_s`` at ``at_s``."""
    i0 = int(np.searchsorted(t, at_s))
    n = max(1, int(round(width_s * FS)))
    r[signal] = r[signal].copy()
    r[signal][i0 : i0 + n] += amplitude


def fc4(t, phases, r, magnitude: float = 1.0):
    """Loose connection: short spikes through several signals during oscillation."""
    for at in (phases["conditioning"][0] + 0.4, phases["burn_off"][0] + 0.3):
        spike(t, r, "position_m", at, 2e-5 * magnitude)
        spike(t, r, "stroke_m", at, 2e-5 * magnitude)
        spike(t, r, "servo_drive", at, 0.1 * magnitude)
