"""Residual limits, fault detection and isolation (thesis chapter 6 and Appendix 6).

Data flow: per weld, residuals r = recording − model → :func:`summarise` (aligned
forward/reverse envelopes and screening statistics) → :func:`build_limits` (screening,
maximum over fault-free welds, the database on disk) → :meth:`LimitsDatabase.component_limits`
→ :func:`diagnose_residuals` (detection with persistence, spike detector, isolation).
"""

from lfwbatch.limits.database import (
    BuildReport,
    ComponentLimits,
    LimitsDatabase,
    build_limits,
    open_limits,
    rebuild_limits,
    remove_welds,
)
from lfwbatch.limits.detect import SignalDetection, detect
from lfwbatch.limits.diagnose import SIGNAL_LABELS, Diagnosis, diagnose_residuals, label
from lfwbatch.limits.envelope import envelope, forward_capture
from lfwbatch.limits.isolate import (
    Candidate,
    Isolation,
    Signature,
    SignatureTable,
    isolate,
    load_signatures,
)
from lfwbatch.limits.phase_time import PhaseGrid, PhaseTimes
from lfwbatch.limits.screening import ScreenVerdict, screen
from lfwbatch.limits.settings import LimitSettings
from lfwbatch.limits.spike import spike_signal
from lfwbatch.limits.summary import KINDS, WeldResiduals, WeldSummary, summarise

__all__ = [
    "KINDS",
    "SIGNAL_LABELS",
    "BuildReport",
    "Candidate",
    "ComponentLimits",
    "Diagnosis",
    "Isolation",
    "LimitSettings",
    "LimitsDatabase",
    "PhaseGrid",
    "PhaseTimes",
    "ScreenVerdict",
    "SignalDetection",
    "Signature",
    "SignatureTable",
    "WeldResiduals",
    "WeldSummary",
    "build_limits",
    "detect",
    "diagnose_residuals",
    "envelope",
    "forward_capture",
    "isolate",
    "label",
    "load_signatures",
    "open_limits",
    "rebuild_limits",
    "remove_welds",
    "screen",
    "spike_signal",
    "summarise",
]
