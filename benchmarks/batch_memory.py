"""Peak memory of a simulation batch against its number of welds (issue 3, Memory target).

Runs `simulate_batch` with --jobs 1 in fresh subprocesses over N and 4N welds of the same
archive and prints each peak resident set size; the target is that the peak does not grow
with the number of welds (one weld's arrays at a time).

    python benchmarks/batch_memory.py [--n 5]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = """
import resource, sys
from lfwbatch.io.recording import find_weld_files
from lfwbatch.batch.simulate import SimulateOptions, simulate_batch
files = find_weld_files([sys.argv[1]])[: int(sys.argv[2])]
simulate_batch(files, sys.argv[3], SimulateOptions(reuse=False))
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def peak_mib(folder: Path, n: int, out: Path) -> float:
    res = subprocess.run(
        [sys.executable, "-c", CHILD, str(folder), str(n), str(out)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    return int(res.stdout.strip().splitlines()[-1]) / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5)
    args = ap.parse_args()
    from lfwbatch.synth.archive import synthesize

    root = Path(tempfile.mkdtemp(prefix="lfw-mem-"))
    try:
        synthesize(root / "a", "nominal", n=4 * args.n, seed=7, component="blisk-a", jobs=2)
        small = peak_mib(root / "a" / "welds", args.n, root / "o1")
        large = peak_mib(root / "a" / "welds", 4 * args.n, root / "o2")
        print(f"{'welds':>6s} {'peak RSS [MiB]':>15s}")
        print(f"{args.n:6d} {small:15.1f}")
        print(f"{4 * args.n:6d} {large:15.1f}")
        print(f"growth for 4x the welds: {large - small:+.1f} MiB (target: none beyond noise)")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
