"""SIGTERM and SIGINT stop `simulate --jobs 2` with its loky workers, and no run leaves
temporary files behind (real processes, killed for real)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lfwbatch.io.store import remove_temp_files
from tests.modelwelds import write_model_welds

ROOT = Path(__file__).resolve().parents[2]


def _children(pid: int) -> dict[int, str]:
    """{pid: command line} of the live children of ``pid``."""
    out = {}
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            stat = (proc / "stat").read_text().rsplit(")", 1)[1].split()
            if int(stat[1]) == pid and stat[0] != "Z":
                out[int(proc.name)] = (proc / "cmdline").read_text().replace("\0", " ")
        except (OSError, IndexError):
            continue
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return stat[0] != "Z"


def test_only_dead_writers_temp_files_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    stale = tmp_path / "a" / f".w.parquet.tmp-{int(dead.stdout)}-1"
    live = tmp_path / f".w.parquet.tmp-{os.getpid()}-1"  # being written by a live process
    other = tmp_path / ".w.parquet.tmp-notapid-1"  # not the store's name pattern
    for p in (stale, live, other):
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"half")
    assert remove_temp_files(tmp_path, before=time.time() - 3600) == []  # too recent
    assert remove_temp_files(tmp_path) == [stale]
    assert live.exists() and other.exists()


@pytest.fixture(scope="module")
def welds(tmp_path_factory):
    folder = tmp_path_factory.mktemp("signals") / "welds"
    write_model_welds(folder, 8, seed=7)
    return folder


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["TERM", "INT"])
def test_a_signal_stops_the_workers_and_leaves_no_temp_files(welds, tmp_path, signum):
    out = tmp_path / "out"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    stale = out / "model" / f".old.parquet.tmp-{int(dead.stdout)}-7"  # a killed run's
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"half-written")
    os.utime(stale, (time.time() - 60, time.time() - 60))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.Popen(
        [sys.executable, "-m", "lfwbatch.cli", "simulate", welds, "--out", out, "--jobs", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        workers: dict[int, str] = {}
        while len(workers) < 2 and time.monotonic() < deadline and run.poll() is None:
            workers = {p: c for p, c in _children(run.pid).items() if "LokyProcess" in c}
            time.sleep(0.05)
        assert len(workers) == 2, "the loky workers never started"
        assert not stale.exists()  # removed when the run started
        run.send_signal(signum)
        _, stderr = run.communicate(timeout=60)
    finally:
        run.kill()
    assert run.returncode == 128 + signum, stderr
    assert f"interrupted: stopped by {signal.Signals(signum).name}" in stderr
    assert "Traceback" not in stderr
    deadline = time.monotonic() + 5
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(p) for p in workers), "loky workers outlived the run"
    written = sorted(out.rglob("*.parquet"))
    time.sleep(1.0)
    assert sorted(out.rglob("*.parquet")) == written  # nothing written after the run ended
    assert [p for p in out.rglob(".*") if ".tmp-" in p.name] == []
