"""The whole chain on a synthetic archive the tool makes itself (``lfwbatch demo``).

1. ``synth``: fault-free welds of one component to learn from, held-out fault-free welds,
   one weld of each thesis fault (FC1-FC4), a few fault-free welds of every other
   component, and a short valve-wear trend, each set with its truth kept apart;
2. ``check`` every weld against the data contract;
3. ``validate`` the model on the fault-free welds of every component (Parquet + HTML);
4. ``limits build`` from the fault-free welds;
5. ``diagnose`` the held-out, faulty and wearing welds (JSON Lines + HTML fault report);
6. compare each diagnosis with the truth the plant recorded (the tool itself never reads
   it). A wear-trend weld carries no fault, only wear: from the weld at which the plant's
   forging hold goes unstable, finding FC2 (worn valves) is the right answer.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lfwbatch.batch.diagnose import DiagnoseOptions, diagnose_batch
from lfwbatch.batch.limits import build_from_archive
from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.batch.validate import validate_archive
from lfwbatch.io.check import check_paths
from lfwbatch.io.recording import find_weld_files
from lfwbatch.io.store import atomic_write_text, write_json
from lfwbatch.machine import load_machine
from lfwbatch.report.diagnosis import write_diagnosis_report
from lfwbatch.synth.archive import synthesize

FAULT_CASES: tuple[str, ...] = ("fc1", "fc2", "fc3", "fc4")


@dataclass(frozen=True)
class DemoPlan:
    """How big the demo archive is (the defaults take about a minute on two cores)."""

    component: str = "blisk-a"
    n_train: int = 10
    n_held_out: int = 3
    n_per_component: int = 2  # fault-free welds of each other component (validation)
    n_wear: int = 4  # welds of the valve-wear trend (0: none)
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
    """The fault the plant put into a weld (None: fault-free), from its truth file; a
    wear-trend weld at or past the plant's instability counts as FC2 (worn valves)."""
    truth = json.loads((truth_dir / f"{weld_path.stem}.json").read_text("utf-8"))
    faults = truth.get("faults") or []
    if faults:
        return faults[0]["name"]
    case = json.loads((truth_dir / "case.json").read_text("utf-8"))
    unstable = (case.get("instability") or {}).get("instability_weld_index")
    if unstable is not None and truth.get("index", -1) >= unstable:
        return "fc2"
    return None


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
    shutil.rmtree(archive, ignore_errors=True)  # the demo's own archive: never mix two runs
    others = [c for c in machine.components if c != plan.component]
    sets = {"train": ("nominal", plan.n_train, plan.component)}
    sets["held-out"] = ("nominal", plan.n_held_out, plan.component)
    sets.update({case: (case, 1, plan.component) for case in FAULT_CASES})
    if plan.n_wear:
        sets["wear-trend"] = ("wear-trend", plan.n_wear, plan.component)
    sets.update({f"other-{c}": ("nominal", plan.n_per_component, c) for c in others})
    for i, (name, (case, n, component)) in enumerate(sets.items()):
        say(f"synth: {n} {case} weld(s) of {component} -> {archive / name}")
        synthesize(
            archive / name, case, machine, n=n, seed=plan.seed + i, component=component,
            jobs=jobs,
        )  # fmt: skip
    welds = find_weld_files([archive / name / "welds" for name in sets])
    reports = check_paths(welds, machine=machine)
    bad = [r for r in reports if not r.usable]
    say(f"check: {len(reports)} files, {len(bad)} with problems")
    options = SimulateOptions()
    train = find_weld_files([archive / "train" / "welds"])
    fault_free = train + find_weld_files(
        [archive / name / "welds" for name in sets if name.startswith("other-")]
    )
    say(
        f"validate: {len(fault_free)} fault-free welds of {1 + len(others)} components -> {out / 'validation'}"
    )
    validation = validate_archive(fault_free, out / "validation", options, jobs=jobs)
    say(f"limits build: {len(train)} welds -> {out / 'limits'}")
    built = build_from_archive(train, out / "limits", options, jobs=jobs)
    report = built.reports[0]
    targets = find_weld_files(
        [archive / n / "welds" for n in sets if n != "train" and not n.startswith("other-")]
    )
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
        found = rec["status"] == "fault"
        correct = (rec["fault_case"] == expected) if expected else rec["status"] == "healthy"
        outcomes.append(
            {
                "weld_id": rec["weld_id"],
                "set": path.parent.parent.name,
                "truth": expected,
                "status": rec["status"],
                "fault_case": rec["fault_case"],
                "correct": correct,
                # a worn valve flagged before the plant's hold goes unstable: early warning
                "early": found and not expected and path.parent.parent.name == "wear-trend",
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
