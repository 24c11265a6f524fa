"""The in-memory API: one weld at a time, no files written (docs/api.md).

    import lfwbatch
    weld = lfwbatch.read_weld("archive/LF60-01_0001.parquet")
    model = lfwbatch.load_model()                   # the packaged LF60 sheet
    result = lfwbatch.simulate(weld, model)         # the channels `lfwbatch simulate` writes
    rows = lfwbatch.validate(weld, result)          # the rows `lfwbatch validate` writes
    found = lfwbatch.diagnose(weld, model, lfwbatch.open_limits("limits-db"))

These are the functions the batch commands run per weld (``lfwbatch diagnose`` calls
:func:`diagnose`), so a notebook gets the same numbers as the command line. Errors are the
project's (:class:`lfwbatch.errors.LfwError`) and name the file, key or parameter.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lfwbatch.batch.residuals import residuals as _residuals
from lfwbatch.batch.residuals import resolution_floors
from lfwbatch.batch.simulate import forging_start
from lfwbatch.batch.validate import weld_rows
from lfwbatch.errors import LfwError, LimitsError
from lfwbatch.io.options import read_options
from lfwbatch.io.phases import detect_phases
from lfwbatch.io.recording import read_weld as _read_weld
from lfwbatch.io.repair import check_onto_rate, onto_rate, recorded_rate, same_rate
from lfwbatch.io.weld import Weld
from lfwbatch.limits import LimitsDatabase, diagnose_residuals, open_limits
from lfwbatch.limits.database import ComponentLimits
from lfwbatch.limits.diagnose import Diagnosis as SignalDiagnosis
from lfwbatch.sim.run import SimResult, simulate_weld
from lfwbatch.sim.value import Model, load_model

__all__ = [
    "Diagnosis", "Model", "SimResult", "Weld", "diagnose", "load_model", "open_limits",
    "read_weld", "residuals", "simulate", "validate",
]  # fmt: skip


def read_weld(
    path: str | Path,
    channels: str | Path | None = None,
    repair: bool = False,
    model: Model | None = None,
) -> Weld:
    """One recording as a :class:`~lfwbatch.io.weld.Weld`: ``channels`` a channel map
    (TOML) for non-contract files, ``repair`` fills short NaN runs (as ``--repair``); ranges
    are checked against ``model``'s sheet (default: the packaged one)."""
    machine = (model or load_model()).machine
    return _read_weld(path, read_options(channels, repair=repair), machine)


def simulate(weld: Weld, model: Model) -> SimResult:
    """``model`` beside ``weld``, on its time base: the channels ``lfwbatch simulate``
    writes (``result.channels``; ``result.ok``/``result.reason`` say whether it ran
    through). Forging starts where the recording's control mode or phases say."""
    return simulate_weld(weld, model, forging_start_s=forging_start(weld))


def _model_of(result: SimResult) -> Model:
    if result.model is None:
        raise LfwError("this SimResult carries no model; make it with lfwbatch.simulate")
    return result.model


def residuals(weld: Weld, result: SimResult) -> dict[str, np.ndarray]:
    """Recording minus model per signal (thesis 6.2 eq 5) on the weld's time base; the
    supply pressure against the sheet's (the model's assumption)."""
    return _residuals(weld, result.channels, _model_of(result).machine)


def validate(weld: Weld, result: SimResult) -> list[dict[str, Any]]:
    """The validation rows of ``weld`` (per signal and phase: NRMSE, NRMSE/std, amplitude
    ratio, phase difference), as ``lfwbatch validate`` writes them to validation.parquet."""
    if not result.ok:
        raise LfwError(f"weld {weld.weld_id}: simulation failed: {result.reason}")
    return weld_rows(weld, result.channels)


