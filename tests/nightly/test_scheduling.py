"""The pipelines a site schedules: `pipelines/nightly.sh` from cron, and the run on dask."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.nightly.run import execute, prepare, status
from lfwbatch.nightly.weld import NightlyOptions
from tests.modelwelds import write_model_welds

ROOT = Path(__file__).resolve().parents[2]


def test_the_cron_script_runs_logs_and_passes_the_exit_code_on(tmp_path):
    write_model_welds(tmp_path / "archive", 2, seed=21)
    env = dict(
        os.environ, PYTHONPATH=str(ROOT), LFW_ENV=str(tmp_path / "none.env"),
        LFW_ARCHIVE=str(tmp_path / "archive"), LFW_STATE=str(tmp_path / "state"),
        LFW_COMMAND=f"{sys.executable} -m lfwbatch.cli", LFW_JOBS="1",
    )  # fmt: skip
    script = ROOT / "pipelines" / "nightly.sh"
    done = subprocess.run(["bash", str(script)], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    (log,) = (tmp_path / "state" / "logs").glob("nightly-*.log")
    text = log.read_text()
    assert '"processed": 2' in text and text.rstrip().endswith("exit 0")
    assert status(tmp_path / "state")["counts"]["processed"] == 2
    env["LFW_STATE"] = str(tmp_path / "a_file" / "state")
    (tmp_path / "a_file").write_text("")
    env["LFW_LOG_DIR"] = str(tmp_path / "logs")
    failed = subprocess.run(["bash", str(script)], env=env, capture_output=True, text=True)
    assert failed.returncode == 2 and "failed with exit 2" in failed.stderr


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
