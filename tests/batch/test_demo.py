"""`lfwbatch demo`: the whole chain on a small synthetic archive, end to end."""

from __future__ import annotations

import json

from lfwbatch.batch.demo import FAULT_CASES, DemoPlan, run_demo


def test_demo_runs_the_whole_chain_and_writes_every_output(tmp_path):
    plan = DemoPlan(n_train=8, n_held_out=1, n_per_component=1, n_wear=2, quick=True)
    result = run_demo(tmp_path, plan, jobs=2)
    assert result.files_checked == 8 + 1 + len(FAULT_CASES) + 2 + 4  # + wear + 4 components
    assert result.files_with_problems == 0
    for name in ("validation/validation.html", "validation/validation.parquet",
                 "limits/manifest.json", "diagnosis.html", "diagnosis.jsonl",
                 "demo_summary.json", "nightly/index.html", "nightly/ledger.parquet"):  # fmt: skip
        assert (tmp_path / name).exists(), name
    records = [json.loads(line) for line in (tmp_path / "diagnosis.jsonl").read_text().splitlines()]
    assert len(records) == 1 + len(FAULT_CASES) + 2
    assert {o["set"] for o in result.outcomes} == {"held-out", "wear-trend", *FAULT_CASES}
    assert result.validation_summary["welds"] == 8 + 4  # every component validated
    # every thesis fault is at least detected (isolation accuracy is the benchmark's job)
    for o in result.outcomes:
        if o["set"] != "wear-trend":
            assert (o["status"] == "fault") == (o["truth"] is not None), o
    # the nightly run over the whole archive: every file ends in the ledger, nothing lost;
    # the welds of components without limits are processed but not diagnosed
    night = result.nightly
    assert night["files"] == result.files_checked
    assert night["done"] == {"processed": result.files_checked, "quarantined": 0, "failed": 0}
    assert night["not_diagnosed"] == 4  # one weld of each other component
    assert night["faults"] >= len(FAULT_CASES)
    assert result.calibration is None and result.discovery is None  # quick
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert summary["nightly"]["page"] == night["page"]