@dataclass(frozen=True)
class Diagnosis:
    """The diagnosis of one weld: the fields of ``lfwbatch diagnose --json``'s line
    (:meth:`to_record`), plus the per-signal detail and the model run (not in the line)."""

    weld_id: str | None
    component: str | None
    source: str
    status: str
    fault_detected: bool
    fault_case: str | None
    diagnosis: str
    action: str
    tripped: list[str]
    first_trip_s: dict[str, float]
    spike: bool
    candidates: list[dict[str, Any]]
    error: str | None = None
    leading: list[str] = field(default_factory=list)
    signals: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    detail: SignalDiagnosis | None = field(default=None, repr=False, compare=False)
    result: SimResult | None = field(default=None, repr=False, compare=False)
    weld: Weld | None = field(default=None, repr=False, compare=False)

    def to_record(self) -> dict[str, Any]:
        """The ``--json`` line's object."""
        return {
            "weld_id": self.weld_id, "component": self.component, "source": self.source,
            "status": self.status, "fault_detected": self.fault_detected,
            "fault_case": self.fault_case, "diagnosis": self.diagnosis, "action": self.action,
            "tripped": list(self.tripped), "first_trip_s": dict(self.first_trip_s),
            "spike": self.spike, "candidates": list(self.candidates), "error": self.error,
            "leading": list(self.leading), "signals": dict(self.signals),
            "notes": list(self.notes),
        }  # fmt: skip


#: A forging hold shorter than this share of the limits' welds' (their median) is a cut
#: recording: stretched onto their phase-aligned grid, its early transient met the late
#: hold's tight limits (a hold cut at 0.9 s of 2 s was diagnosed FC3, "Stop welding").
SHORT_HOLD = 0.5


def check_whole_hold(weld: Weld, limits: ComponentLimits) -> None:
    """Raise LfwError when ``weld``'s forging hold is much shorter than that of the welds
    its ``limits`` were learnt on (:data:`SHORT_HOLD`): it is not diagnosed."""
    start, end = detect_phases(weld).span("forging")
    if np.isfinite(limits.forging_s) and end - start < SHORT_HOLD * limits.forging_s:
        raise LfwError(
            f"the recording's forging hold lasts {end - start:.3g} s, the limits' welds "
            f"{limits.forging_s:.3g} s (median): it looks cut short, and a cut hold cannot be "
            "compared with theirs; export the whole weld"
        )


def check_machine(
    weld: Weld, limits: ComponentLimits, where: str | Path, any_machine: bool = False
) -> str | None:
    """Raise LimitsError when ``weld`` is of a machine the ``limits`` (of database
    ``where``) were not learnt from; with ``any_machine`` return the note saying so instead
    (None: the machine fits, or the weld or the limits do not say)."""
    machine_id, machines = weld.machine_id, limits.machines
    if machine_id is None or machines is None or machine_id in machines:
        return None
    learnt = ", ".join(machines)
    if not any_machine:
        alike = [m for m in machines if _same_name(m, machine_id)]
        if alike:  # one machine spelt two ways by two recorders or exports
            raise LimitsError(
                f"no limits for machine {machine_id} in {where} for {limits.component}: they "
                f"were learnt from {alike[0]}, which differs only in letter case or spaces, "
                "and machine ids are compared exactly; if they are one machine, make the "
                f"exports' machine_id agree (or learn limits for {machine_id} too)"
            )
        raise LimitsError(
            f"no limits for machine {machine_id} in {where} for {limits.component} (learnt "
            f"from {learnt}): build limits from fault-free welds of {machine_id} (`lfwbatch "
            f"limits build WELDS --out {where}` adds them), or pass --any-machine to diagnose "
            "against another machine's limits"
        )
    return (
        f"machine {machine_id}: diagnosed against the limits of {learnt} (--any-machine); "
        "machines differ, so a fault may be only the difference"
    )


def _same_name(a: str, b: str) -> bool:
    """Machine ids that differ only in letter case and spaces ("LF60-1", "lf60 -1")."""
    return "".join(a.split()).casefold() == "".join(b.split()).casefold()


#: A weld whose oscillation frequency is off that of its limits' welds by more than this
#: share is another recipe, most often another component mislabelled: blisk-b's 60 Hz weld
#: labelled blisk-a tripped 14 of 15 signals from the start and read as FC4, "Stop welding".
FREQUENCY_TOLERANCE = 0.05


