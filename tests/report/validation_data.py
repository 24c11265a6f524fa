"""Synthetic validation data for report tests and docs/make_screenshots.py.

Welds are sinusoids on the contract's weld cycle (contact, ramps, conditioning, burn-off,
forging) with plausible SI magnitudes per signal; the "model" of each is the recording
with a per-weld amplitude and phase error, an offset and independent noise. Nothing here
depends on the simulator: the report works from arrays and tables.
"""

from __future__ import annotations

import numpy as np
import polars as pl

from lfwbatch.metrics import validation_frame, validation_rows, worst_welds
from lfwbatch.report import SignalExample, zoom_window

FS_HZ = 1024.0
F0_HZ = 30.0
#: (start, end) [s] of each phase of the synthetic weld cycle.
PHASE_SPANS: dict[str, tuple[float, float]] = {
    "contact": (0.0, 0.3),
    "ramp_up": (0.3, 0.8),
    "conditioning": (0.8, 2.3),
    "burn_off": (2.3, 3.3),
    "ramp_down": (3.3, 3.8),
    "forging": (3.8, 4.3),
}
#: signal → (mean, amplitude) in SI units.
SIGNALS: dict[str, tuple[float, float]] = {
    "position_m": (0.0, 1.5e-3),
    "force_n": (0.0, 40e3),
    "actuator_p1_pa": (100e5, 35e5),
    "actuator_p2_pa": (100e5, 35e5),
    "resonator_load_n": (0.0, 250e3),
    "acceleration_m_s2": (0.0, 50.0),
    "resonator_p1_pa": (120e5, 20e5),
    "resonator_p2_pa": (120e5, 20e5),
    "resonator_x1_m": (5e-3, 1e-3),
    "resonator_x2_m": (5e-3, 1e-3),
    "stroke_m": (0.0, 1.6e-3),
    "valve_a_spool_m": (0.0, 0.8e-3),
    "valve_b_spool_m": (0.0, 0.8e-3),
    "servo_drive": (0.0, 0.4),
    "supply_pressure_pa": (200e5, 2e5),
}


#: The signals of the small report the tests render (one without a thesis figure).
SMALL_SIGNALS: list[str] = ["position_m", "actuator_p1_pa", "supply_pressure_pa"]


def phase_masks(t: np.ndarray) -> dict[str, np.ndarray]:
    masks = {name: (t >= lo) & (t < hi) for name, (lo, hi) in PHASE_SPANS.items()}
    masks["oscillation"] = (t >= PHASE_SPANS["ramp_up"][0]) & (t < PHASE_SPANS["ramp_down"][1])
    return masks


def synthetic_weld(seed: int, signals: list[str]) -> tuple[np.ndarray, dict, dict]:
    """(time_s, recording, model) of one weld; deterministic in ``seed``."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, PHASE_SPANS["forging"][1], 1.0 / FS_HZ)
    up0, up1 = PHASE_SPANS["ramp_up"]
    dn0, dn1 = PHASE_SPANS["ramp_down"]
    env = np.clip((t - up0) / (up1 - up0), 0, 1) * np.clip((dn1 - t) / (dn1 - dn0), 0, 1)
    actual, model = {}, {}
    for i, name in enumerate(signals):
        mean, amp = SIGNALS[name]
        phase = 0.7 * i
        wave = env * np.cos(2 * np.pi * F0_HZ * t + phase)
        harmonic = 0.08 * env * np.cos(4 * np.pi * F0_HZ * t + 2 * phase)
        ar = 1.0 + rng.normal(0.0, 0.05)
        pd = np.radians(rng.normal(-6.0, 12.0))
        noise = 0.03 * amp
        actual[name] = mean + amp * (wave + harmonic) + rng.normal(0, noise, t.size)
        model[name] = (
            mean * (1 + rng.normal(0, 0.01))
            + amp * ar * env * np.cos(2 * np.pi * F0_HZ * t + phase + pd)
            + rng.normal(0, noise, t.size)
        )
    actual[signals[0]][50:60] = np.nan  # a lost stretch of samples
    return t, actual, model


def synthetic_validation(
    n_welds: int = 12, signals: list[str] | None = None, weld_ids: list[str] | None = None
) -> tuple[pl.DataFrame, list[SignalExample]]:
    """A validation table of ``n_welds`` synthetic welds and the worst weld's example per signal."""
    signals = list(SIGNALS) if signals is None else signals
    weld_ids = weld_ids or [f"W{k:04d}" for k in range(n_welds)]
    rows, arrays = [], {}
    for k, weld_id in enumerate(weld_ids):
        t, actual, model = synthetic_weld(k, signals)
        masks = phase_masks(t)
        component = "blisk-A" if k % 3 else "blisk-B"
        kind = "cap" if k == len(weld_ids) - 1 else "production"
        rows += validation_rows(weld_id, component, kind, t, actual, model, masks, FS_HZ, F0_HZ)
        arrays[weld_id] = (t, actual, model, masks)
    table = validation_frame(rows)
    examples = []
    for signal, weld_id in worst_welds(table).items():
        t, actual, model, masks = arrays[weld_id]
        start, end = zoom_window(t, masks["conditioning"], 1.0)
        examples.append(
            SignalExample(signal, weld_id, t, actual[signal], model[signal], start, end)
        )
    return table, examples
