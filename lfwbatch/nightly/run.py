"""The nightly run over a weld archive: find what is new, process it, keep the ledger.

1. List the archive (:mod:`lfwbatch.nightly.scan`): a file whose path, size and mtime match
   its ledger entry is unchanged and not opened; any other is hashed.
2. Plan: a file whose content hash is already processed (a copy or a renamed file) is
   ``processed`` at once, naming the original; a failed weld is retried while it has
   attempts left; one processed but not diagnosed (its validation and flows are kept) is
   done again when its component's limits change; a quarantined one stays so until its
   file changes or the run reads files differently (``--repair``, ``--resample``, a channel
   map); everything else is new. Two new files with one content are processed once.
3. Process the new welds in parallel (:func:`lfwbatch.batch.loop.run_parallel`: joblib
   loky, or a dask.distributed cluster), as one stream, each weld's results and its ledger
   entry written as it finishes, so memory does not grow with the archive.
4. Fold the journal into the ledger, write ``last_run.json``, the valve-wear prediction and
   the morning page. With the workers of step 3 still running (loky), the prediction is
   made in one of them (this process imports none of the fit), while a thread of this
   process reads what else the page shows (:func:`page_inputs`). The ``nightly`` command
   then stops the workers instead of waiting at its exit for their interpreters to tear
   down (:func:`lfwbatch.batch.loop.release_workers`).

Everything runs under the state folder's lock; a second run exits at once.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import socket
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import AbstractContextManager, nullcontext
from dataclasses import asdict, dataclass, field
from datetime import UTC, date, datetime
from pathlib import Path
from typing import Any

import polars as pl

from lfwbatch.batch.loop import check_backend, run_parallel, start_workers, stop_on_signals
from lfwbatch.batch.options import machine_for
from lfwbatch.errors import LfwError, LimitsError, WriteError
from lfwbatch.io.raw import NOT_A_FILE_FIX, NotAFileError
from lfwbatch.io.store import remove_temp_files, write_json
from lfwbatch.nightly.ledger import (
    FAILED,
    JOURNAL_DIR,
    LEDGER_FILE,
    NOT_DIAGNOSED,
    PROCESSED,
    QUARANTINED,
    STATES,
    Entry,
    Ledger,
    component_key,
    component_keys,
    read_key,
    state_writable,
    updated,
)
from lfwbatch.nightly.scan import ArchiveFile, file_sha256, list_archive
from lfwbatch.nightly.tables import read_table
from lfwbatch.nightly.weld import (
    DIAGNOSIS_TABLE,
    FLOW_TABLE,
    VALIDATION_TABLE,
    NightlyOptions,
    load_worker,
    process_item,
    remove_results,
)

LAST_RUN_FILE = "last_run.json"
LOG_FILE = "nightly.log"
#: A log larger than this [B] at the start of a run is rotated to ``nightly.log.1``.
LOG_MAX_BYTES = 16 << 20
#: Rotated logs kept: ``nightly.log.1`` (the newest) to ``nightly.log.5``.
LOG_KEEP = 5
PAGE_FILE = "index.html"
PREDICTION_FILE = "prediction.json"
#: Days of validation results the morning page's drift plot shows.
DRIFT_DAYS = 42
DUPLICATE_ID = "duplicate_weld_id"
#: The reason of a processed copy, before the original's path.
SAME_CONTENT = "same content as "
#: The reason kind of a file the run could not open (kind as ``check``'s).
UNREADABLE = "unreadable_file"
#: ... and of a path that is no regular file (``check``'s kind).
NOT_A_FILE = "not_a_file"
#: The limits database's manifest (lfwbatch.limits.database.MANIFEST).
LIMITS_MANIFEST = "manifest.json"


@dataclass
class RunSummary:
    """What one run did: files seen, welds processed now, per state; times [s]."""

    started_at: str
    finished_at: str = ""
    archive: str = ""
    files: int = 0
    unchanged: int = 0
    new: int = 0
    copies: int = 0
    retried: int = 0
    done: dict[str, int] = field(default_factory=lambda: dict.fromkeys(STATES, 0))
    faults: int = 0
    not_diagnosed: int = 0
    wall_s: float = 0.0
    host: str = field(default_factory=socket.gethostname)
    pid: int = field(default_factory=os.getpid)


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


@dataclass(frozen=True)
class Plan:
    """Work for the run: files to process (one per content), and copies waiting on them."""

    todo: list[tuple[ArchiveFile, str, Entry | None]]
    waiting: dict[str, list[tuple[ArchiveFile, str]]]
    vanished: set[str] = field(default_factory=set)  # listed, gone before it was hashed


def plan(
    ledger: Ledger,
    found: list[ArchiveFile],
    summary: RunSummary,
    limits: LimitsState,
    reading: str = "",
) -> Plan:
    """Decide each file's fate (steps 1-2 of the module docstring); records copies now.
    ``limits``: the run's limits database (:func:`limits_state`; empty for none);
    ``reading``: the run's :func:`~lfwbatch.nightly.ledger.read_key`."""
    processed = ledger.by_sha()
    owners = _id_owners(ledger, {f.path for f in found})
    todo: list[tuple[ArchiveFile, str, Entry | None]] = []
    waiting: dict[str, list[tuple[ArchiveFile, str]]] = {}
    vanished: set[str] = set()
    for f in found:
        old = ledger.get(f.path)
        changed = _changed(old, f)
        if not changed and not _due(old, owners, limits, reading):
            summary.unchanged += 1
            continue
        try:
            sha = file_sha256(f.open_path) if changed or not old.sha256 else old.sha256
            reason = f.problem
        except FileNotFoundError:  # moved or removed since it was listed: not in the archive
            if not f.problem:  # (a link to nothing is in the archive, with its reason)
                vanished.add(f.path)
                continue
            sha, reason = "", f.problem
        except NotAFileError as exc:  # a named pipe, device or socket: never opened
            sha, reason = "", f"{NOT_A_FILE}: {exc}. Fix: {NOT_A_FILE_FIX}"
        except OSError as exc:
            sha, reason = (
                "",
                (
                    f"{UNREADABLE}: cannot be read ({exc.strerror}): give the user who runs the "
                    "nightly read access; it is tried again every night"
                ),
            )
        if reason:
            ledger.record(_refused(f, sha, reason))
            summary.done[QUARANTINED] += 1
            continue
        again = old is not None and old.sha256 == sha  # a retry of this very file
        original = processed.get(sha)
        if original is not None and original.path != f.path and not again:
            ledger.record(_copy_entry(f, sha, original))
            summary.copies += 1
            continue
        if sha in waiting:
            waiting[sha].append((f, sha))
            continue
        waiting[sha] = []
        summary.retried += again and (old.state == FAILED or old.undiagnosed)
        todo.append((f, sha, old if again else None))
    summary.new = len(todo) - summary.retried
    return Plan(todo, waiting, vanished)


