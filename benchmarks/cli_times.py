"""Wall and CPU time of what a user runs, with the machine's load beside each figure.

Issue 9's targets: `lfwbatch --help` and `--version` under 0.5 s; a fresh `lfwbatch
diagnose` of one weld with warm numba caches under 2 s. Also the README's figures for the
demo and the test suite, which are measured here rather than guessed (wall time depends on
the load, so CPU time is printed beside it, and the 1-minute load average before each run).

    python benchmarks/cli_times.py                # start-up and diagnose
    python benchmarks/cli_times.py --demo --tests # also the demo and the whole test suite

Each figure is the median of several fresh processes (one for the demo and the tests).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "lfwbatch.cli"]


def timed(args: list[str], **kwargs) -> tuple[float, float, int]:
    """(wall [s], CPU of the child and its children [s], exit code) of one fresh process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, check=False, cwd=ROOT, **kwargs)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode not in (0, 1):
        sys.stderr.write(proc.stderr.decode(errors="replace")[-2000:])
    return wall, cpu, proc.returncode


def measure(label: str, args: list[str], repeat: int, target: str = "") -> None:
    load = os.getloadavg()[0]
    runs = [timed(args) for _ in range(repeat)]
    wall = statistics.median(r[0] for r in runs)
    cpu = statistics.median(r[1] for r in runs)
    codes = sorted({r[2] for r in runs})
    print(
        f"{label:44s} {wall:9.2f} s {cpu:9.2f} s {load:6.2f} {target:>10s}  exit {codes}",
        flush=True,
    )


def diagnose_inputs(root: Path) -> tuple[Path, Path]:
    """A limits database from 10 fault-free synthetic welds and one more weld to diagnose."""
    welds, db = root / "train", root / "limits"
    if not (db / "manifest.json").exists():
        for args in (
            [
                "synth",
                str(welds),
                "--case",
                "nominal",
                "--n",
                "10",
                "--seed",
                "41",
                "--component",
                "blisk-a",
            ],
            [
                "synth",
                str(root / "one"),
                "--case",
                "nominal",
                "--n",
                "1",
                "--seed",
                "42",
                "--component",
                "blisk-a",
            ],
            ["limits", "build", str(welds / "welds"), "--out", str(db), "--jobs", "2"],
        ):
            subprocess.run([*CLI, *args], check=True, capture_output=True, cwd=ROOT)
    one = sorted((root / "one" / "welds").rglob("*.parquet"))[0]
    return one, db


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demo", action="store_true", help="also time `lfwbatch demo` (minutes)")
    ap.add_argument("--tests", action="store_true", help="also time the test suite (minutes)")
    ap.add_argument("--out", type=Path, default=None, help="work folder (kept)")
    args = ap.parse_args()
    root = args.out or Path(tempfile.mkdtemp(prefix="lfw-times-"))
    print(f"machine: {os.cpu_count()} cores; load = 1-minute load average before the figure")
    print(f"{'figure':44s} {'wall':>11s} {'CPU':>11s} {'load':>6s} {'target':>10s}")
    measure("lfwbatch --version", [*CLI, "--version"], 7, "< 0.5 s")
    measure("lfwbatch --help", [*CLI, "--help"], 7, "< 0.5 s")
    measure("lfwbatch diagnose --help", [*CLI, "diagnose", "--help"], 5, "< 0.5 s")
    weld, db = diagnose_inputs(root)
    diagnose = [*CLI, "diagnose", str(weld), "--limits", str(db), "--json"]
    timed(diagnose)  # warms numba's disk cache for this tree
    measure("lfwbatch diagnose WELD, warm cache", diagnose, 5, "< 2 s")
    report = [*diagnose, "--report", str(root / "one.html")]
    measure("lfwbatch diagnose WELD --report", report, 3)
    if args.demo:
        measure("lfwbatch demo (fresh folder)", [*CLI, "demo", str(root / "demo")], 1)
    if args.tests:
        measure(
            "pytest -n 2 (the README's test run)",
            [sys.executable, "-m", "pytest", "-q", "-n", "2"],
            1,
        )


if __name__ == "__main__":
    main()
