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
   forging hold goes unstable, finding FC2 (worn valves) is the right answer;
7. ``nightly`` over the whole archive (its ledger, results tables, valve-wear prediction
   and morning page in ``DIR/nightly``);
8. ``calibrate`` the sheet's assumed values to some of the fault-free welds
   (``DIR/calibrated.toml`` when the held-out welds improve, ``DIR/calibration.html``);
9. ``discover`` missing physics in the fault-free welds (``DIR/discover``): the synthetic
   plant's nominal case conceals no effect, so "nothing beyond noise" is the right answer.

Steps 8 and 9 take most of the time (minutes on two cores); ``DemoPlan(quick=True)``
leaves them out.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass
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
    n_calibrate: int = 6  # fault-free welds to calibrate on (a quarter held out)
    seed: int = 2026
    quick: bool = False  # leave out calibrate and discover


@dataclass(frozen=True)
class DemoResult:
    out_dir: Path
    files_checked: int
    files_with_problems: int
    validation_summary: dict[str, Any]
    limits_welds: int
    screened_out: list[tuple[str, str]]
    outcomes: list[dict[str, Any]]  # per diagnosed weld: truth vs diagnosis
    nightly: dict[str, Any]  # the run's summary (as nightly --json) and its page
    calibration: dict[str, Any] | None  # calibrate --json's object and the paths (None: quick)
    discovery: dict[str, Any] | None  # discover --json's object and the report (None: quick)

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
    for own in (archive, out / "nightly", out / "discover"):  # never mix two runs
        shutil.rmtree(own, ignore_errors=True)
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
    nightly = _nightly(archive, out, options, jobs, say)
    calibration = discovery = None
    if not plan.quick:
        calibration = _calibrate(train[: plan.n_calibrate], out, options, jobs, say)
        discovery = _discover(train, out, jobs, say)
    result = DemoResult(
        out, len(reports), len(bad), validation.summary, report.n_welds,
        list(report.screened_out), outcomes, nightly, calibration, discovery,
    )  # fmt: skip
    write_json(
        {"outcomes": outcomes, "correct": result.correct, "validation": validation.summary,
         "nightly": nightly, "calibration": calibration, "discovery": discovery},
        out / "demo_summary.json",
    )  # fmt: skip
    return result


def _nightly(
    archive: Path, out: Path, options: SimulateOptions, jobs: int, say: Callable[[str], None]
) -> dict[str, Any]:
    """Step 7: the nightly run over the whole archive; its summary and page."""
    from lfwbatch.nightly.run import run_night
    from lfwbatch.nightly.weld import NightlyOptions

    state = out / "nightly"
    say(f"nightly: the whole archive -> {state / 'index.html'}")
    night = NightlyOptions(str(state), options, str(out / "limits"))
    summary, page = run_night(archive, night, jobs)
    return {**asdict(summary), "page": str(page)}


def _calibrate(
    welds: list[str], out: Path, options: SimulateOptions, jobs: int, say: Callable[[str], None]
) -> dict[str, Any]:
    """Step 8: the sheet calibrated to ``welds``; calibrate --json's object and the paths."""
    from lfwbatch.calibrate import CalibrateOptions, calibrate
    from lfwbatch.calibrate.report import write_report

    say(f"calibrate: {len(welds)} fault-free welds -> {out / 'calibrated.toml'}")
    found = calibrate(welds, out / "calibrated.toml", CalibrateOptions(options, jobs=jobs), say=say)
    page = write_report(found, out / "calibration.html")
    return {**found.to_json(), "sheet": str(found.out), "report": str(page)}


def _discover(welds: list[str], out: Path, jobs: int, say: Callable[[str], None]) -> dict[str, Any]:
    """Step 9: missing-physics discovery on ``welds``; discover --json's object and report."""
    from lfwbatch.discover import DiscoverOptions, discover
    from lfwbatch.report.discover import write_report

    say(f"discover: {len(welds)} fault-free welds -> {out / 'discover'}")
    found = discover(welds, out / "discover", DiscoverOptions(jobs=jobs), say=say)
    page = write_report(found, out / "discover" / "discover.html")
    return {**found.to_json(), "report": str(page)}
