"""Model fidelity on synthetic archives (issue 3 and 5 targets), measured by `validate`.

Archives: fault-free welds of every component on several machines (machine-to-machine
spread, weld-to-weld variation), and one archive per plant effect the model leaves out.
Prints, per archive, the mean oscillation NRMSE per signal beside the thesis's figure for
the real LF60, and whether the targets hold: in-plane displacement NRMSE <= 5 % and no
signal worse than its thesis figure.

    python benchmarks/validation_fidelity.py [--quick] [--jobs 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.batch.validate import validate_archive
from lfwbatch.io.recording import find_weld_files
from lfwbatch.machine import load_machine
from lfwbatch.metrics.thesis import THESIS_TABLE6
from lfwbatch.synth.archive import synthesize
from lfwbatch.synth.cases import CASES

POSITION_TARGET = 0.05


def archives(quick: bool) -> dict[str, list[tuple[str, dict]]]:
    """Archive name -> synth calls (case, keyword arguments)."""
    machines = ("LF60-1", "LF60-2") if quick else ("LF60-1", "LF60-2", "LF60-3")
    n = 5 if quick else 10
    spread = [
        ("nominal", {"n": n, "machine_id": m, "seed": 100 + i}) for i, m in enumerate(machines)
    ]
    out = {"nominal, machine spread": spread}
    effects = [c for c in CASES if c.startswith("effect-")]
    out["all plant effects (one archive each)"] = [
        (c, {"n": 2 if quick else 4, "seed": 200 + i, "component": "blisk-a"})
        for i, c in enumerate(effects)
    ]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer welds")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    root = args.out or Path(tempfile.mkdtemp(prefix="lfw-fidelity-"))
    machine = load_machine()
    failures = []
    for name, calls in archives(args.quick).items():
        t0 = time.perf_counter()
        folders = []
        for case, kw in calls:
            folder = (
                root / name.split(",")[0].split(" ")[0] / f"{case}-{kw.get('machine_id', 'LF60-1')}"
            )
            synthesize(folder, case, machine, jobs=args.jobs, **kw)
            folders.append(folder / "welds")
        files = find_weld_files(folders)
        result = validate_archive(
            files, root / "validation" / name.split(",")[0].split(" ")[0], SimulateOptions(),
            jobs=args.jobs, report=False,
        )  # fmt: skip
        print(f"\n== {name}: {result.summary['welds']} welds ({time.perf_counter() - t0:.0f} s)")
        print(f"{'signal':22s} {'NRMSE mean':>10s} {'max':>8s} {'thesis':>8s}  target")
        for signal, s in result.summary["signals"].items():
            thesis = THESIS_TABLE6.get(signal)
            limit = (
                POSITION_TARGET
                if signal == "position_m"
                else (thesis.nrmse_mean if thesis else None)
            )
            ok = limit is None or (s["nrmse_mean"] or 0.0) <= limit
            if not ok:
                failures.append(f"{name}: {signal} {s['nrmse_mean']:.3f} > {limit:.3f}")
            print(
                f"{signal:22s} {100 * s['nrmse_mean']:9.2f}% {100 * s['nrmse_max']:7.2f}% "
                f"{'' if thesis is None else f'{100 * thesis.nrmse_mean:7.0f}%':>8s}  "
                f"{'-' if limit is None else ('ok' if ok else 'MISSED')}"
            )
    print("\ntargets: position NRMSE <= 5 %, every signal <= its thesis figure (mean NRMSE)")
    print("all met" if not failures else "missed:\n  " + "\n  ".join(failures))


if __name__ == "__main__":
    main()