def _changed(entry: Entry | None, f: ArchiveFile) -> bool:
    """A file not in the ledger, or whose size or mtime moved (it will be hashed)."""
    return entry is None or entry.stamp != f.stamp


def _due(entry: Entry, owners: dict[str, Entry], limits: LimitsState, reading: str) -> bool:
    """An unchanged file is done again if it failed with attempts left (against this limits
    database), was not diagnosed and its component's limits changed, was refused for a weld
    id whose other file has left the archive, or was refused by the gate when read
    otherwise than this run reads (``reading``)."""
    if entry.retry_due(limits.manifest, limits.components):
        return True
    if entry.state != QUARANTINED:
        return False
    if entry.reason.startswith(UNREADABLE):  # a fixed permission changes no stamp
        return True
    if entry.reason.startswith(DUPLICATE_ID):
        return entry.weld_id not in owners
    return entry.read_key != reading


def _refused(f: ArchiveFile, sha: str, reason: str) -> Entry:
    """The quarantine entry of a file no command can read (``reason`` says why)."""
    return Entry(
        path=f.path, sha256=sha, state=QUARANTINED, reason=reason, size=f.size,
        mtime_ns=f.mtime_ns, sidecar_size=f.sidecar_size, sidecar_mtime_ns=f.sidecar_mtime_ns,
        updated_at=_now(),
    )  # fmt: skip


