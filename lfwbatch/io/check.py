"""Checking recordings: every problem of every file, and whether each file is usable.

A file is usable when it has no error (warnings are allowed): it reads into a weld, its
weld-cycle phases can be found, and no other file given has the same ``weld_id``.
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lfwbatch.errors import RecordingError
from lfwbatch.io.options import ReadOptions
from lfwbatch.io.phases import WeldPhases, detect_phases
from lfwbatch.io.problems import Problem
from lfwbatch.io.recording import find_weld_files, load_recording
from lfwbatch.machine.sheet import Machine


@dataclass(frozen=True)
class FileReport:
    """The check of one file; the weld's summary fields are None when it is unusable."""

    path: str
    problems: tuple[Problem, ...]
    weld_id: str | None = None
    samples: int | None = None
    sample_rate_hz: float | None = None  # [Hz]
    duration_s: float | None = None  # [s]
    processing: tuple[str, ...] = ()
    phases: WeldPhases | None = None

    @property
    def usable(self) -> bool:
        return not any(p.is_error for p in self.problems)

    @property
    def errors(self) -> list[Problem]:
        return [p for p in self.problems if p.is_error]

    @property
    def warnings(self) -> list[Problem]:
        return [p for p in self.problems if not p.is_error]

    def kinds(self) -> set[str]:
        """The kinds of the errors (``missing_column``, ``nan_run``, ...)."""
        return {p.kind for p in self.errors}

    def to_dict(self) -> dict[str, Any]:
        return {
            "file": self.path,
            "usable": self.usable,
            "weld_id": self.weld_id,
            "samples": self.samples,
            "sample_rate_hz": self.sample_rate_hz,
            "duration_s": self.duration_s,
            "processing": list(self.processing),
            "problems": [p.to_dict() for p in self.problems],
            "phases": self.phases.to_dict() if self.phases is not None else None,
        }


def check_file(
    path: str | Path, options: ReadOptions | None = None, machine: Machine | None = None
) -> FileReport:
    """Check one recording against the contract and find its phases."""
    weld, problems, metadata = load_recording(path, options, machine)
    weld_id = metadata.get("weld_id")
    if weld is None:
        return FileReport(
            str(path), tuple(problems.items), weld_id if isinstance(weld_id, str) else None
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
    return FileReport(
        path=str(path),
        problems=tuple(problems.items),
        weld_id=weld.weld_id,
        samples=len(weld.time_s),
        sample_rate_hz=weld.sample_rate_hz,
        duration_s=weld.duration_s,
        processing=weld.processing,
        phases=phases,
    )


def _with_duplicates(reports: list[FileReport]) -> list[FileReport]:
    by_id: dict[str, list[int]] = defaultdict(list)
    for i, report in enumerate(reports):
        if report.weld_id is not None:
            by_id[report.weld_id].append(i)
    out = list(reports)
    for weld_id, members in by_id.items():
        if len(members) < 2:
            continue
        for i in members:
            others = ", ".join(reports[j].path for j in members if j != i)
            problem = Problem(
                file=reports[i].path,
                kind="duplicate_weld_id",
                message=f"weld_id {weld_id!r} is also the weld_id of {others}",
                fix="give every weld a unique weld_id (results are stored by weld id)",
                where="metadata weld_id",
            )
            out[i] = dataclasses.replace(out[i], problems=out[i].problems + (problem,))
    return out


def check_paths(
    paths: Iterable[str | Path],
    options: ReadOptions | None = None,
    machine: Machine | None = None,
) -> list[FileReport]:
    """Check every weld file among ``paths`` (folders searched recursively), including
    weld ids shared between files."""
    files = find_weld_files(paths)
    return _with_duplicates([check_file(f, options, machine) for f in files])
