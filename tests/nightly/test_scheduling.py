"""The pipelines a site schedules: `pipelines/nightly.sh` from cron, and the run on dask."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.nightly.run import execute, prepare, status
from lfwbatch.nightly.weld import NightlyOptions
from tests.modelwelds import write_model_welds

ROOT = Path(__file__).resolve().parents[2]


SCRIPT = ROOT / "pipelines" / "nightly.sh"
#: A stand-in for lfwbatch: shows the cache folder it was given, says FAKE_MESSAGE on stderr
#: as lfwbatch does, and exits FAKE_EXIT.
FAKE_LFWBATCH = """
echo "cache: $XDG_CACHE_HOME"
echo "error: an earlier message" >&2
echo "$FAKE_MESSAGE" >&2
echo '{"error": "in the JSON too", "exit_code": 2}'
exit "$FAKE_EXIT"
"""


def _cron_env(tmp_path: Path, **settings: str) -> dict:
    """The environment of a cron run: no LFW_ setting but ``settings``."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("LFW_")}
    return {**env, "PYTHONPATH": str(ROOT), "LFW_ENV": str(tmp_path / "none.env"), **settings}


def _cron(env: dict) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(SCRIPT)], env=env, capture_output=True, text=True)


def test_the_cron_script_runs_logs_and_passes_the_exit_code_on(tmp_path):
    write_model_welds(tmp_path / "archive", 2, seed=21)
    env = _cron_env(
        tmp_path, LFW_ARCHIVE=str(tmp_path / "archive"), LFW_STATE=str(tmp_path / "state"),
        LFW_COMMAND=f"{sys.executable} -m lfwbatch.cli", LFW_JOBS="1",
        # the compiled model of the tests' own runs, so that nothing compiles again
        LFW_CACHE_DIR=os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache"),
    )  # fmt: skip
    done = _cron(env)
    assert done.returncode == 0, done.stderr
    (log,) = (tmp_path / "state" / "logs").glob("nightly-*.log")
    text = log.read_text()
    assert '"processed": 2' in text and text.rstrip().endswith("exit 0")
    assert status(tmp_path / "state")["counts"]["processed"] == 2
    env["LFW_STATE"] = str(tmp_path / "a_file" / "state")
    (tmp_path / "a_file").write_text("")
    env["LFW_LOG_DIR"] = str(tmp_path / "logs")
    failed = _cron(env)
    assert failed.returncode == 2, failed.stderr
    assert "failed with exit 2: cannot create the state folder " in failed.stderr  # why
    assert str(tmp_path / "logs") in failed.stderr  # and where the log is


def test_the_cron_mail_says_why_and_the_cache_outlives_home(tmp_path):
    (tmp_path / "fake.sh").write_text(FAKE_LFWBATCH)
    state = tmp_path / "state"
    env = _cron_env(
        tmp_path, LFW_ARCHIVE=str(tmp_path), LFW_STATE=str(state),
        LFW_COMMAND=f"bash {tmp_path / 'fake.sh'}", HOME=str(tmp_path / "no-home"),
        FAKE_EXIT="2", FAKE_MESSAGE="error: the limits database db has no manifest.json: build it",
    )  # fmt: skip
    done = _cron(env)
    (log,) = (state / "logs").glob("nightly-*.log")
    assert done.returncode == 2
    assert done.stderr == (
        "lfwbatch nightly failed with exit 2: the limits database db has no manifest.json: "
        f"build it; see {log}\n"
    )
    assert f"cache: {state / 'cache'}\n" in log.read_text() and (state / "cache").is_dir()
    # a second run that day: its own message, not the first run's
    env.update(FAKE_EXIT="75", FAKE_MESSAGE="nightly: the state folder is locked by pid 9 ...")
    env["LFW_CACHE_DIR"] = str(tmp_path / "cache")
    held = _cron(env)
    assert held.returncode == 75 and "no manifest" not in held.stderr
    assert "another run still holds" in held.stderr
    assert ": the state folder is locked by pid 9" in held.stderr
    assert log.read_text().count("cache: ") == 2  # one day's log, both runs
    assert f"cache: {tmp_path / 'cache'}\n" in log.read_text()  # LFW_CACHE_DIR as given


def test_the_cron_script_names_a_missing_setting_with_exit_2(tmp_path):
    env = _cron_env(tmp_path, LFW_STATE=str(tmp_path / "state"))
    unset = _cron(env)
    assert unset.returncode == 2 and "set LFW_ARCHIVE to the weld archive folder" in unset.stderr
    assert str(tmp_path / "none.env") in unset.stderr
    dask = _cron({**env, "LFW_ARCHIVE": str(tmp_path), "LFW_BACKEND": "dask"})
    assert dask.returncode == 2 and "set LFW_SCHEDULER" in dask.stderr
    assert not (tmp_path / "state").exists()  # checked before any folder is made


def test_the_dask_example_gives_its_workers_the_cron_runs_model_cache():
    """The workers compile the model and nightly.sh does not start them: the example's
    ``dask worker`` command sets XDG_CACHE_HOME to nightly.sh's default cache folder
    (before, nothing: each worker compiled under its own HOME, or at every start)."""
    header = (ROOT / "pipelines" / "nightly-dask.sh").read_text()
    worker = re.search(r"on each worker host:(.*?)dask worker", header, re.S)
    assert worker is not None and "XDG_CACHE_HOME=/var/lib/lfwbatch/state/cache" in worker[1]
    # and the heap settings lfwbatch gives its own workers
    from lfwbatch.batch.heap import MMAP_THRESHOLD, TRIM_THRESHOLD

    assert f"MALLOC_MMAP_THRESHOLD_={MMAP_THRESHOLD}" in worker[1]
    assert f"MALLOC_TRIM_THRESHOLD_={TRIM_THRESHOLD}" in worker[1]
    script = SCRIPT.read_text()
    assert "state=${LFW_STATE:-/var/lib/lfwbatch/state}" in script
    assert "export XDG_CACHE_HOME=${LFW_CACHE_DIR:-$state/cache}" in script


def test_a_dask_cluster_gives_the_results_of_a_local_run(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    write_model_welds(tmp_path / "archive", 2, seed=22)

    def run(state: Path, **backend) -> dict:
        options = NightlyOptions(str(state), SimulateOptions())
        execute(prepare(tmp_path / "archive", options), **backend)
        return status(state)

    local = run(tmp_path / "local")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        remote = run(tmp_path / "dask", backend="dask", scheduler=cluster.scheduler_address)
    assert local["counts"] == remote["counts"] == {"processed": 2, "quarantined": 0, "failed": 0}
    key = [(Path(f["path"]).name, f["sha256"], f["state"]) for f in local["files"]]
    assert key == [(Path(f["path"]).name, f["sha256"], f["state"]) for f in remote["files"]]
    for table in ("validation",):
        a = sorted((tmp_path / "local" / "results" / table).rglob("*.parquet"))
        b = sorted((tmp_path / "dask" / "results" / table).rglob("*.parquet"))
        assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