def _rename_originals(ledger: Ledger, present: set[str]) -> None:
    """A copy whose original left the archive names the first file of its content still
    there instead (or, the only one left, none: it holds the weld's results itself)."""
    holders: dict[str, str] = {}
    for path in sorted(present):
        e = ledger.get(path)
        if e is not None and e.state == PROCESSED and e.sha256 not in holders:
            holders[e.sha256] = path
    for path in sorted(present):
        e = ledger.get(path)
        if e is None or e.state != PROCESSED or not e.reason.startswith(SAME_CONTENT):
            continue
        if e.reason[len(SAME_CONTENT) :] not in present:
            holder = holders[e.sha256]
            reason = "" if holder == path else f"{SAME_CONTENT}{holder}"
            ledger.record(updated(e, reason=reason, updated_at=_now()))


def _copy_entry(f: ArchiveFile, sha: str, original: Entry) -> Entry:
    return updated(
        original, path=f.path, size=f.size, mtime_ns=f.mtime_ns, sidecar_size=f.sidecar_size,
        sidecar_mtime_ns=f.sidecar_mtime_ns, reason=f"{SAME_CONTENT}{original.path}",
        updated_at=_now(),
    )  # fmt: skip


def _entry(
    f: ArchiveFile,
    sha: str,
    result: dict[str, Any],
    old: Entry | None,
    limits: LimitsState,
    reading: str,
) -> Entry:
    undiagnosed = result["state"] == PROCESSED and result["reason"].startswith(NOT_DIAGNOSED)
    failed = result["state"] == FAILED
    attempts = (old.attempts_with(limits.manifest) if old is not None and failed else 0) + failed
    key = limits.manifest
    if undiagnosed and limits.components is not None:
        key = component_key(limits.components, result.get("component"))
    return Entry(
        path=f.path, sha256=sha, state=result["state"], reason=result["reason"],
        weld_id=result.get("weld_id"), component=result.get("component"),
        machine_id=result.get("machine_id"), started_at=result.get("started_at") or None,
        size=f.size, mtime_ns=f.mtime_ns, sidecar_size=f.sidecar_size,
        sidecar_mtime_ns=f.sidecar_mtime_ns, attempts=attempts, fault=result["fault"],
        updated_at=_now(), limits_sha256=key, read_key=reading,
    )  # fmt: skip


def _id_owners(ledger: Ledger, present: set[str]) -> dict[str, Entry]:
    """Weld id -> the processed entry (of a file still in the archive) that owns it."""
    owners: dict[str, Entry] = {}
    for path in sorted(present):
        e = ledger.get(path)
        if e is not None and e.state == PROCESSED and e.weld_id and e.weld_id not in owners:
            owners[e.weld_id] = e
    return owners


@dataclass
class _Claims:
    """Which file holds each weld id in this run (one weld id, one weld): ``owners``, the
    processed entries of the archive's unchanged files by weld id; ``earlier``, by weld id,
    the processed entries whose file left the archive or changed (the weld's earlier
    contents, whose results a new holder of the id replaces); ``held``, the sha256 of
    every content the archive holds now (results another file still stands for stay)."""

    owners: dict[str, Entry]
    earlier: dict[str, list[Entry]]
    held: set[str]


