"""Checking recordings: every problem of every file, and whether each file is usable.

A file is usable when it has no error (warnings are allowed): it reads into a weld, its
weld-cycle phases can be found, its component is in the machine sheet, and no other file
given has the same ``weld_id`` with other content: the usability gate
(:func:`lfwbatch.io.gate.inspect_weld`) every command uses, plus the batch's duplicates
(:mod:`lfwbatch.io.duplicates`; a byte-identical copy is a warning).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lfwbatch.io.duplicates import Duplicates, find_duplicates
from lfwbatch.io.gate import inspect_weld
from lfwbatch.io.options import ReadOptions
from lfwbatch.io.phases import WeldPhases
from lfwbatch.io.problems import Problem
from lfwbatch.io.raw import utf8_path
from lfwbatch.io.recording import find_weld_files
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
    path: str | Path,
    options: ReadOptions | None = None,
    machine: Machine | None = None,
    duplicates: Duplicates | None = None,
) -> FileReport:
    """Check one recording through the usability gate (the one every command uses)."""
    found = inspect_weld(path, options, machine)
    problems = list(found.problems.items)
    extra = duplicates.problem(str(path)) if duplicates is not None else None
    if extra is not None:
        problems.append(extra)
    weld = found.weld
    if weld is None:
        weld_id = found.metadata.get("weld_id")
        return FileReport(
            utf8_path(str(path)), tuple(problems), weld_id if isinstance(weld_id, str) else None,
            phases=found.phases,
        )  # fmt: skip
    return FileReport(
        path=utf8_path(str(path)),
        problems=tuple(problems),
        weld_id=weld.weld_id,
        samples=len(weld.time_s),
        sample_rate_hz=weld.sample_rate_hz,
        duration_s=weld.duration_s,
        processing=weld.processing,
        phases=found.phases,
    )


def check_paths(
    paths: Iterable[str | Path],
    options: ReadOptions | None = None,
    machine: Machine | None = None,
) -> list[FileReport]:
    """Check every weld file among ``paths`` (folders searched recursively), including
    weld ids shared between files."""
    files = find_weld_files(paths)
    duplicates = find_duplicates(files, options)
    return [check_file(f, options, machine, duplicates) for f in files]
