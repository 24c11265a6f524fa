"""The whole chain on a synthetic archive the tool makes itself (``lfwbatch demo``).

1. ``synth``: fault-free welds of one component to learn from, held-out fault-free welds,
   and one weld of each thesis fault (FC1-FC4), each set with its truth kept apart;
2. ``check`` every weld against the data contract;
3. ``validate`` the model on the fault-free welds (Parquet + HTML report);
4. ``limits build`` from the fault-free welds;
5. ``diagnose`` the held-out and faulty welds (JSON Lines + HTML fault report);
6. compare each diagnosis with the truth the plant recorded (the tool itself never reads it).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lfwbatch.io.check import check_paths
from lfwbatch.io.recording import find_weld_files
from lfwbatch.io.store import atomic_write_text, write_json
from lfwbatch.machine import load_machine
from lfwbatch.pipelines.diagnose import DiagnoseOptions, diagnose_batch
from lfwbatch.pipelines.limits import build_from_archive
from lfwbatch.pipelines.simulate import SimulateOptions
from lfwbatch.pipelines.validate import validate_archive
from lfwbatch.report.diagnosis import write_diagnosis_report
from lfwbatch.synth.archive import synthesize

FAULT_CASES: tuple[str, ...] = ("fc1", "fc2", "fc3", "fc4")


@dataclass(frozen=True)
class DemoPlan:
    """How big the demo archive is (the defaults take about a minute on two cores)."""

    component: str = "blisk-a"
    n_train: int = 10
    n_held_out: int = 3
    seed: int = 2026


@dataclass(frozen=True)
class DemoResult:
    out_dir: Path
    files_checked: int
    files_with_problems: int
    validation_summary: dict[str, Any]
    limits_welds: int
    screened_out: list[tuple[str, str]]
    outcomes: list[dict[str, Any]]  # per diagnosed weld: truth vs diagnosis

    @property
    def correct(self) -> int:
        return sum(1 for o in self.outcomes if o["correct"])


def truth_case(truth_dir: Path, weld_path: Path) -> str | None:
    """The fault the plant put into a weld (None: fault-free), from its truth file."""
    truth = json.loads((truth_dir / f"{weld_path.stem}.json").read_text("utf-8"))
    faults = truth.get("faults") or []
    return faults[0]["name"] if faults else None


def run_demo(
    out_dir: str | Path,
    plan: DemoPlan = DemoPlan(),
    jobs: int = 1,
    say: Callable[[str], None] = lambda _msg: None,
) -> DemoResult:
    """Run the whole chain into ``out_dir``; ``say`` receives one line per step."""
    out = Path(out_dir)
    machine = load_machine()
    archive = out / "archive"
    sets = {"train": ("nominal", plan.n_train), "held-out": ("nominal", plan.n_held_out)}
    sets.update({case: (case, 1) for case in FAULT_CASES})
    for i, (name, (case, n)) in enumerate(sets.items()):
        say(f"synth: {n} {case} weld(s) of {plan.component} -> {archive / name}")
        synthesize(
            archive / name, case, machine, n=n, seed=plan.seed + i, component=plan.component,
            jobs=jobs,
        )  # fmt: skip
    welds = find_weld_files([archive / name / "welds" for name in sets])
    reports = check_paths(welds, machine=machine)
    bad = [r for r in reports if not r.usable]
    say(f"check: {len(reports)} files, {len(bad)} with problems")
    options = SimulateOptions()
    train = find_weld_files([archive / "train" / "welds"])
    say(f"validate: {len(train)} fault-free welds -> {out / 'validation'}")
    validation = validate_archive(train, out / "validation", options, jobs=jobs)
    say(f"limits build: {len(train)} welds -> {out / 'limits'}")
    built = build_from_archive(train, out / "limits", options, jobs=jobs)
    report = built.reports[0]
    targets = find_weld_files([archive / name / "welds" for name in sets if name != "train"])
    say(f"diagnose: {len(targets)} welds -> {out / 'diagnosis.html'}")
    results = diagnose_batch(
        targets, DiagnoseOptions(str(out / "limits"), options, keep_arrays=True), jobs=jobs
    )
    write_diagnosis_report([r["view"] for r in results], out / "diagnosis.html")
    records = [r["record"] for r in results]
    atomic_write_text(out / "diagnosis.jsonl", "".join(json.dumps(r) + "\n" for r in records))
    outcomes = []
    for rec in records:
        path = Path(rec["source"])
        expected = truth_case(path.parent.parent / "truth", path)
        outcomes.append(
            {
                "weld_id": rec["weld_id"],
                "set": path.parent.parent.name,
                "truth": expected,
                "status": rec["status"],
                "fault_case": rec["fault_case"],
                "correct": rec["status"] != "failed" and rec["fault_case"] == expected,
                "action": rec["action"],
            }
        )
    result = DemoResult(
        out, len(reports), len(bad), validation.summary, report.n_welds,
        list(report.screened_out), outcomes,
    )  # fmt: skip
    write_json(
        {"outcomes": outcomes, "correct": result.correct, "validation": validation.summary},
        out / "demo_summary.json",
    )
    return result