def _claims(ledger: Ledger, present: set[str], work: Plan) -> _Claims:
    changed = {f.path for f, _, old in work.todo if old is None}  # new or other content
    earlier: dict[str, list[Entry]] = {}
    for e in ledger.entries.values():
        if e.state == PROCESSED and e.weld_id and (e.path not in present or e.path in changed):
            earlier.setdefault(e.weld_id, []).append(e)
    held = {sha for _, sha, _ in work.todo}
    held |= {ledger.entries[p].sha256 for p in present - changed if p in ledger.entries}
    return _Claims(_id_owners(ledger, present - changed), earlier, held)


def _claim_id(entry: Entry, claims: _Claims, state: Path) -> Entry:
    """A processed weld whose id another file (other content) owns is quarantined and its
    results removed: one weld id, one weld, never counted twice. A weld that takes its id
    (a file edited in place, or the other file of its id gone) replaces the results of
    the id's earlier contents that no file of the archive holds any more."""
    if entry.state != PROCESSED or not entry.weld_id:
        return entry
    owner = claims.owners.setdefault(entry.weld_id, entry)
    if owner.sha256 == entry.sha256:
        for e in claims.earlier.pop(entry.weld_id, []):
            if e.sha256 != entry.sha256 and e.sha256 not in claims.held:
                remove_results(state, e.sha256)
        return entry
    remove_results(state, entry.sha256)
    return updated(
        entry, state=QUARANTINED, fault=False,
        reason=(
            f"{DUPLICATE_ID}: weld_id {entry.weld_id!r} is already the weld of "
            f"{owner.path} (other content); give every weld a unique weld_id, or remove the "
            "file that is wrong, or, for one weld exported twice (as Parquet and as CSV, say), "
            "one of the exports (this one is processed the next night once it is the only one)"
        ),
    )  # fmt: skip


def _no_welds() -> Iterator[dict[str, Any]]:
    """The results of a night with nothing to process."""
    yield from ()


@dataclass(frozen=True)
class LimitsState:
    """The run's limits database as the ledger keys it: the sha256 [hex] of its manifest,
    which every change of its limits rewrites, and each component's key in it
    (:func:`~lfwbatch.nightly.ledger.component_keys`); None for a run without limits."""

    manifest: str = ""
    components: dict[str, str] | None = None


@dataclass
class Night:
    """A run prepared by :func:`prepare`: its ledger, the files found and the plan."""

    options: NightlyOptions
    ledger: Ledger
    found: list[ArchiveFile]
    plan: Plan
    summary: RunSummary
    t0: float
    files_gone: bool = False
    limits: LimitsState = field(default_factory=LimitsState)
    read_key: str = ""
    processed: list[Entry] = field(default_factory=list)

    @property
    def todo(self) -> int:
        return len(self.plan.todo)

    @property
    def changed(self) -> bool:
        """Whether the run changed what the state folder holds: a file not taken as
        unchanged (processed, a copy, a retry) or one gone from the archive."""
        return self.files_gone or self.summary.unchanged < len(self.found)


def limits_state(limits: str | Path) -> LimitsState:
    """The :class:`LimitsState` of the database at ``limits``; a folder without a manifest
    is the error ``diagnose`` gives (without loading the database)."""
    manifest = Path(limits) / LIMITS_MANIFEST
    try:
        data = manifest.read_bytes()
    except OSError:
        from lfwbatch.limits.database import no_database

        raise no_database(limits) from None
    try:
        keys = component_keys(json.loads(data))
    except ValueError as exc:
        raise LimitsError(f"limits database {manifest} cannot be read: {exc}") from None
    return LimitsState(hashlib.sha256(data).hexdigest(), keys)


