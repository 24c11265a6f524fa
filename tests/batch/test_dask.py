"""`--backend dask`: the same batch on a dask.distributed cluster gives the same results."""

from __future__ import annotations

import pyarrow.parquet as pq
import pytest

from lfwbatch.batch.simulate import SimulateOptions, simulate_batch
from tests.modelwelds import write_model_welds

distributed = pytest.importorskip("dask.distributed")


def test_dask_backend_matches_local_run(tmp_path):
    files = write_model_welds(tmp_path / "welds", 2, seed=5)
    local = simulate_batch(files, tmp_path / "local", SimulateOptions())
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        remote = simulate_batch(
            files, tmp_path / "dask", SimulateOptions(), backend="dask",
            scheduler=cluster.scheduler_address,
        )  # fmt: skip
    assert remote["status"].to_list() == local["status"].to_list() == ["ok", "ok"]
    for a, b in zip(local["model_file"], remote["model_file"], strict=True):
        assert pq.read_table(a).equals(pq.read_table(b))
