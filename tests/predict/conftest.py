"""A small archive for the ``predict`` command: two machines of welds made by the test weld
factory (not simulated), one whose valve B spool drifts away from valve A's, one steady,
and one weld without valve B's spool position."""

from __future__ import annotations

import dataclasses
import json
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from lfwbatch.io.recording import write_weld
from tests.cli.conftest import invoke as cli_invoke
from tests.weldfactory import Cycle, make_weld

SHORT = Cycle(0.2, 0.3, 0.3, 0.3, 0.2, 0.3)
WEAR_WELDS, STEADY_WELDS = 60, 40
START = datetime(2024, 3, 4, 7, 0, tzinfo=UTC)


def _weld(machine_id: str, i: int, drift: float):
    w = make_weld(weld_id=f"{machine_id}-{i:03d}", cycle=SHORT, seed=i, component="blisk-a")
    at = START + timedelta(hours=i)
    md = dict(w.metadata, machine_id=machine_id, started_at=at.isoformat(),
              blisk_serial=f"{machine_id}-B{i // 12}", blade_index=i % 12)  # fmt: skip
    channels = dict(w.channels, valve_b_spool_m=w["valve_b_spool_m"] * (1.0 + drift))
    return dataclasses.replace(w, metadata=md, channels=channels)


@pytest.fixture(scope="session")
def archive(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("predict-archive")
    for i in range(WEAR_WELDS):
        drift = 0.0 if i < 24 else 0.004 * (i - 24)  # valve B opens 0.4 % more per weld
        write_weld(_weld("M-WEAR", i, drift), root / f"wear-{i:03d}.parquet")
    for i in range(STEADY_WELDS):
        write_weld(_weld("M-STEADY", i, 0.0), root / f"steady-{i:03d}.parquet")
    # a weld without valve_b_spool_m (written by hand: write_weld refuses it)
    w = _weld("M-WEAR", WEAR_WELDS, 0.0)
    cols = {"time_s": w.time_s, **{k: v for k, v in w.channels.items() if k != "valve_b_spool_m"}}
    table = pa.table(cols).replace_schema_metadata({b"lfw": json.dumps(w.metadata).encode()})
    pq.write_table(table, root / "no-spool.parquet")
    return root


@pytest.fixture(name="invoke")
def invoke_fixture():
    return cli_invoke


@pytest.fixture(scope="session")
def predicted(archive, tmp_path_factory):
    """(exit code, stdout, stderr, out dir) of ``predict --json`` over the archive."""
    out = tmp_path_factory.mktemp("predict-out")
    code, stdout, stderr = cli_invoke(
        ["predict", archive, "--out", out, "--baseline-welds", "24", "--json", "--jobs", "2"]
    )
    return code, stdout, stderr, out


def drift_values() -> np.ndarray:
    return np.array([0.0 if i < 24 else 0.004 * (i - 24) for i in range(WEAR_WELDS)])