def check_inputs(
    archive: str | Path,
    options: NightlyOptions,
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
) -> LimitsState:
    """The run's inputs checked before anything is written (so bad input leaves no state
    folder behind): the backend, a writable state folder, the archive folder, the machine
    sheet and the limits database; returns :func:`limits_state` (empty without limits)."""
    check_backend(jobs, backend, scheduler)
    if Path(archive).is_file():
        raise LfwError(
            f"{archive} is a file: nightly runs over an archive folder; give the folder that "
            "holds the welds (lfwbatch diagnose takes single files)"
        )
    if not Path(archive).is_dir():
        raise LfwError(f"{archive}: no such archive folder")
    machine_for(options.sim.machine_path)  # a broken sheet is one error, before any work
    limits = limits_state(options.limits) if options.limits else LimitsState()
    state_writable(Path(options.state_dir))  # last: it makes the folder
    return limits


def prepare(
    archive: str | Path, options: NightlyOptions, jobs: int = 1, backend: str = "loky"
) -> Night:
    """Steps 1-2: check the state folder and the sheet, list the archive, plan the work.
    When a file has changed, the ``jobs`` workers of ``backend`` are started first, so that
    they load the chain while this process hashes the archive; their loading the model and
    the limits is then the check that both load (else this process loads them), so that a
    broken model is one error before any weld."""
    t0 = time.perf_counter()
    limits = check_inputs(archive, options, jobs, backend)
    state = Path(options.state_dir)
    summary = RunSummary(started_at=_now(), archive=str(archive))
    ledger = Ledger(state)
    found = list(list_archive(archive, skip=state))
    if not found and ledger.entries:  # an unmounted share, not an archive emptied for good
        raise LfwError(
            f"{archive} holds no weld files, but the ledger in {state} knows "
            f"{len(ledger.entries)}: is the archive mounted? Nothing was changed (to start "
            f"again from an empty archive, remove {state / LEDGER_FILE})"
        )
    reading = read_key(options.sim.read)
    workers = (
        start_workers(jobs, backend, load_worker, (options,))
        if any(_changed(ledger.get(f.path), f) for f in found)
        else None
    )
    try:
        work = plan(ledger, found, summary, limits, reading)
    except BaseException:
        if workers is not None:
            workers(check=False)
        raise
    if workers is not None:
        workers(check=bool(work.todo))
    elif work.todo:  # the model and the limits are loaded only for a night with work
        load_worker(options)
    found = [f for f in found if f.path not in work.vanished]
    summary.files = len(found)
    gone = bool(set(ledger.entries) - {f.path for f in found})
    return Night(
        options, ledger, found, work, summary, t0, gone, limits=limits,
        read_key=reading,
    )  # fmt: skip


def execute(
    night: Night,
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    on_weld: Callable[[dict[str, Any]], None] | None = None,
) -> RunSummary:
    """Steps 3-4: process the planned welds, fold the journal, write ``last_run.json``."""
    state = Path(night.options.state_dir)
    ledger, summary, work = night.ledger, night.summary, night.plan
    remove_temp_files(state, before=time.time())  # left by a killed run
    by_path = {f.path: (f, sha, old) for f, sha, old in work.todo}
    claims = _claims(ledger, {f.path for f in night.found}, work)
    items = [(f.path, sha) for f, sha, _ in work.todo]
    rotate_log(state / LOG_FILE)
    with open(state / LOG_FILE, "a", encoding="utf-8") as log:
        # one stream of welds, no barrier between batches: a worker never waits for the other
        # to finish a slow weld (a fault report); joblib dispatches a few ahead, so what is
        # held in memory does not grow with the archive
        stream = (
            run_parallel(items, process_item, (night.options,), jobs, backend, scheduler, state)
            if items
            else _no_welds()  # nothing to process: no workers, no cluster to reach
        )
        with contextlib.closing(stream) as work_items:  # the workers stop on any exit
            for result in work_items:
                if result.get("write_error"):  # every weld after it would fail alike
                    raise WriteError(
                        f"the nightly run stopped: {result['reason']}. Nothing is lost: "
                        f"free space or fix the permissions under {state}, then run again "
                        "(it goes on where this run stopped)"
                    )
                f, sha, old = by_path[result["path"]]
                entry = _entry(f, sha, result, old, night.limits, night.read_key)
                if entry.state == FAILED and old is not None and old.undiagnosed:
                    remove_results(state, sha)  # a failed weld has no results
                entry = _claim_id(entry, claims, state)
                ledger.record(entry)
                for copy, copy_sha in work.waiting.get(sha, []):  # found in this run
                    summary.copies += 1
                    ledger.record(
                        _copy_entry(copy, copy_sha, entry)
                        if entry.state == PROCESSED
                        else updated(entry, path=copy.path, reason=entry.reason)
                    )
                night.processed.append(entry)
                summary.done[entry.state] += 1
                summary.faults += entry.fault
                summary.not_diagnosed += entry.undiagnosed
                log.write(_log_line(entry, result))
                log.flush()
                if on_weld is not None:
                    on_weld(asdict(entry))
    if night.files_gone:
        _rename_originals(ledger, {f.path for f in night.found})
    ledger.compact(f.path for f in night.found)
    summary.finished_at = _now()
    summary.wall_s = time.perf_counter() - night.t0
    write_json(asdict(summary), state / LAST_RUN_FILE)
    return summary


