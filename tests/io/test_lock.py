"""The folder lock: atomic, exclusive across real processes, stale when its owner died
(its pid dead, or given to a process that started after the lock was taken)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest

from lfwbatch.io.lock import LOCK_FILE, LockHeld, folder_lock, process_started, read_owner

ROOT = Path(__file__).resolve().parents[2]


def _python(code: str, *args: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code), *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip


HOLDER = """
    import sys, time
    from lfwbatch.io.lock import folder_lock
    with folder_lock(sys.argv[1]):
        print("held", flush=True)
        time.sleep(60)
"""


def test_the_lock_file_names_its_owner_and_goes_when_released(tmp_path):
    with folder_lock(tmp_path / "db") as me:
        owner = read_owner(tmp_path / "db" / LOCK_FILE)
        assert owner == me and owner.pid == os.getpid() and owner.host == socket.gethostname()
        doc = json.loads((tmp_path / "db" / LOCK_FILE).read_text())
        assert set(doc) == {"pid", "host", "started_at", "command"}
        with (
            pytest.raises(LockHeld, match=rf"is locked by pid {os.getpid()} on "),
            folder_lock(tmp_path / "db"),
        ):
            pass
    assert not (tmp_path / "db" / LOCK_FILE).exists()
    assert [p.name for p in (tmp_path / "db").iterdir()] == []  # no temporary left


def test_a_live_owner_in_another_process_holds_and_a_killed_one_is_stale(tmp_path):
    holder = _python(HOLDER, str(tmp_path))
    try:
        assert holder.stdout.readline().strip() == "held"
        t0 = time.monotonic()
        with (
            pytest.raises(LockHeld, match=rf"locked by pid {holder.pid} on .* one writer"),
            folder_lock(tmp_path, wait_s=0.5),
        ):
            pass
        assert time.monotonic() - t0 >= 0.5  # it waited
        holder.send_signal(signal.SIGKILL)  # killed: the lock file stays behind
        holder.wait()
        assert (tmp_path / LOCK_FILE).exists()
        with folder_lock(tmp_path) as me:  # its owner is dead: stale, broken
            assert read_owner(tmp_path / LOCK_FILE) == me
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()
        holder.stderr.close()


def test_a_lock_of_another_host_is_never_broken(tmp_path):
    (tmp_path / LOCK_FILE).write_text(
        json.dumps({"pid": 1, "host": "elsewhere", "started_at": "2026-01-01T00:00:00+00:00"})
    )
    with (
        pytest.raises(LockHeld, match=f"pid 1 on elsewhere.*remove {tmp_path / LOCK_FILE}"),
        folder_lock(tmp_path),
    ):
        pass


def _write_lock(folder: Path, pid: int, started_at: str) -> Path:
    lock = folder / LOCK_FILE
    doc = {"pid": pid, "host": socket.gethostname(), "started_at": started_at, "command": "x"}
    lock.write_text(json.dumps(doc))
    return lock


needs_proc = pytest.mark.skipif(not Path("/proc/stat").exists(), reason="needs Linux /proc")


@needs_proc
def test_a_process_start_time_comes_from_proc():
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        assert abs(process_started(child.pid) - time.time()) < 3
    finally:
        child.kill()
        child.wait()
    assert process_started(child.pid) is None  # gone


@needs_proc
def test_a_lock_whose_pid_went_to_a_later_process_is_stale(tmp_path):
    # the lock's owner died in a crash an hour ago and its pid is now another live process
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        an_hour_ago = datetime.now(UTC) - timedelta(hours=1)
        _write_lock(tmp_path, child.pid, an_hour_ago.isoformat(timespec="seconds"))
        with folder_lock(tmp_path) as me:
            assert read_owner(tmp_path / LOCK_FILE) == me
    finally:
        child.kill()
        child.wait()


def test_a_live_owner_that_started_before_its_lock_holds(tmp_path):
    # this process started before now: the lock is its own, taken now (Linux or not)
    _write_lock(tmp_path, os.getpid(), datetime.now(UTC).isoformat(timespec="seconds"))
    with pytest.raises(LockHeld, match=f"pid {os.getpid()} on "), folder_lock(tmp_path):
        pass
    _write_lock(tmp_path, os.getpid(), "")  # no readable start time: a live pid holds
    with pytest.raises(LockHeld), folder_lock(tmp_path):
        pass


WRITER = """
    import sys, time
    from lfwbatch.io.lock import folder_lock
    with folder_lock(sys.argv[1], wait_s=30):
        with open(sys.argv[2], "a") as log:
            log.write("in\\n"); log.flush(); time.sleep(0.15); log.write("out\\n")
"""


def test_concurrent_processes_take_turns(tmp_path):
    log = tmp_path / "log.txt"
    procs = [_python(WRITER, str(tmp_path / "db"), str(log)) for _ in range(4)]
    for p in procs:
        _, err = p.communicate(timeout=60)
        assert p.returncode == 0, err
    assert log.read_text().split() == ["in", "out"] * 4  # never two inside at once
