"""Isolation on the synthetic plant: short synthetic welds through the whole chain.

Limits from 20 fault-free blisk-a welds of ``lfwbatch synth`` (half-length phases,
``duration_scale=0.5``), then the diagnosis of held-out fault-free welds and of one weld of
each thesis fault at its default magnitude (FC3 also at half of it, its first appearance).
The plant is richer than the model (docs/synth.md), so this checks the signatures on
recordings the model does not reproduce, not on injected residual patterns. The full
figures are measured by ``benchmarks/fdi.py`` (docs/fdi-benchmark.md).
"""

from __future__ import annotations

import json

import pytest

from lfwbatch.batch.diagnose import DiagnoseOptions, diagnose_file
from lfwbatch.batch.limits import build_from_archive
from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.synth.archive import synthesize

SHORT = {"component": "blisk-a", "duration_scale": 0.5}
#: (archive, case, magnitude) of the faulty welds: the same weld (seed) with each fault.
FAULTS = [("fc1", "fc1", 1.0), ("fc2", "fc2", 1.0), ("fc3", "fc3", 1.0),
          ("fc3-half", "fc3", 0.5), ("fc4", "fc4", 1.0)]  # fmt: skip
DELAY_S = 0.05  # issue 6: detection within 50 ms of the truth's onset (FC1, FC2, FC3)
EARLY_S = 0.015  # the zero-phase spike filter answers a step up to ~10 ms before it


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    """Limits database from 20 fault-free welds, and the diagnosis records of the others.

    20 as in the benchmark: from 10, the servo drive's limit in the settled forging hold
    (where the recorded drive is quantised to zero) and at the recording's end is too
    tight, and 2 of 30 held-out welds tripped there (docs/fdi-benchmark.md)."""
    root = tmp_path_factory.mktemp("synth-fdi")
    train = synthesize(root / "train", "nominal", n=20, seed=1, **SHORT)
    built = build_from_archive([w.weld_path for w in train.welds], root / "db", SimulateOptions())
    options = DiagnoseOptions(limits=str(root / "db"), sim=SimulateOptions())
    held = synthesize(root / "held", "nominal", n=3, seed=2, **SHORT)
    healthy = [diagnose_file(str(w.weld_path), options)["record"] for w in held.welds]
    faulty = {}
    for name, case, magnitude in FAULTS:
        (w,) = synthesize(root / name, case, n=1, seed=3, magnitude=magnitude, **SHORT).welds
        truth = json.loads(w.truth_path.read_text())
        faulty[name] = (diagnose_file(str(w.weld_path), options)["record"], truth)
    return built.reports[0], healthy, faulty


def test_fault_free_welds_are_accepted_and_held_out_ones_are_healthy(archive):
    report, healthy, _ = archive
    assert report.screened_out == [] and report.n_welds == 20
    for rec in healthy:
        assert rec["error"] is None
        assert rec["status"] == "healthy", (rec["weld_id"], rec["tripped"], rec["diagnosis"])
        assert rec["tripped"] == [] and rec["candidates"] == []


@pytest.mark.parametrize(("name", "case", "magnitude"), FAULTS)
def test_each_thesis_fault_is_isolated_on_the_synthetic_plant(archive, name, case, magnitude):
    _, _, faulty = archive
    rec, truth = faulty[name]
    scores = {c["fault_case"]: c["score"] for c in rec["candidates"]}
    assert rec["status"] == "fault" and rec["fault_case"] == case, (rec["diagnosis"], scores)
    best, runner_up = rec["candidates"][:2]
    assert best["score"] >= 0.6  # LimitSettings().min_score
    assert runner_up["score"] <= best["score"] - 0.1  # clearly ahead (observed 0.18-0.29)
    if case == "fc4":
        assert rec["spike"]


@pytest.mark.parametrize("name", ["fc1", "fc2", "fc3", "fc3-half", "fc4"])
def test_faults_are_found_at_their_onset(archive, name):
    """First trip within 50 ms of the truth's onset (FC3: its first burst; FC4: its first
    spike, the weld of its first spike is flagged). FC2's worn valves act from t = 0."""
    _, _, faulty = archive
    rec, truth = faulty[name]
    (fault,) = truth["faults"]
    params = fault["parameters"]
    if "bursts_s" in params:
        onset = params["bursts_s"][0][0]
    elif "spikes" in params:
        onset = params["spikes"][0]["time_s"]
    else:
        onset = fault["onset_s"]
    first = min(rec["first_trip_s"].values())
    assert -EARLY_S <= first - onset <= DELAY_S, (first, onset)