def rotate_log(log: Path) -> None:
    """Rename ``log`` to ``log.1`` when it holds more than :data:`LOG_MAX_BYTES` [B], after
    shifting ``log.1`` to ``log.2`` ... (``log.5``, :data:`LOG_KEEP`, is overwritten), each by
    one ``os.replace``, so a cron host's log does not grow forever; under the run's lock."""
    try:
        if log.stat().st_size <= LOG_MAX_BYTES:
            return
    except FileNotFoundError:
        return
    for i in range(LOG_KEEP - 1, 0, -1):
        older = log.with_name(f"{log.name}.{i}")
        if older.exists():
            os.replace(older, log.with_name(f"{log.name}.{i + 1}"))
    os.replace(log, log.with_name(f"{log.name}.1"))


def _log_line(entry: Entry, result: dict[str, Any]) -> str:
    """The log's JSON line of a weld: its ledger fields, wall time [s] and CPU seconds per
    stage of its worker (read, simulate, validate, predict, diagnose, report, write)."""
    fields = {
        "time": entry.updated_at, "path": entry.path, "weld_id": entry.weld_id,
        "state": entry.state, "fault": entry.fault, "reason": entry.reason,
        "wall_s": round(result.get("wall_s", 0.0), 3),
        "cpu_s": {k: round(v, 4) for k, v in result.get("cpu_s", {}).items()},
    }  # fmt: skip
    return json.dumps(fields, ensure_ascii=False) + "\n"


def status(state_dir: str | Path) -> dict[str, Any]:
    """The ``nightly --status --json`` document: counts of files, distinct welds processed,
    every file, the last run. A
    folder no run has used is an error (a mistyped ``--state`` is not an empty state)."""
    state = Path(state_dir)
    if not any((state / name).exists() for name in (LEDGER_FILE, JOURNAL_DIR, LAST_RUN_FILE)):
        raise LfwError(
            f"no nightly state at {state}: no run has used it (check the --state path; "
            "`lfwbatch nightly ARCHIVE --state DIR` makes it)"
        )
    ledger = Ledger(state_dir)
    last = state / LAST_RUN_FILE
    return {
        "counts": ledger.counts(),
        "welds": ledger.welds(),
        "files": [
            {"path": e.path, "sha256": e.sha256, "state": e.state, "reason": e.reason}
            for e in sorted(ledger.entries.values(), key=lambda e: e.path)
        ],
        "last_run": json.loads(last.read_text()) if last.exists() else None,
    }


