"""Per-weld validation rows: every accuracy measure for each signal in each phase.

One row per signal × phase, the layout of ``validation.parquet`` (issue 5 item 2). AR,
PD and the frequencies are computed only in the oscillating phases (``oscillation`` and
``ramp_up`` … ``ramp_down``); elsewhere there is no fundamental to read and they are NaN.
They are NaN too where the model holds a signal constant (the supply pressure, which the
model takes from the sheet): a ratio of amplitudes means nothing there.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import polars as pl

from lfwbatch.channels import MODEL_OUTPUTS, OSCILLATION, OSCILLATION_PHASES
from lfwbatch.errors import LfwError
from lfwbatch.metrics.accuracy import nrmse_both
from lfwbatch.metrics.sine import amplitude_phase_many

#: Phases in which AR, PD and the frequencies are computed.
AR_PD_PHASES: tuple[str, ...] = (OSCILLATION, *OSCILLATION_PHASES)

#: Column → polars dtype of a validation table.
VALIDATION_SCHEMA: dict[str, pl.DataType] = {
    "weld_id": pl.String(),
    "component": pl.String(),
    "weld_kind": pl.String(),
    "signal": pl.String(),
    "phase": pl.String(),
    "nrmse": pl.Float64(),
    "nrmse_std": pl.Float64(),
    "amplitude_ratio": pl.Float64(),
    "phase_difference_deg": pl.Float64(),
    "frequency_actual_hz": pl.Float64(),
    "frequency_model_hz": pl.Float64(),
    "n_samples": pl.Int64(),
}


def compared_signals(
    actual: Mapping[str, np.ndarray], model: Mapping[str, np.ndarray]
) -> list[str]:
    """Signals present in both, model outputs in contract order first, then the rest sorted."""
    both = set(actual) & set(model)
    ordered = [s for s in MODEL_OUTPUTS if s in both]
    return ordered + sorted(both - set(ordered))


def validation_rows(
    weld_id: str,
    component: str,
    weld_kind: str | None,
    time_s: np.ndarray,
    actual: Mapping[str, np.ndarray],
    model: Mapping[str, np.ndarray],
    phase_masks: Mapping[str, np.ndarray],
    fs: float,
    f0: float | None,
) -> list[dict]:
    """Rows (dicts keyed like :data:`VALIDATION_SCHEMA`) for one weld.

    ``time_s`` [s] the weld's time base; ``actual`` and ``model`` map signal names to
    arrays on it (NaN = lost sample); ``phase_masks`` maps phase names to boolean masks on
    it; ``fs`` [Hz] the sample rate; ``f0`` [Hz] the oscillation frequency set point
    (None: found from the data). Signals in only one of ``actual``/``model`` are skipped.
    """
    n = np.asarray(time_s).shape[0]
    masks = {name: _mask(weld_id, name, mask, n) for name, mask in phase_masks.items()}
    rows: list[dict] = []
    fits: dict[str, list[tuple[dict, np.ndarray, np.ndarray]]] = {}  # phase -> AR/PD to do
    for signal in compared_signals(actual, model):
        a = _samples(weld_id, "recording", signal, actual[signal], n)
        m = _samples(weld_id, "model", signal, model[signal], n)
        for phase, mask in masks.items():
            row, segment = _row(weld_id, component, weld_kind, signal, phase, a, m, mask)
            rows.append(row)
            if segment is not None:
                fits.setdefault(phase, []).append((row, *segment))
    for todo in fits.values():  # a phase's signals fitted together: one set of array ops
        found = amplitude_phase_many([(seg_a, seg_m) for _, seg_a, seg_m in todo], fs, f0=f0)
        for (row, _, _), ap in zip(todo, found, strict=True):
            row["amplitude_ratio"] = ap.amplitude_ratio
            row["phase_difference_deg"] = ap.phase_difference_deg
            row["frequency_actual_hz"] = ap.frequency_actual_hz
            row["frequency_model_hz"] = ap.frequency_model_hz
    return rows


def validation_frame(rows: list[dict]) -> pl.DataFrame:
    """Rows from :func:`validation_rows` (of any number of welds) as a typed table."""
    return pl.DataFrame(rows, schema=VALIDATION_SCHEMA)


def _row(weld_id, component, weld_kind, signal, phase, a, m, mask):
    """The row without AR/PD, and the segment (actual, model) to take them from, or None."""
    idx = np.flatnonzero(mask)
    row = {
        "weld_id": weld_id,
        "component": component,
        "weld_kind": weld_kind,
        "signal": signal,
        "phase": phase,
        "nrmse": float("nan"),
        "nrmse_std": float("nan"),
        "amplitude_ratio": float("nan"),
        "phase_difference_deg": float("nan"),
        "frequency_actual_hz": float("nan"),
        "frequency_model_hz": float("nan"),
        "n_samples": 0,
    }
    if idx.size == 0:
        return row, None
    # The phase's span with samples outside the mask as lost samples keeps the time base.
    seg = slice(idx[0], idx[-1] + 1)
    inside = mask[seg]
    seg_a = np.where(inside, a[seg], np.nan)
    seg_m = np.where(inside, m[seg], np.nan)
    row["n_samples"] = int(np.count_nonzero(~(np.isnan(seg_a) | np.isnan(seg_m))))
    row["nrmse"], row["nrmse_std"] = nrmse_both(seg_a, seg_m)
    if phase in AR_PD_PHASES and np.nanstd(seg_m) > 0.0:
        return row, (seg_a, seg_m)
    return row, None


def _samples(weld_id: str, side: str, signal: str, values: np.ndarray, n: int) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.shape != (n,):
        raise LfwError(
            f"weld {weld_id}: {side} signal {signal!r} has shape {arr.shape}, expected ({n},) "
            "samples on the weld's time base; resample it onto time_s first"
        )
    return arr


def _mask(weld_id: str, phase: str, mask: np.ndarray, n: int) -> np.ndarray:
    arr = np.asarray(mask)
    if arr.dtype != np.bool_ or arr.shape != (n,):
        raise LfwError(
            f"weld {weld_id}: phase mask {phase!r} must be a boolean array of {n} samples, "
            f"got dtype {arr.dtype} and shape {arr.shape}"
        )
    return arr
