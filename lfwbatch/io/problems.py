"""Problems found in a recording, collected all at once (pandera's ``lazy=True``).

Each :class:`Problem` names the file, the column or metadata key, the row and time where
relevant, what is wrong and what to do. Errors make a file unusable; warnings do not.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from lfwbatch.errors import RecordingError

ERROR = "error"
WARNING = "warning"

#: Problem kinds (``Problem.kind``), stable ids used in JSON and tests.
KINDS: tuple[str, ...] = (
    "empty_file",
    "corrupt_file",
    "unreadable_file",
    "bad_file_name",
    "not_a_file",
    "truncated_file",
    "missing_sidecar",
    "bad_sidecar",
    "bad_metadata",
    "missing_metadata",
    "wrong_metadata_type",
    "bad_metadata_value",
    "unsafe_weld_id",
    "duplicate_weld_id",
    "duplicate_file",
    "unknown_component",
    "metadata_mismatch",
    "csv_dialect",
    "duplicate_column",
    "missing_column",
    "wrong_type",
    "bad_value",
    "too_few_samples",
    "time_not_increasing",
    "time_offset",
    "non_uniform_sampling",
    "low_sample_rate",
    "sample_rate_mismatch",
    "nan_run",
    "short_nan_runs",
    "nan_in_input",
    "empty_channel",
    "out_of_range",
    "unit_suspect",
    "flat_channel",
    "reversed_channel",
    "phases",
    "incomplete_weld",
)


@dataclass(frozen=True)
class Problem:
    """One problem in one file; ``row`` is the 0-based sample index, ``time_s`` [s]."""

    file: str
    kind: str
    message: str
    fix: str
    where: str = ""
    row: int | None = None
    time_s: float | None = None
    severity: str = ERROR

    @property
    def is_error(self) -> bool:
        return self.severity == ERROR

    def location(self) -> str:
        """``column X, row 12 (t=0.0059 s)``: the parts that are known."""
        parts = [self.where] if self.where else []
        if self.row is not None:
            parts.append(f"row {self.row}")
        if self.time_s is not None:
            parts.append(f"t={self.time_s:.6g} s")
        return ", ".join(parts)

    def text(self, with_file: bool = True) -> str:
        where = self.location()
        head = f"{self.file}: " if with_file else ""
        return f"{head}{where + ': ' if where else ''}{self.message}. Fix: {self.fix}"

    def __str__(self) -> str:
        return self.text()

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Problems:
    """Collector of the problems of one file."""

    file: str
    items: list[Problem] = field(default_factory=list)

    def add(
        self,
        kind: str,
        message: str,
        fix: str,
        where: str = "",
        row: int | None = None,
        time_s: float | None = None,
        severity: str = ERROR,
    ) -> None:
        if kind not in KINDS:
            raise ValueError(f"unknown problem kind {kind!r}")
        self.items.append(
            Problem(
                file=self.file,
                kind=kind,
                message=message,
                fix=fix,
                where=where,
                row=None if row is None else int(row),
                time_s=None if time_s is None else float(time_s),
                severity=severity,
            )
        )

    def warn(self, kind: str, message: str, fix: str, **where: Any) -> None:
        self.add(kind, message, fix, severity=WARNING, **where)

    @property
    def errors(self) -> list[Problem]:
        return [p for p in self.items if p.is_error]

    def has_errors(self) -> bool:
        return any(p.is_error for p in self.items)

    def error(self) -> RecordingError:
        """One :class:`RecordingError` listing every error (not only the first)."""
        errs = self.errors
        lines = "\n  ".join(p.text(with_file=False) for p in errs)
        return RecordingError(f"recording {self.file} has {len(errs)} problem(s):\n  {lines}")