def update_prediction(state_dir: str | Path, options: NightlyOptions) -> dict[str, Any]:
    """Each machine's valve-wear prediction (``lfwbatch predict``'s method and ``--json``
    object) from every weld's flow difference in the state folder; written to
    ``prediction.json``. The table is one row per weld, so this stays small."""
    from lfwbatch.batch.predict import predict_rows, summary_json
    from lfwbatch.predict.machine import PredictSettings
    from lfwbatch.predict.sheet import sheet_limit

    state = Path(state_dir)
    flows = read_table(state, FLOW_TABLE)
    rows = flows.sort("source").to_dicts() if not flows.is_empty() else []
    limit = sheet_limit(machine_for(options.sim.machine_path))
    machines, _ = predict_rows(rows, PredictSettings(), limit_from_sheet=limit)
    doc = summary_json(machines)
    write_json(doc, state / PREDICTION_FILE)
    return doc


def page_inputs(
    state_dir: str | Path,
    drift_days: int = DRIFT_DAYS,
    now: datetime | None = None,
    ledger: Ledger | None = None,
) -> dict[str, Any]:
    """What the morning page shows besides the valve-wear prediction, read from the state
    folder: the ledger (``ledger``, the run's own, or the state folder's), the last run
    and the results tables, as keyword arguments of
    :func:`lfwbatch.report.morning.write_morning_page`, whose template is compiled on the
    way. The prediction changes none of it, so :func:`run_night` reads it while a worker
    makes the prediction. The drift plot's window ends at the latest on the newest calendar
    date anywhere at ``now`` (the run's time, default: now;
    :data:`~lfwbatch.report.morning.LATEST_OFFSET` ahead of UTC), since welds are filed by
    their own local date: a weld made just after local midnight east of UTC is on a date
    UTC has not reached."""
    from urllib.parse import quote

    from lfwbatch.report.morning import TEMPLATE
    from lfwbatch.report.pages import page_names, pages_folder
    from lfwbatch.report.render import environment

    state = Path(state_dir)
    now = (now or datetime.now(UTC)).astimezone(UTC)
    ledger = ledger if ledger is not None else Ledger(state)
    last = state / LAST_RUN_FILE
    run = json.loads(last.read_text()) if last.exists() else {}
    diagnosis = read_table(state, DIAGNOSIS_TABLE)
    faults = (
        diagnosis.filter(pl.col("fault_detected")).sort("started_at", descending=True).to_dicts()
        if not diagnosis.is_empty()
        else []
    )
    for f in faults:  # links to each weld's own page of its fault report (a one-weld report)
        page = pages_folder(f["report"]) / page_names([f["weld_id"]])[0] if f["report"] else None
        f["href"] = quote(Path(os.path.relpath(page, state)).as_posix()) if page else None
    problems = sorted(
        (asdict(e) for e in ledger.entries.values() if e.state != PROCESSED or e.undiagnosed),
        key=lambda e: e["path"],
    )
    window, validation = drift_rows(state, now, drift_days)
    environment().get_template(TEMPLATE)
    return dict(
        run=run, counts=ledger.counts(), faults=faults, problems=problems,
        validation=validation, welds=ledger.welds(),
        diagnosed=not diagnosis.is_empty() and (diagnosis["status"] != "failed").any(),
        now=now, window=window,
    )  # fmt: skip


def write_morning_page(
    state_dir: str | Path,
    drift_days: int = DRIFT_DAYS,
    now: datetime | None = None,
    ledger: Ledger | None = None,
    inputs: dict[str, Any] | None = None,
) -> Path:
    """``STATE/index.html`` from :func:`page_inputs` (``inputs``, or read now with
    ``drift_days``, ``now`` and ``ledger``) and the valve-wear prediction."""
    from lfwbatch.report.morning import write_morning_page as write_page

    state = Path(state_dir)
    if inputs is None:
        inputs = page_inputs(state, drift_days, now, ledger)
    prediction = state / PREDICTION_FILE
    machines = json.loads(prediction.read_text())["machines"] if prediction.exists() else []
    page = write_page(state / PAGE_FILE, **inputs, prediction=machines)
    for stale in (state / "cache").glob("drift-*.json"):  # earlier versions kept the plot here
        stale.unlink(missing_ok=True)
    return page


