"""An exclusive lock on a folder, for writers of shared state (limits databases, the
nightly run).

The lock is a file ``.lfwbatch.lock`` in the folder, created atomically (written under a
temporary name, then hard-linked to the lock name, which fails when it exists), holding its
owner as JSON: ``{"pid", "host", "started_at", "command"}``. It is removed when the
``with`` block ends, however it ends. A lock of this host is stale, and is broken, when its
owner pid is dead (its owner was killed) or belongs to a process that started after the lock
was taken (its owner died in a crash or a reboot and the pid went to another process; known
from ``/proc``, so on Linux only). A lock held by a live owner, or by another host, raises
:class:`LockHeld` naming the owner, after waiting up to ``wait_s`` for it.

Breaking a stale lock renames it away first, so of two processes that find the same stale
lock only one breaks it; the other then finds the new owner's lock.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from lfwbatch.errors import LfwError

LOCK_FILE = ".lfwbatch.lock"
#: Seconds between two looks at a held lock while waiting.
POLL_S = 0.2
#: Seconds a lock's pid may seem to have started after the lock's ``started_at`` and still
#: be its owner: both times are whole seconds (``started_at``, the boot time in /proc/stat).
START_TOLERANCE_S = 5.0


class LockHeld(LfwError):
    """The folder is locked by another live process (the message names it)."""


@dataclass(frozen=True)
class LockOwner:
    """Who holds a lock: process id, host name, start time (ISO 8601 UTC), command line."""

    pid: int
    host: str
    started_at: str
    command: str = ""

    def describe(self) -> str:
        what = f" ({self.command})" if self.command else ""
        return f"pid {self.pid} on {self.host} since {self.started_at}{what}"


def pid_alive(pid: int) -> bool:
    """True when a process ``pid`` exists on this host (a zombie counts as dead)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    with contextlib.suppress(OSError):
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat.rsplit(")", 1)[-1].split()[0] != "Z"
    return True


def process_started(pid: int) -> float | None:
    """When process ``pid`` of this host started [s, epoch], from ``/proc``; None where it
    cannot be read (no such process, or no ``/proc``)."""
    try:
        after_name = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[-1].split()
        ticks = int(after_name[19])  # field 22, starttime: clock ticks after boot
        boot = next(
            int(line.split()[1])
            for line in Path("/proc/stat").read_text().splitlines()
            if line.startswith("btime ")
        )
        return boot + ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, StopIteration):
        return None


def pid_reused(owner: LockOwner) -> bool:
    """True when the process now under ``owner.pid`` started after the lock was taken, so
    it is not the owner (False when either time is unknown)."""
    started = process_started(owner.pid)
    try:
        taken = datetime.fromisoformat(owner.started_at).timestamp()
    except ValueError:
        return False
    return started is not None and started > taken + START_TOLERANCE_S


def read_owner(lock: Path) -> LockOwner | None:
    """The owner recorded in ``lock``, or None when it holds no readable owner."""
    try:
        doc: Any = json.loads(lock.read_text(encoding="utf-8"))
        return LockOwner(
            int(doc["pid"]), str(doc["host"]), str(doc["started_at"]), str(doc.get("command", ""))
        )
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _stale(owner: LockOwner | None) -> bool:
    if owner is None:
        return True  # never written by this module (links appear with their content)
    if owner.host != socket.gethostname():
        return False
    return not pid_alive(owner.pid) or pid_reused(owner)


def _try_take(lock: Path, me: LockOwner) -> bool:
    tmp = lock.with_name(f"{lock.name}.{me.pid}.tmp")
    tmp.write_text(json.dumps(me.__dict__), encoding="utf-8")
    try:
        os.link(tmp, lock)
        return True
    except FileExistsError:
        return False
    finally:
        tmp.unlink(missing_ok=True)


def _break(lock: Path, seen: LockOwner | None) -> None:
    """Take a stale lock away, unless someone replaced it since it was read."""
    aside = lock.with_name(f"{lock.name}.stale-{os.getpid()}")
    try:
        os.replace(lock, aside)
    except FileNotFoundError:
        return
    if read_owner(aside) != seen:  # a new owner came in between: give it back
        with contextlib.suppress(FileExistsError):
            os.link(aside, lock)
    aside.unlink(missing_ok=True)


@contextlib.contextmanager
def folder_lock(folder: str | Path, wait_s: float = 0.0, what: str = "") -> Iterator[LockOwner]:
    """Hold the lock of ``folder`` (created if missing) for the ``with`` block.

    ``wait_s`` [s]: how long to wait for a live owner before raising :class:`LockHeld`;
    ``what`` names the locked thing in the message (default: the folder).
    """
    path = Path(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LfwError(f"cannot create folder {path}: {exc.strerror}") from None
    lock = path / LOCK_FILE
    me = LockOwner(
        os.getpid(),
        socket.gethostname(),
        datetime.now(UTC).isoformat(timespec="seconds"),
        " ".join(["lfwbatch", *sys.argv[1:]])[:200] if sys.argv else "",
    )
    deadline = time.monotonic() + max(0.0, wait_s)
    while not _try_take(lock, me):
        owner = read_owner(lock)
        if _stale(owner):
            _break(lock, owner)
            continue
        if time.monotonic() >= deadline:
            held_by = owner.describe() if owner else "another process"
            raise LockHeld(
                f"{what or path} is locked by {held_by}: one writer at a time. Wait for it "
                f"to finish and run again; if that process is gone (another host, or it was "
                f"killed there), remove {lock}"
            )
        time.sleep(POLL_S)
    try:
        yield me
    finally:
        if read_owner(lock) == me:
            lock.unlink(missing_ok=True)
