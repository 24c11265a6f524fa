"""How long `diagnose` takes for one weld against an existing limits database (issue 6).

Targets: under 1 s in-process with warm caches, under 3 s as a fresh CLI process.
Makes a small synthetic archive (10 fault-free blisk-a welds for the limits and one more
to diagnose) unless --out already holds it, then measures, in the same run:
(a) in-process: `diagnose_file` on the weld, best of 5 after one warm-up call;
(b) fresh process: `lfwbatch diagnose WELD --limits DB --json`, best of 3 wall times
    (numba's on-disk caches warm, as on a machine that has run lfwbatch before);
(c) fresh process with an HTML report.

    python benchmarks/diagnose_speed.py [--out DIR]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lfwbatch.batch.diagnose import DiagnoseOptions, diagnose_file
from lfwbatch.batch.limits import build_from_archive, model_hash
from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.io.recording import find_weld_files
from lfwbatch.synth.archive import synthesize


def prepare(root: Path) -> tuple[Path, Path]:
    db = root / f"db-{model_hash(SimulateOptions())}"  # a model change needs new limits
    if not (db / "manifest.json").exists():
        synthesize(root / "train", "nominal", n=10, seed=41, component="blisk-a", jobs=2)
        synthesize(root / "one", "nominal", n=1, seed=42, component="blisk-a")
        build_from_archive(
            find_weld_files([root / "train" / "welds"]), db, SimulateOptions(), jobs=2
        )
    return find_weld_files([root / "one" / "welds"])[0], db


def fresh(args: list[str], repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(args, check=False, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    root = args.out or Path(tempfile.mkdtemp(prefix="lfw-diag-"))
    weld, db = prepare(root)
    options = DiagnoseOptions(str(db), SimulateOptions())
    record = diagnose_file(str(weld), options)["record"]
    if record["status"] == "failed":
        raise SystemExit(f"diagnosis failed, nothing to time: {record['error']}")
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        diagnose_file(str(weld), options)
        best = min(best, time.perf_counter() - t0)
    exe = [sys.executable, "-m", "lfwbatch.cli", "diagnose", str(weld), "--limits", str(db)]
    cli = fresh([*exe, "--json"])
    with_report = fresh([*exe, "--report", str(root / "one.html")], repeat=2)
    print(
        f"weld {record['weld_id']}: {record['status']}, duration "
        f"{__import__('lfwbatch.io.recording', fromlist=['read_weld']).read_weld(weld).duration_s:.2f} s"
    )
    print(f"{'figure':46s} {'measured':>10s} {'target':>8s}")
    print(f"{'(a) in-process, warm caches':46s} {best:9.3f}s {'< 1 s':>8s}")
    print(f"{'(b) fresh CLI process, --json':46s} {cli:9.3f}s {'< 3 s':>8s}")
    print(f"{'(c) fresh CLI process, --report':46s} {with_report:9.3f}s {'':>8s}")


if __name__ == "__main__":
    main()