def drift_rows(
    state: Path, now: datetime, drift_days: int = DRIFT_DAYS
) -> tuple[tuple[date, date] | None, pl.DataFrame]:
    """(window, validation rows from its first day on) of the morning page's drift plot
    at ``now`` (see :func:`write_morning_page`); (None, empty) without validation rows."""
    from lfwbatch.nightly.tables import day_window
    from lfwbatch.report.morning import LATEST_OFFSET

    today = (now.astimezone(UTC) + LATEST_OFFSET).date()
    window = day_window(state, VALIDATION_TABLE, drift_days, today)
    validation = read_table(state, VALIDATION_TABLE, since=window[0]) if window else pl.DataFrame()
    return window, validation


def learn_limits(night: Night, limits: str | Path, jobs: int, backend: str, scheduler: str | None):
    """Add this run's new welds diagnosed healthy to the limits database (screened, as
    ``limits build`` does; the database's own lock keeps other writers out)."""
    from lfwbatch.batch.limits import build_from_archive

    healthy = [
        e.path
        for e in night.processed
        if e.state == PROCESSED and not e.fault and not e.undiagnosed
    ]
    if healthy:
        build_from_archive(
            healthy, limits, night.options.sim, jobs=jobs, backend=backend, scheduler=scheduler
        )
    return healthy


def _no_progress(_total: int) -> AbstractContextManager[Callable[..., None]]:
    return nullcontext(lambda *_args, **_kw: None)


def run_night(
    archive: str | Path,
    options: NightlyOptions,
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    learn: bool = False,
    say: Callable[[str], None] = lambda _msg: None,
    progress: Callable[[int], AbstractContextManager[Callable[..., None]]] = _no_progress,
) -> tuple[RunSummary, Path]:
    """One whole nightly run under the state folder's lock: :func:`prepare`, :func:`execute`,
    with ``learn`` :func:`learn_limits`, then the prediction (when anything changed) and
    the morning page (every run: it says which run it follows), the prediction in a worker
    when the welds started them, the page's tables read meanwhile in a thread of this
    process. Returns the run's summary and the page's path; raises :class:`~lfwbatch.io.lock.LockHeld` when
    another run holds the folder.
    ``progress(n)`` gives the context of the n welds' progress, whose value is called once
    per weld (with its ledger entry)."""
    from lfwbatch.io.lock import folder_lock

    check_inputs(archive, options, jobs, backend, scheduler)  # before the lock makes DIR
    state = Path(options.state_dir)
    with folder_lock(state, what=f"the nightly state folder {state}"):
        with stop_on_signals():  # SIGTERM while the workers start: they are stopped too
            night = prepare(archive, options, jobs, backend)
        say(f"{night.summary.files} files in the archive, {night.todo} to process")
        with progress(night.todo) as advance:
            summary = execute(night, jobs, backend, scheduler, on_weld=advance)
        if learn and options.limits:
            say("learning limits from the new healthy welds")
            learn_limits(night, options.limits, jobs, backend, scheduler)
        now = datetime.now(UTC)
        with ThreadPoolExecutor(1) as reader:  # the page's tables, read beside the prediction
            inputs = reader.submit(page_inputs, state, now=now, ledger=night.ledger)
            if night.changed or not (state / PREDICTION_FILE).exists():
                say("updating the valve-wear prediction")
                if night.todo and jobs != 1 and backend == "loky":  # in an idle worker
                    predicted = run_parallel(
                        [str(state)], update_prediction, (options,), jobs, out_root=state
                    )
                    for _ in predicted:
                        pass
                else:  # no workers of this machine (none started, threads, a cluster's)
                    update_prediction(state, options)
            say("writing the morning page")  # every night: it names the run it follows
            page = write_morning_page(state, inputs=inputs.result())
    return summary, page
