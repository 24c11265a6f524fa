"""Accuracy of the model against recordings: NRMSE, AR/PD, step figures, archive summaries.

Definitions are in docs/metrics.md. Every function takes plain arrays (NaN = lost sample,
left out) or a validation table, and returns floats, frozen dataclasses or tables.
"""

from lfwbatch.metrics.accuracy import nrmse, nrmse_std
from lfwbatch.metrics.sine import AmplitudePhase, amplitude_phase, wrap_deg
from lfwbatch.metrics.step import StepMetrics, step_metrics
from lfwbatch.metrics.summary import (
    AR_LIMIT,
    PD_LIMIT_DEG,
    per_signal,
    summarize,
    worst_welds,
)
from lfwbatch.metrics.thesis import THESIS_LABEL, THESIS_TABLE6, ThesisFigures
from lfwbatch.metrics.validation import (
    AR_PD_PHASES,
    VALIDATION_SCHEMA,
    validation_frame,
    validation_rows,
)

__all__ = [
    "AR_LIMIT",
    "AR_PD_PHASES",
    "PD_LIMIT_DEG",
    "THESIS_LABEL",
    "THESIS_TABLE6",
    "VALIDATION_SCHEMA",
    "AmplitudePhase",
    "StepMetrics",
    "ThesisFigures",
    "amplitude_phase",
    "nrmse",
    "nrmse_std",
    "per_signal",
    "step_metrics",
    "summarize",
    "validation_frame",
    "validation_rows",
    "worst_welds",
    "wrap_deg",
]
