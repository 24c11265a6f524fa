"""The ledger: the state of every weld file of the archive, kept across nightly runs.

Every file ends each run as exactly one of :data:`STATES`: ``processed`` (its results are
in the state folder's tables; a copy of a processed file is processed too, with the
original named in ``reason``), ``quarantined`` (the usability gate refused it: the reason
from ``check``) or ``failed`` (it could not be simulated or validated: the error; retried
on the next runs up to :data:`MAX_ATTEMPTS` times against one limits database, its count
starting again when the database changes). A processed weld that could not be diagnosed
(:data:`NOT_DIAGNOSED`: its component has no limits, none of its machine, or limits of
another model) keeps its results and is diagnosed again once its component's limits
change. A quarantined file is read again when its file changes or the run reads files
differently from the run that refused it (``--repair``, ``--resample``, a channel map:
:func:`read_key`).

Crash safety: ``ledger.parquet`` is rewritten atomically once per run; while a run goes
on, each decision is a small JSON file in ``journal/`` written atomically as the weld
finishes. A run killed at any point leaves the last ledger plus the journal, and the next
run starts from both, so no finished weld is redone and none is counted twice (entries
are keyed by path, newest wins). The journal is folded into the ledger and removed at the
end of a run.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import polars as pl

from lfwbatch.errors import LfwError
from lfwbatch.io.options import ReadOptions
from lfwbatch.io.store import write_json, write_parquet

PROCESSED = "processed"
QUARANTINED = "quarantined"
FAILED = "failed"
STATES = (PROCESSED, QUARANTINED, FAILED)
#: The reason of a processed weld that was simulated and validated (its results and flows
#: are in the tables) but could not be diagnosed, e.g. its component has no limits yet.
NOT_DIAGNOSED = "not diagnosed"
#: Runs that try a failed weld before it is left failed until its file changes.
MAX_ATTEMPTS = 3
LEDGER_FILE = "ledger.parquet"
JOURNAL_DIR = "journal"


@dataclass(frozen=True)
class Entry:
    """One archive file's state; ``stamp`` fields as :class:`~lfwbatch.nightly.scan.ArchiveFile`."""

    path: str
    sha256: str
    state: str
    reason: str = ""
    weld_id: str | None = None
    component: str | None = None
    machine_id: str | None = None
    started_at: str | None = None
    size: int = 0
    mtime_ns: int = 0
    sidecar_size: int = 0
    sidecar_mtime_ns: int = 0
    attempts: int = 0
    fault: bool = False
    updated_at: str = ""
    #: The limits at the last attempt: the database's manifest (sha256), or for an
    #: undiagnosed weld its component's entry in it (:func:`component_key`).
    limits_sha256: str = ""
    read_key: str = ""  # how the file was read (:func:`read_key`)

    @property
    def stamp(self) -> tuple[int, int, int, int]:
        return self.size, self.mtime_ns, self.sidecar_size, self.sidecar_mtime_ns

    @property
    def undiagnosed(self) -> bool:
        """Processed, but not diagnosed (:data:`NOT_DIAGNOSED`)."""
        return self.state == PROCESSED and self.reason.startswith(NOT_DIAGNOSED)

    def retry_due(self, limits_sha256: str, components: Mapping[str, str] | None = None) -> bool:
        """A failed weld is tried again until it has failed :data:`MAX_ATTEMPTS` times
        against the run's limits database (``limits_sha256``, as :attr:`limits_sha256`; a
        changed database starts the count again). An undiagnosed one is diagnosed again
        when its component's limits changed (``components``: :func:`component_keys` of
        the run's database; None, a run without limits: never)."""
        if self.undiagnosed:
            return components is not None and self.limits_sha256 != component_key(
                components, self.component
            )
        return self.state == FAILED and self.attempts_with(limits_sha256) < MAX_ATTEMPTS

    def attempts_with(self, limits_sha256: str) -> int:
        """Failed attempts against the limits database ``limits_sha256`` (0 once it changed)."""
        return self.attempts if self.limits_sha256 == limits_sha256 else 0


def component_keys(manifest: Mapping[str, Any]) -> dict[str, str]:
    """sha256 [hex] of each component's entry in a limits database's manifest (its welds,
    settings, model: whatever a diagnosis of that component depends on)."""
    return {
        name: hashlib.sha256(json.dumps(entry, sort_keys=True).encode()).hexdigest()
        for name, entry in manifest.get("components", {}).items()
    }


