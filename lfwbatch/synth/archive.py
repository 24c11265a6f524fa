"""Write a synthetic archive: ``OUT_DIR/welds/`` (contract files) and ``OUT_DIR/truth/``.

Each weld is generated and written by one task (joblib, deterministic per-weld seeds), so
the archive is byte-identical for any number of jobs. ``truth/<stem>.json`` says what was
put into the weld with file stem ``<stem>``; ``truth/case.json`` lists the case's welds in
order (and, for the wear trend, where the hold goes unstable). Nothing under ``welds/``
names the case.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from joblib import Parallel, delayed

from lfwbatch.errors import LfwError
from lfwbatch.io.recording import write_weld
from lfwbatch.io.store import safe_name, write_json
from lfwbatch.machine import Machine, load_machine
from lfwbatch.synth.cases import DEFAULT_MACHINE_ID, case_specs
from lfwbatch.synth.generate import WeldSpec, generate_weld
from lfwbatch.synth.instability import wear_trend_truth
from lfwbatch.synth.moved import truth_table

WELDS = "welds"
TRUTH = "truth"
CASE_FILE = "case.json"
FORMATS = ("parquet", "csv")


@dataclass(frozen=True)
class Written:
    """One weld written: its index in the case, id, weld file and truth file."""

    index: int
    weld_id: str
    weld_path: Path
    truth_path: Path


@dataclass(frozen=True)
class ArchiveReport:
    """What :func:`synthesize` wrote (welds in case order)."""

    out_dir: Path
    case: str
    welds: tuple[Written, ...]
    case_truth: Path


def write_one(spec: WeldSpec, machine: Machine, out_dir: Path, fmt: str) -> Written:
    """Generate ``spec`` and write its weld file and truth file."""
    weld, truth = generate_weld(spec, machine)
    stem = safe_name(spec.weld_id)
    path = write_weld(weld, out_dir / WELDS / f"{stem}.{fmt}", fmt)
    truth["file"] = f"{WELDS}/{path.name}"
    truth_path = write_json(truth, out_dir / TRUTH / f"{stem}.json")
    return Written(spec.index, spec.weld_id, path, truth_path)


def write_specs(
    specs: list[WeldSpec],
    out_dir: str | Path,
    machine: Machine,
    *,
    fmt: str = "parquet",
    jobs: int = 1,
    progress: Callable[[Written], None] | None = None,
) -> list[Written]:
    """Write every weld of ``specs`` (in parallel with ``jobs`` workers)."""
    if fmt not in FORMATS:
        raise LfwError(f"--format {fmt!r} is not one of {', '.join(FORMATS)}")
    if jobs < 1:
        raise LfwError(f"--jobs must be at least 1, got {jobs}")
    out = Path(out_dir)
    tasks = (delayed(write_one)(s, machine, out, fmt) for s in specs)
    written = []
    for w in Parallel(n_jobs=min(jobs, len(specs)), return_as="generator_unordered")(tasks):
        written.append(w)
        if progress is not None:
            progress(w)
    return sorted(written, key=lambda w: w.index)


def synthesize(
    out_dir: str | Path,
    case: str,
    machine: Machine | None = None,
    *,
    n: int = 1,
    seed: int = 0,
    component: str | None = None,
    machine_id: str = DEFAULT_MACHINE_ID,
    magnitude: float = 1.0,
    onset_s: float | None = None,
    fmt: str = "parquet",
    jobs: int = 1,
    duration_scale: float = 1.0,
    blades_per_blisk: int | None = None,
    blisks_per_day: float | None = None,
    progress: Callable[[Written], None] | None = None,
) -> ArchiveReport:
    """Write the ``n`` welds of ``case`` into ``out_dir`` (see module docstring)."""
    machine = machine or load_machine()
    extra: dict[str, Any] = {"blisks_per_day": blisks_per_day}
    if blades_per_blisk is not None:
        extra["blades_per_blisk"] = blades_per_blisk
    specs = case_specs(
        case, machine, n=n, seed=seed, component=component, machine_id=machine_id,
        magnitude=magnitude, onset_s=onset_s, duration_scale=duration_scale, **extra,
    )  # fmt: skip
    out = Path(out_dir)
    written = write_specs(specs, out, machine, fmt=fmt, jobs=jobs, progress=progress)
    summary: dict[str, Any] = {
        "case": case,
        "n": n,
        "seed": seed,
        "magnitude": magnitude,
        "onset_s": onset_s,
        "component": component,
        "machine_id": machine_id,
        "blisks_per_day": blisks_per_day,
        "machine_sheet_sha256": machine.sha256,
        "welds": [
            {
                "index": s.index,
                "weld_id": s.weld_id,
                "file": f"{WELDS}/{w.weld_path.name}",
                "component": s.component,
                "effects": [list(e) for e in s.effects],
                "faults": [list(f) for f in s.faults],
                "wear": s.wear,
            }
            for s, w in zip(specs, written, strict=True)
        ],
    }
    if case == "wear-trend":
        summary["instability"] = wear_trend_truth(specs, machine)
    if specs[0].moved:
        summary["moved_parameters"] = truth_table(machine, dict(specs[0].moved))
    case_truth = write_json(summary, out / TRUTH / CASE_FILE)
    return ArchiveReport(out, case, tuple(written), case_truth)
