"""The site's service log: when each machine's valves were serviced (CSV machine_id,date,note).

A service restarts the machine's baseline (:mod:`lfwbatch.predict.trend`). ``date`` is an
ISO 8601 date (the service counts from the start of that day) or date and time; without
an offset it is read as UTC. Every bad line is reported at once, with its line number.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from lfwbatch.errors import LfwError

COLUMNS = ("machine_id", "date", "note")


@dataclass(frozen=True)
class Service:
    """One service: the machine, when [aware datetime], and the site's note."""

    machine_id: str
    at: datetime
    note: str


def parse_time(text: str) -> datetime:
    """An ISO 8601 date or date-time as an aware datetime (UTC when no offset is given)."""
    moment = datetime.fromisoformat(text.strip())
    return moment if moment.tzinfo is not None else moment.replace(tzinfo=UTC)


def read_service_log(path: str | Path) -> list[Service]:
    """The services listed in ``path``, in time order; a malformed file is one error listing
    every problem."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise LfwError(f"cannot read service log {p}: {exc.strerror}") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows or [c.strip() for c in rows[0]][:3] != list(COLUMNS):
        raise LfwError(
            f"service log {p}: the first line must be the header {','.join(COLUMNS)} "
            f"(found {','.join(rows[0]) if rows else 'an empty file'})"
        )
    problems: list[str] = []
    services: list[Service] = []
    for line, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) < 2 or len(row) > 3:
            problems.append(f"line {line}: expected machine_id,date,note, got {len(row)} field(s)")
            continue
        machine_id, date = row[0].strip(), row[1].strip()
        if not machine_id:
            problems.append(f"line {line}: empty machine_id")
            continue
        try:
            at = parse_time(date)
        except ValueError:
            problems.append(
                f"line {line}: date {date!r} is not ISO 8601 (use 2024-03-05 or "
                "2024-03-05T14:00+00:00)"
            )
            continue
        services.append(Service(machine_id, at, row[2].strip() if len(row) > 2 else ""))
    if problems:
        raise LfwError(
            f"service log {p} has {len(problems)} problem(s):\n  " + "\n  ".join(problems)
        )
    return sorted(services, key=lambda s: (s.machine_id, s.at))