def component_key(components: Mapping[str, str], component: str | None) -> str:
    """``component``'s key in :func:`component_keys`' map ("absent" without limits)."""
    return components.get(component or "", "absent")


SCHEMA = {
    "path": pl.String, "sha256": pl.String, "state": pl.String, "reason": pl.String,
    "weld_id": pl.String, "component": pl.String, "machine_id": pl.String,
    "started_at": pl.String, "size": pl.Int64, "mtime_ns": pl.Int64,
    "sidecar_size": pl.Int64, "sidecar_mtime_ns": pl.Int64, "attempts": pl.Int64,
    "fault": pl.Boolean, "updated_at": pl.String, "limits_sha256": pl.String,
    "read_key": pl.String,
}  # fmt: skip


def read_key(read: ReadOptions) -> str:
    """How a run reads the archive's files, as a key: "" with the default read options
    (what a ledger written before the key existed holds), else a hash of the options."""
    if read == ReadOptions():
        return ""
    return hashlib.sha256(repr(read).encode()).hexdigest()[:16]


def _journal_name(path: str) -> str:
    return hashlib.sha256(path.encode()).hexdigest()[:24] + ".json"


class Ledger:
    """The entries of a state folder, by path (the last ledger plus the journal)."""

    def __init__(self, state_dir: str | Path):
        self.dir = Path(state_dir)
        self.entries: dict[str, Entry] = {}
        self.changed = False  # entries differ from ledger.parquet (journal, record)
        ledger = self.dir / LEDGER_FILE
        if ledger.exists():
            try:
                frame = pl.read_parquet(ledger)
            except Exception as exc:  # pyarrow/polars raise several kinds on damage
                raise LfwError(
                    f"{ledger} cannot be read ({exc}); it is only ever replaced atomically, "
                    "so the file was damaged from outside: restore it from a backup, or "
                    "remove it to process the archive afresh"
                ) from None
            for row in frame.iter_rows(named=True):
                self.entries[row["path"]] = Entry(**row)
        for item in self._journal_files():
            entry = Entry(**json.loads(item.read_text()))
            self.entries[entry.path] = entry
            self.changed = True

    def _journal_files(self) -> list[Path]:
        folder = self.dir / JOURNAL_DIR
        if not folder.is_dir():
            return []
        return sorted(p for p in folder.glob("*.json") if not p.name.startswith("."))

    def get(self, path: str) -> Entry | None:
        return self.entries.get(path)

    def by_sha(self) -> dict[str, Entry]:
        """The first processed entry (by path) of each content hash."""
        out: dict[str, Entry] = {}
        for path in sorted(self.entries):
            e = self.entries[path]
            if e.state == PROCESSED and e.sha256 not in out:
                out[e.sha256] = e
        return out

    def record(self, entry: Entry) -> None:
        """Keep ``entry`` and write it to the journal at once (atomically)."""
        self.entries[entry.path] = entry
        self.changed = True
        write_json(asdict(entry), self.dir / JOURNAL_DIR / _journal_name(entry.path))

    def compact(self, present: Iterable[str]) -> None:
        """Rewrite the ledger with the entries of the files still in the archive, then
        remove the journal (a kill in between leaves a journal that says the same). An
        unchanged ledger of the same files is not rewritten (the night with nothing new)."""
        keep = sorted(set(present) & set(self.entries))
        if not self.changed and len(keep) == len(self.entries):
            return
        entries = [self.entries[p] for p in keep]
        columns = {name: [getattr(e, name) for e in entries] for name in SCHEMA}
        write_parquet(pl.DataFrame(columns, schema=SCHEMA), self.dir / LEDGER_FILE)
        for item in self._journal_files():
            item.unlink(missing_ok=True)
        self.entries = {p: self.entries[p] for p in keep}
        self.changed = False

    def welds(self) -> int:
        """Distinct welds processed: the processed files' contents (a copy is one file more,
        not one weld more)."""
        return len(self.by_sha())

    def counts(self) -> dict[str, int]:
        out = dict.fromkeys(STATES, 0)
        for e in self.entries.values():
            out[e.state] += 1
        return out


def updated(entry: Entry, **changes) -> Entry:
    """``entry`` with ``changes``."""
    return replace(entry, **changes)


def state_writable(state_dir: str | Path) -> None:
    """Refuse a state folder that cannot be created or written (exit 2, nothing half-written)."""
    folder = Path(state_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LfwError(f"cannot create the state folder {folder}: {exc.strerror}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise LfwError(
            f"the state folder {folder} is not writable by this user: fix its permissions "
            "or give another --state"
        )
