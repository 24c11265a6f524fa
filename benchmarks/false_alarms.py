"""False alarms on fault-free welds with limits from few welds: before and after the spike
tolerance bound, side by side in one run (docs/limits.md, "Spike limits from few welds").

    python benchmarks/false_alarms.py                       # blisk-a on LF60-1, seed 2024
    python benchmarks/false_alarms.py --seed 31 --component blisk-c --machine-id LF60-2
    python benchmarks/false_alarms.py --out /tmp/fdi        # share fdi.py's archives

For each number of training welds (``--train``, default 10 and 20: the first n welds of one
training archive, so the sets are nested), limits are built from nominal welds of one
component and machine, and every held-out nominal weld (``--healthy``, other seeds) and
every FC4 weld at ``--fc4-magnitude`` x its default (the smallest fdi.py measures) is
diagnosed twice on the same residuals: with the thesis's spike limit alone (spike margin x
maximum over the training welds: "before") and with the tolerance bound beneath it (the
limits as ``lfwbatch diagnose`` uses them: "after"). Printed per row: false alarms (welds
with any fault), those due to the spike detector, and FC4 welds detected. The archives are
fdi.py's (same layout, seeds and caches), so the two benchmarks share them under ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

from joblib import Parallel, delayed

from lfwbatch.batch.limits import build_from_archive
from lfwbatch.batch.simulate import SimulateOptions


def diagnose_both(weld_path: str, db: str, cache_dir: str) -> dict[str, tuple[bool, bool]]:
    """(fault, spike fault) of one weld with the thesis's spike limit alone and with the
    tolerance bound, on the same residuals."""
    from fdi import _limits, weld_residuals

    from lfwbatch.limits import diagnose_residuals

    weld, res, phases, floors = weld_residuals(weld_path, cache_dir)
    limits = _limits(db, weld.component)
    out = {}
    for name, lim in (("before", dataclasses.replace(limits, spike_floor={})), ("after", limits)):
        d = diagnose_residuals(res, weld.time_s, phases, lim, floors=floors)
        spike = any(s.spike_detected for s in d.signals.values())
        out[name] = (d.status == "fault", spike)
    return out


def main() -> None:
    import fdi

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, help="folder for archives and limits (reused); default temp")
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--train", default="10,20", help="numbers of training welds, comma-separated")
    p.add_argument("--healthy", type=int, default=300)
    p.add_argument("--fc4", type=int, default=10, help="FC4 welds (0: none)")
    p.add_argument("--fc4-magnitude", type=float, default=0.25)
    p.add_argument("--component", default="blisk-a")
    p.add_argument("--machine-id", default="LF60-1")
    p.add_argument("--jobs", type=int, default=2)
    a = p.parse_args()
    sizes = sorted(int(n) for n in a.train.split(","))
    plan = fdi.Plan(a.seed, sizes[-1], a.healthy, a.fc4, (a.fc4_magnitude,), a.component,
                    a.machine_id)  # fmt: skip
    t0, c0 = time.perf_counter(), time.process_time()
    with tempfile.TemporaryDirectory(prefix="lfw-fa-") as tmp:
        root = (a.out or Path(tmp)) / f"seed-{plan.seed}"
        seed = fdi.derived_seed
        train = fdi.archive(root / "train", "nominal", plan, plan.train,
                            seed(plan.seed, "train"), 1.0, a.jobs)  # fmt: skip
        groups = {"healthy": fdi.archive(root / "healthy", "nominal", plan, plan.healthy,
                                         seed(plan.seed, "healthy"), 1.0, a.jobs)}  # fmt: skip
        if a.fc4:
            m = a.fc4_magnitude
            groups["fc4"] = fdi.archive(root / f"fc4-x{m:g}", "fc4", plan, a.fc4,
                                        seed(plan.seed, "fc4", m), m, a.jobs)  # fmt: skip
        rows = []
        for n in sizes:
            db = root / f"limits-{n}"
            built = build_from_archive([w for w, _ in train[:n]], db, SimulateOptions(),
                                       rebuild=True, jobs=a.jobs).reports[0]  # fmt: skip
            for group, welds in groups.items():
                recs = Parallel(n_jobs=a.jobs)(
                    delayed(diagnose_both)(str(w), str(db), str(root / "model-cache"))
                    for w, _ in welds
                )
                rows.append((n, built.n_welds, group, len(welds), recs))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(f"Command: `python benchmarks/false_alarms.py {' '.join(sys.argv[1:])}` "
          f"({a.component} on {a.machine_id}, seed {a.seed}; {wall:.0f} s wall, "
          f"{cpu:.0f} s CPU in the main process)\n")  # fmt: skip
    print(
        "| training welds (accepted) | welds | kind | before: faults | before: by spike "
        "| after: faults | after: by spike |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for n, accepted, group, count, recs in rows:
        cells = []
        for name in ("before", "after"):
            faults = sum(r[name][0] for r in recs)
            spikes = sum(r[name][1] for r in recs)
            cells += [f"{faults} ({100 * faults / count:.1f} %)", f"{spikes}"]
        kind = "fault-free" if group == "healthy" else f"FC4 at {a.fc4_magnitude:g} ×"
        print(f"| {n} ({accepted}) | {count} | {kind} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    # run as the importable module ``false_alarms`` (joblib's workers find it by name)
    import false_alarms

    false_alarms.main()
