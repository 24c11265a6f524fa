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
from lfwbatch.metrics.accuracy import nrmse_rows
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
    signals = compared_signals(actual, model)
    if not signals:
        return []
    a = np.stack([_samples(weld_id, "recording", s, actual[s], n) for s in signals])
    m = np.stack([_samples(weld_id, "model", s, model[s], n) for s in signals])
    by_phase = [_phase_rows(signals, phase, mask, a, m, fs, f0) for phase, mask in masks.items()]
    base = {"weld_id": weld_id, "component": component, "weld_kind": weld_kind}
    return [
        {**base, "signal": signal, "phase": phase, **measures[k]}
        for k, signal in enumerate(signals)
        for phase, measures in zip(masks, by_phase, strict=True)
    ]


def validation_frame(rows: list[dict]) -> pl.DataFrame:
    """Rows from :func:`validation_rows` (of any number of welds) as a typed table."""
    return pl.DataFrame(rows, schema=VALIDATION_SCHEMA)


def _phase_rows(
    signals: list[str], phase: str, mask: np.ndarray, a: np.ndarray, m: np.ndarray,
    fs: float, f0: float | None,
) -> list[dict]:  # fmt: skip
    """The measures of each signal (rows of ``a``, ``m``: recording, model) in one phase.

    The phase's span is taken with the samples outside the mask as lost samples, which
    keeps the time base. AR, PD and the frequencies only in :data:`AR_PD_PHASES` and where
    the model is not constant over the phase."""
    out = [dict(_EMPTY) for _ in signals]
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return out
    seg = slice(idx[0], idx[-1] + 1)
    inside = mask[seg]
    nrmse, nrmse_std, n_samples = nrmse_rows(a[:, seg], m[:, seg], inside)
    for k, row in enumerate(out):
        row.update(nrmse=float(nrmse[k]), nrmse_std=float(nrmse_std[k]))
        row["n_samples"] = int(n_samples[k])
    if phase not in AR_PD_PHASES:
        return out
    if inside.all():  # a phase is one span: views, no copies
        seg_a, seg_m = a[:, seg], m[:, seg]
    else:
        seg_a = np.where(inside, a[:, seg], np.nan)
        seg_m = np.where(inside, m[:, seg], np.nan)
    if np.isnan(seg_m).any():
        has_m = ~np.isnan(seg_m)
        high = np.max(np.where(has_m, seg_m, -np.inf), axis=1)
        low = np.min(np.where(has_m, seg_m, np.inf), axis=1)
    else:
        high, low = seg_m.max(axis=1), seg_m.min(axis=1)
    varies = high > low
    todo = np.flatnonzero(varies)
    found = amplitude_phase_many([(seg_a[k], seg_m[k]) for k in todo], fs, f0=f0)
    for k, ap in zip(todo, found, strict=True):
        out[k].update(
            amplitude_ratio=ap.amplitude_ratio,
            phase_difference_deg=ap.phase_difference_deg,
            frequency_actual_hz=ap.frequency_actual_hz,
            frequency_model_hz=ap.frequency_model_hz,
        )
    return out


#: The measures of a row before they are computed (NaN, no samples).
_EMPTY = {
    "nrmse": float("nan"),
    "nrmse_std": float("nan"),
    "amplitude_ratio": float("nan"),
    "phase_difference_deg": float("nan"),
    "frequency_actual_hz": float("nan"),
    "frequency_model_hz": float("nan"),
    "n_samples": 0,
}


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