def check_frequency(weld: Weld, limits: ComponentLimits) -> None:
    """Raise LimitsError when ``weld``'s oscillation frequency (its metadata's, which the
    gate takes from the command when they disagree) is off the frequency of the welds its
    ``limits`` were learnt from by more than :data:`FREQUENCY_TOLERANCE`."""
    f, learnt = float(weld.metadata.get("frequency_hz", np.nan)), limits.frequency_hz
    if np.isfinite(f) and np.isfinite(learnt) and abs(f / learnt - 1.0) > FREQUENCY_TOLERANCE:
        raise LimitsError(
            f"the weld oscillates at {f:.4g} Hz, the welds the {limits.component} limits were "
            f"learnt from at {learnt:.4g} Hz: another recipe cannot be compared with them. Is "
            f"its component right (metadata component = {limits.component!r})? Correct it "
            "(`--meta component=...`), or build limits from welds of this recipe"
        )


def check_recorded_rate(weld: Weld, limits: ComponentLimits) -> None:
    """Raise a RecordingError when ``weld`` was resampled on read (``--resample``) from a
    rate [Hz] that cannot be compared with the rate its ``limits``' welds were recorded at
    (:func:`~lfwbatch.io.repair.check_onto_rate`): resampling does not make a 1024 Hz
    recording a 2048 Hz one (read so, a healthy weld was diagnosed FC4, "Stop welding")."""
    recorded = recorded_rate(weld)
    if not same_rate(recorded, weld.sample_rate_hz):
        check_onto_rate(
            f"{weld.source or weld.weld_id} (read with --resample, which does not change that)",
            recorded, limits.recorded_rate_hz, f"the limits of {weld.component!r}",
        )  # fmt: skip


#: What was done to a weld on read that its diagnosis says (``Weld.processing`` entries):
#: metadata taken from the measured signals, a repair of lost samples, a resampling.
NOTED_PROCESSING = ("metadata:", "repair:", "resample:")


def diagnose(
    weld: Weld,
    model: Model,
    limits: LimitsDatabase,
    result: SimResult | None = None,
    any_machine: bool = False,
) -> Diagnosis:
    """Diagnose ``weld`` against ``limits`` (:func:`open_limits`): simulate ``model``,
    residuals against the component's limits (which must have been built with this model:
    ``model.key``), trips, persistence, spikes, isolation to a fault and an action. Raises
    :class:`~lfwbatch.errors.LfwError` when the weld cannot be diagnosed. ``result``, a run of
    ``model`` beside this weld (:func:`simulate`), is reused when the weld is already at the
    limits' sample rate. A weld of a machine the limits were not learnt from is a
    :class:`~lfwbatch.errors.LimitsError`, unless ``any_machine`` (a note says so)."""
    machine = model.machine
    comp_limits = limits.component_limits(
        weld.component, sheet_sha256=machine.sha256, model_sha256=model.key
    )
    other_machine = check_machine(weld, comp_limits, limits.path, any_machine)
    check_frequency(weld, comp_limits)
    check_whole_hold(weld, comp_limits)
    notes = [
        p for p in weld.processing if p.startswith(NOTED_PROCESSING) and not p.endswith(":filled=0")
    ]
    if other_machine is not None:
        notes.append(other_machine)
    learnt = f"the limits of {weld.component!r}"
    check_recorded_rate(weld, comp_limits)
    if not same_rate(weld.sample_rate_hz, comp_limits.sample_rate_hz):
        recorded = weld.sample_rate_hz
        weld = onto_rate(weld, comp_limits.sample_rate_hz, learnt)
        notes.append(
            f"recorded at {recorded:g} Hz, the limits were learnt at "
            f"{comp_limits.sample_rate_hz:g} Hz: resampled onto {comp_limits.sample_rate_hz:g} Hz"
        )
        result = None  # the run was on the recorded rate
    if result is None or result.model is not model:
        result = simulate(weld, model)
    if not result.ok:
        raise LfwError(f"simulation failed: {result.reason}")
    detail = diagnose_residuals(
        residuals(weld, result),
        weld.time_s,
        detect_phases(weld).boundaries,
        comp_limits,
        floors=resolution_floors(machine),
    )
    record = detail.to_record(weld.weld_id)
    return Diagnosis(
        source=str(weld.source), error=None, notes=notes, detail=detail, result=result,
        weld=weld, **record,
    )  # fmt: skip
