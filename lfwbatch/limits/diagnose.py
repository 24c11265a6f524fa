"""Diagnose one weld from its residuals: detection, isolation and the operator's message.

:func:`diagnose_residuals` is the library behind ``lfwbatch diagnose``: residuals
(recording − model per signal on the weld's time base; ``supply_pressure_pa`` against the
machine sheet's supply pressure) in, a :class:`Diagnosis` out, with the fields of the
command's ``--json`` (:meth:`Diagnosis.to_record`) and, per signal, the arrays of the
thesis's four panels (residual, limit, limit trips, fault detection).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from lfwbatch.channels import UNREAD_TRANSDUCERS
from lfwbatch.limits.database import ComponentLimits
from lfwbatch.limits.detect import SignalDetection, detect
from lfwbatch.limits.isolate import Candidate, SignatureTable, isolate, load_signatures
from lfwbatch.limits.phase_time import PhaseTimes
from lfwbatch.limits.settings import LimitSettings

#: Operator words for each residual signal (thesis Tables 10-12 where they name it).
SIGNAL_LABELS: Mapping[str, str] = {
    "position_m": "in-plane position",
    "force_n": "in-plane force",
    "acceleration_m_s2": "in-plane acceleration",
    "actuator_p1_pa": "actuator C1 pressure",
    "actuator_p2_pa": "actuator C2 pressure",
    "resonator_load_n": "resonator load",
    "resonator_p1_pa": "resonator C1 pressure",
    "resonator_p2_pa": "resonator C2 pressure",
    "resonator_x1_m": "resonator C1 position",
    "resonator_x2_m": "resonator C2 position",
    "stroke_m": "in-plane stroke",
    "valve_a_spool_m": "valve A spool",
    "valve_b_spool_m": "valve B spool",
    "servo_drive": "in-plane servo drive",
    "supply_pressure_pa": "supply pressure",
}


def label(signal: str) -> str:
    """Operator name of a signal (the channel name where none is known)."""
    return SIGNAL_LABELS.get(signal, signal)


@dataclass(frozen=True, eq=False)
class Diagnosis:
    """The diagnosis of one weld.

    ``status`` is ``healthy`` or ``fault``; ``tripped`` the faulted signals in order of
    their first trip, ``first_trip_s`` [s] their first trip times; ``spike`` whether the
    spike detector fired; ``candidates`` every signature's score, best first;
    ``signals`` the per-signal detections (arrays for plotting on ``time_s``);
    ``unmonitored`` signals with a residual but no limits, or limits but no residual;
    ``leading`` the tripped signals that are leading signals of the diagnosed fault's
    signature (the others tripped as it spread); ``settings`` those detection ran with.
    """

    component: str
    status: str
    fault_detected: bool
    fault_case: str | None
    diagnosis: str
    action: str
    tripped: tuple[str, ...]
    first_trip_s: Mapping[str, float]
    spike: bool
    candidates: tuple[Candidate, ...]
    signals: Mapping[str, SignalDetection]
    unmonitored: tuple[str, ...]
    time_s: np.ndarray
    leading: tuple[str, ...] = ()
    settings: LimitSettings | None = None

    def to_record(self, weld_id: str | None = None) -> dict[str, Any]:
        """The JSON object of ``lfwbatch diagnose --json`` (JSON-able types only)."""
        record: dict[str, Any] = {} if weld_id is None else {"weld_id": weld_id}
        record.update(
            component=self.component,
            status=self.status,
            fault_detected=self.fault_detected,
            fault_case=self.fault_case,
            diagnosis=self.diagnosis,
            action=self.action,
            tripped=list(self.tripped),
            first_trip_s={s: float(t) for s, t in self.first_trip_s.items()},
            spike=self.spike,
            candidates=[
                {"fault_case": c.fault_case, "score": round(c.score, 4)} for c in self.candidates
            ],
            leading=list(self.leading),
            signals={s: signal_record(d) for s, d in sorted(self.signals.items())},
        )
        return record

    def trip_table(self) -> list[dict[str, Any]]:
        """One row per monitored signal, like thesis Table 10 (for reports)."""
        return [
            {
                "signal": s,
                "label": label(s),
                "tripped": d.tripped,
                "level": d.level_fault,
                "spike": d.spike_detected,
                "first_trip_s": d.first_trip_s,
                "phase": d.first_trip_phase,
                "peak_ratio": d.peak_ratio,
                "spike_peak_ratio": d.spike_peak_ratio,
            }
            for s, d in sorted(self.signals.items())
        ]


def signal_record(d: SignalDetection) -> dict[str, Any]:
    """One signal's margin to its limits, for ``--json`` (trended over welds).

    ``peak_ratio`` is the largest |residual| / limit (above 1: the limit was crossed) and
    ``peak_time_s`` [s] when it was reached, the closest approach when it stays below 1;
    ``spike_peak_ratio`` and ``spike_peak_time_s`` the same for the spike detector;
    ``first_trip_phase`` the phase of the top-level ``first_trip_s`` (None: no fault).
    """

    def finite(x: float | None) -> float | None:
        return None if x is None or not np.isfinite(x) else round(float(x), 6)

    return {
        "tripped": d.tripped,
        "peak_ratio": finite(d.peak_ratio),
        "peak_time_s": finite(d.peak_time_s),
        "spike_peak_ratio": finite(d.spike_peak_ratio),
        "spike_peak_time_s": finite(d.spike_peak_time_s),
        "first_trip_phase": d.first_trip_phase if d.tripped else None,
    }


@lru_cache(maxsize=1)
def default_signatures() -> SignatureTable:
    """The shipped fault signatures (read once per process)."""
    return load_signatures()


def diagnose_residuals(
    residuals: Mapping[str, np.ndarray],
    time_s: np.ndarray,
    phases: PhaseTimes,
    db_component_limits: ComponentLimits,
    settings: LimitSettings | None = None,
    signatures: SignatureTable | None = None,
    floors: Mapping[str, float] | None = None,
) -> Diagnosis:
    """Detect faults in one weld's residuals and isolate them.

    ``residuals`` [signal units] and ``time_s`` [s] share the weld's time base, ``phases``
    maps each phase id to (start_s, end_s); ``settings`` defaults to the database's
    (margin, persistence and scoring may differ, envelope settings may not); ``floors``
    [signal unit] are the lowest level limits (see :func:`lfwbatch.limits.detect.detect`).
    """
    limits = db_component_limits
    settings = settings or limits.settings
    table = signatures or default_signatures()
    detections, unmonitored = detect(residuals, time_s, phases, limits, settings, floors)
    faulted = sorted(
        (d for d in detections.values() if d.tripped), key=lambda d: (d.first_trip_s, d.signal)
    )
    tripped = tuple(d.signal for d in faulted)
    first = {d.signal: float(d.first_trip_s) for d in faulted if d.first_trip_s is not None}
    spike = any(d.spike_detected for d in detections.values())
    iso = isolate(detections, time_s, phases, table, settings.min_score)
    leading: tuple[str, ...] = ()
    if not faulted:
        crossed = [s for s, d in detections.items() if d.trip.any() or d.spike_trip.any()]
        text = (
            f"Healthy: all {len(detections)} monitored signals stayed within their limits."
            if not crossed
            else f"Healthy: no fault on the {len(detections)} monitored signals; "
            f"{len(crossed)} crossed a limit for less than the persistence time "
            f"({', '.join(crossed[:3])}{', ...' if len(crossed) > 3 else ''})."
        )
        status, case, action = "healthy", None, "None: carry on welding."
    else:
        lead = faulted[0]
        where = f"{label(lead.signal)} at {lead.first_trip_s:.3f} s ({_phase_words(lead.first_trip_phase)})"
        status = "fault"
        if iso.chosen is not None:
            sig = iso.chosen
            case, action = sig.id, sig.action
            leading = tuple(s for s in tripped if s in sig.leading)
            text = f"{sig.diagnosis}: {sig.name.lower()}, likely because {sig.cause}. First out of limits: {where}."
        else:
            best = iso.candidates[0]
            name = table.get(best.fault_case).name.lower()
            case, action = None, table.unknown_action
            text = (
                f"{table.unknown_diagnosis}: {_signals_words(tripped)} out of limits, "
                f"first the {where}; the closest known fault, {best.fault_case} ({name}), "
                f"scores only {best.score:.2f}.{_transducer_hint(faulted)}"
            )
    text += _unjudged_words(detections, time_s)
    return Diagnosis(
        component=limits.component,
        status=status,
        fault_detected=bool(faulted),
        fault_case=case,
        diagnosis=text,
        action=action,
        tripped=tripped,
        first_trip_s=first,
        spike=spike,
        candidates=iso.candidates,
        signals=detections,
        unmonitored=unmonitored,
        time_s=np.asarray(time_s, dtype=np.float64),
        leading=leading,
        settings=settings,
    )


def _unjudged_words(detections: dict[str, SignalDetection], time_s: np.ndarray) -> str:
    """The sentence that says which samples went unjudged (a NaN residual: lost in the
    recording, or next to a gap ``--repair`` filled), so "within limits" is not read as
    covering them; "" when every sample was judged."""
    lost = {s: int(np.isnan(d.residual).sum()) for s, d in sorted(detections.items())}
    lost = {s: n for s, n in lost.items() if n}
    if not lost:
        return ""
    dt = float(np.median(np.diff(time_s))) if len(time_s) > 1 else 0.0
    parts = [f"{n} samples ({1e3 * n * dt:.3g} ms) of the {label(s)}" for s, n in lost.items()]
    more = f" and {len(parts) - 3} more signals" if len(parts) > 3 else ""
    return (
        f" Not judged: {', '.join(parts[:3])}{more}, lost in the recording or next to a gap "
        "--repair filled."
    )


def _transducer_hint(faulted: list[SignalDetection]) -> str:
    """What an unknown pattern of transducers no controller reads, out from the contact hold
    on, is most likely: a transducer's zero or gain changed since the limits were built
    (the loop cannot answer a reading it does not take, so its own signals stay in)."""
    if not faulted or any(d.signal not in UNREAD_TRANSDUCERS for d in faulted):
        return ""
    if faulted[0].first_trip_phase != "contact":
        return ""
    return (
        " Only transducers that no controller reads are out, from the contact hold on, and "
        "the loop's own signals stay within limits: a transducer re-zeroed, replaced or "
        "drifted since the limits were built gives this pattern; check its calibration."
    )


def _signals_words(signals: tuple[str, ...]) -> str:
    """Up to three signals by name (``A, B and C``), more as a count (``12 signals``): the
    unknown pattern's headline stays a sentence; the trip table lists every signal."""
    if len(signals) > 3:
        return f"{len(signals)} signals"
    names = [label(s) for s in signals]
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


def _phase_words(phase: str | None) -> str:
    return "" if phase is None else phase.replace("_", " ")
