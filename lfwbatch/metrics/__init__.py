"""Accuracy of the model against recordings: NRMSE, AR/PD, step figures, archive summaries.

Definitions are in docs/metrics.md. Every function takes plain arrays (NaN = lost sample,
left out) or a validation table, and returns floats, frozen dataclasses or tables.

The names below are loaded from their modules on first use, so that importing one light
module (``lfwbatch.metrics.thesis``: the morning page's thesis figures) does not compile or
load the sine fits' kernels.
"""

from __future__ import annotations

from lfwbatch.lazy import lazy_attributes

#: Each public name and the module of this package that defines it.
_HOMES = {
    "nrmse": "accuracy",
    "nrmse_std": "accuracy",
    "AmplitudePhase": "sine",
    "amplitude_phase": "sine",
    "wrap_deg": "sine",
    "StepMetrics": "step",
    "step_metrics": "step",
    "AR_LIMIT": "summary",
    "PD_LIMIT_DEG": "summary",
    "per_signal": "summary",
    "summarize": "summary",
    "worst_welds": "summary",
    "THESIS_LABEL": "thesis",
    "THESIS_TABLE6": "thesis",
    "ThesisFigures": "thesis",
    "AR_PD_PHASES": "validation",
    "VALIDATION_SCHEMA": "validation",
    "validation_frame": "validation",
    "validation_rows": "validation",
}

__all__ = sorted(_HOMES)


__getattr__ = lazy_attributes(__name__, _HOMES)
