"""The usability gate: one function decides whether a recording can be processed.

``lfwbatch check`` and every command that reads welds (simulate, validate, limits,
diagnose, and the library's batch loop) go through :func:`inspect_weld`, so what ``check``
accepts every command can process, and what one refuses all refuse with the same message.

A recording is usable when it has no error (warnings are allowed):

1. it reads and meets the data contract (:func:`lfwbatch.io.recording.load_recording`);
2. its component is a recipe of the machine sheet;
3. its weld-cycle phases can be found (which needs an oscillating command, so a
   two-sample recording is refused here, not simulated), and no required channel holds
   one value through that oscillation (a dead sensor, :func:`lfwbatch.io.validate.
   check_flat`), no in-plane force is too small to be in N (:func:`lfwbatch.io.validate.
   check_force_units`: a column in kN), and no channel reads with the opposite sign of
   what kinematics, energy and the contract require (:mod:`lfwbatch.io.signs`);
4. its metadata set points agree with the signal (:mod:`lfwbatch.io.crosscheck`: a
   mismatch is a warning and the measured value is used);
5. it holds the weld to its forging hold (:func:`check_complete`).

Clashing weld ids and copies among the files of one batch are the batch's to find
(:mod:`lfwbatch.io.duplicates`); they are added to the same report.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lfwbatch.channels import PHASES
from lfwbatch.errors import RecordingError
from lfwbatch.io.channel_map import describe_column
from lfwbatch.io.crosscheck import cross_check
from lfwbatch.io.options import ReadOptions
from lfwbatch.io.phases import WeldPhases, detect_phases
from lfwbatch.io.problems import Problems
from lfwbatch.io.recording import load_recording
from lfwbatch.io.signs import check_signs
from lfwbatch.io.validate import PhysicalLimits, check_flat, check_force_units, default_machine
from lfwbatch.io.weld import Weld
from lfwbatch.machine.sheet import Machine


@dataclass(frozen=True, eq=False)
class Inspection:
    """What the gate found: the weld (None when any error was found), every problem, the
    metadata as merged and the phases (None when they could not be found)."""

    weld: Weld | None
    problems: Problems
    metadata: dict[str, Any]
    phases: WeldPhases | None

    @property
    def usable(self) -> bool:
        return self.weld is not None


def inspect_weld(
    path: str | Path, options: ReadOptions | None = None, machine: Machine | None = None
) -> Inspection:
    """Read ``path`` and collect every reason it cannot be processed (see the module)."""
    sheet = machine if machine is not None else default_machine()
    weld, problems, metadata = load_recording(path, options, sheet)
    if weld is None:
        return Inspection(None, problems, metadata, None)
    if weld.component not in sheet.components:
        problems.add(
            "unknown_component",
            f"component {weld.component!r} is not a recipe of the machine sheet "
            f"{sheet.source} (it has: {', '.join(sorted(sheet.components))})",
            "correct the metadata component, or give the sheet that has it with --machine",
            where="metadata component",
        )
    phases = None
    try:
        phases = detect_phases(weld)
    except RecordingError as exc:
        problems.add(
            "phases",
            f"the weld-cycle phases cannot be found: {exc}",
            "command_position_m must ramp a sinusoid up, hold it and ramp it down",
            where="column command_position_m",
        )
    if phases is not None:
        cmap = options.channel_map if options else None
        check_flat(weld.channels, problems, cmap)
        check_force_units(weld.channels, problems, PhysicalLimits.from_machine(sheet), cmap)
        check_signs(weld, phases, problems, cmap)
        weld = cross_check(weld, phases, problems)
        check_complete(weld, phases, problems, describe_column("command_position_m", cmap))
    return Inspection(None if problems.has_errors() else weld, problems, metadata, phases)


#: A forging hold shorter than this many oscillation periods was not recorded.
MIN_FORGING_PERIODS = 2.0


def check_complete(
    weld: Weld, phases: WeldPhases, problems: Problems, where: str = "column command_position_m"
) -> None:
    """A recording that stops before the forging hold is an error: nothing of the hold,
    where the forging faults show, is in it."""
    t0, t1 = phases.span("forging")
    period = 1.0 / phases.frequency_hz
    if t1 - t0 < MIN_FORGING_PERIODS * period:
        last = next(
            (p for p in reversed(PHASES) if phases.span(p)[1] - phases.span(p)[0] > period),
            PHASES[0],
        )
        missing = (
            "the forging hold is"
            if last in ("ramp_down", "forging")
            else ("the ramp down and the forging hold are")
        )
        problems.add(
            "incomplete_weld",
            f"the recording stops in {last} at {weld.time_s[-1]:.4g} s: {missing} not in it "
            "(or the command never ramps down)",
            "export the whole weld, to the end of the forging hold",
            where=where,
        )


def read_usable(
    path: str | Path, options: ReadOptions | None = None, machine: Machine | None = None
) -> Weld:
    """The weld of ``path`` when the gate accepts it; otherwise one
    :class:`~lfwbatch.errors.RecordingError` listing every error, as ``check`` prints them."""
    found = inspect_weld(path, options, machine)
    if found.weld is None:
        raise found.problems.error()
    return found.weld
