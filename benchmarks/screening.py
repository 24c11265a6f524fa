"""Screening benchmark: are fault-free welds kept and faulty ones left out of the limits?

    python benchmarks/screening.py --out /tmp/scr        # measurement seeds (docs/limits.md),
                                                         # ~4 min on 2 cores, ~1 min reused
    python benchmarks/screening.py --seed 11 --sets 3    # the calibration seeds

Training sets of ``--n`` nominal welds per component (``--sets`` per component, each its
own seed) are screened as ``lfwbatch limits build`` screens them
(:func:`lfwbatch.limits.screen`): every weld left out is a false screen. Then each fault
weld (FC1-FC4 at each of ``--magnitudes`` x its default, ``--per-case`` welds, blisk-a) is
screened together with one clean training set: it must be left out, the set's welds kept.
Both rules are run on the same welds and printed side by side: the whole-phase
statistics alone (the rule before envelope screening) and with the aligned envelopes, with
the envelope z nearest the threshold (the highest of a fault-free weld, the lowest of a
fault weld: its most standing-out stretch's).
Archives and simulations are kept under ``--out`` and reused (``fdi.archive``). Seeds are
derived from ``--seed``: the envelope thresholds were set with ``--seed 11`` and (the
spread ceiling) ``--seed 2024``; the figures in docs/limits.md are measured on
``--seed 4048``, the default.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

from joblib import Parallel, delayed

from lfwbatch.batch.limits import summarise_file
from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.limits import LimitSettings, WeldSummary, screen

CASES = ("fc1", "fc2", "fc3", "fc4")


def summaries(welds: list[Path], cache_dir: Path, jobs: int) -> list[WeldSummary]:
    """The limits build's summary of each weld (simulations reused from ``cache_dir``)."""
    items = Parallel(n_jobs=jobs)(
        delayed(summarise_file)(str(w), str(cache_dir), SimulateOptions(), {}, LimitSettings(), {})
        for w in welds
    )
    return [item["summary"] for item in items]


def gather(root: Path, a: argparse.Namespace) -> dict[tuple[str, str, float], list]:
    """Summaries by group: (``nominal``, component, set index) or (case, component, magnitude)."""
    import fdi

    out = {}
    for component in a.components:
        plan = fdi.Plan(a.seed, a.n, 0, a.per_case, a.magnitudes, component, a.machine_id)
        for k in range(a.sets):
            seed = fdi.derived_seed(a.seed, "screening", component, k)
            welds = fdi.archive(
                root / component / f"set{k}", "nominal", plan, a.n, seed, 1.0, a.jobs
            )
            out[("nominal", component, k)] = summaries(
                [w for w, _ in welds], root / "cache", a.jobs
            )
    plan = fdi.Plan(a.seed, a.n, 0, a.per_case, a.magnitudes, a.components[0], a.machine_id)
    for case in CASES:
        for m in a.magnitudes:
            # one weld per archive: within one archive FC3 grows from 0.5 x to 1.5 x
            welds = []
            for i in range(a.per_case):
                seed = fdi.derived_seed(a.seed, "screening", case, m, i)
                welds += fdi.archive(root / f"{case}-x{m:g}" / f"w{i}", case, plan, 1, seed, m, 1)
            out[(case, a.components[0], m)] = summaries(
                [w for w, _ in welds], root / "cache", a.jobs
            )
    return out


def evaluate(groups: dict, settings: LimitSettings) -> tuple[list[str], list[str]]:
    """Table rows (markdown) and the notes: every fault-free weld left out, where the
    fault-free envelopes stood out most, one reason per fault row."""
    rows, notes = [], []
    # envelopes alone, every weld "left out": its verdict's z is its most standing-out
    # stretch's, the margin to the threshold
    bare = dataclasses.replace(settings, screen_z=1e9, screen_envelope_z=1e-9)
    sets = {k: v for k, v in groups.items() if k[0] == "nominal"}
    for component in sorted({k[1] for k in sets}):
        verdicts = [
            v for k, ws in sets.items() if k[1] == component for v in screen(ws, [], settings)
        ]
        n_sets = sum(k[1] == component for k in sets)
        worst = max((v for k, ws in sets.items() if k[1] == component
                     for v in screen(ws, [], bare)), key=lambda v: v.z)  # fmt: skip
        rows.append(_row(f"fault-free {component} ({n_sets} sets)", verdicts, worst.z))
        notes += [f"- false screen {v.weld_id}: {v.reason}" for v in verdicts if not v.accepted]
        notes.append(
            f"- {component}: the highest fault-free envelope z, {worst.z:.1f}, is {worst.signal} "
            f"{worst.kind} in {worst.phase} (weld {worst.weld_id})"
        )
    for (case, component, m), welds in groups.items():
        if case == "nominal":
            continue
        clean = [ws for k, ws in sets.items() if k[1] == component]
        caught, kept = [], []
        for i, w in enumerate(welds):  # each fault weld with one clean set, sets in turn
            *others, verdict = screen([*clean[i % len(clean)], w], [], settings)
            caught.append(verdict)
            kept += others
        weakest = min(
            screen([*clean[i % len(clean)], w], [], bare)[-1].z for i, w in enumerate(welds)
        )
        rows.append(_row(f"{case} {m:g} x", caught, weakest))
        notes += [f"- false screen beside {case} {m:g} x: {v.weld_id}: {v.reason}"
                  for v in kept if not v.accepted]  # fmt: skip
        first = next((v for v in caught if not v.accepted), None)
        if first is not None:
            notes.append(f"- {case} {m:g} x, e.g. {first.weld_id}: {first.reason}")
    return rows, notes


def _row(label: str, verdicts: list, z: float) -> str:
    """A table row: welds left out by the statistics alone and with the envelopes (a weld
    the statistics leave out is judged on them first, so the first count is the old rule's),
    and the envelope z ``z`` [1] nearest the threshold."""
    by_stats = sum(not v.accepted and v.statistic != "envelope" for v in verdicts)
    out = sum(not v.accepted for v in verdicts)
    return f"| {label} | {len(verdicts)} | {by_stats} | {out} | {z:.1f} |"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, help="folder for archives and simulations (reused)")
    p.add_argument("--seed", type=int, default=4048)
    p.add_argument("--n", type=int, default=12, help="welds per training set")
    p.add_argument("--sets", type=int, default=5, help="training sets per component")
    p.add_argument("--components", default="blisk-a,blisk-b")
    p.add_argument("--per-case", type=int, default=10)
    p.add_argument("--magnitudes", default="0.25,0.5,1")
    p.add_argument("--machine-id", default="LF60-1")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a LimitSettings field (screen_envelope_z, ...)")  # fmt: skip
    a = p.parse_args()
    a.components = a.components.split(",")
    a.magnitudes = tuple(float(m) for m in a.magnitudes.split(","))
    overrides = {
        k: type(getattr(LimitSettings(), k))(v) for k, v in (s.split("=", 1) for s in a.set)
    }
    settings = dataclasses.replace(LimitSettings(), **overrides)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="lfw-screen-") as tmp:
        groups = gather((a.out or Path(tmp)) / f"seed-{a.seed}", a)
    t1 = time.perf_counter()
    rows, notes = evaluate(groups, settings)
    t2 = time.perf_counter()
    s = settings
    print("\n".join([
        f"Command: `python benchmarks/screening.py {' '.join(sys.argv[1:])}` (seed {a.seed}; "
        f"{t2 - t0:.0f} s wall on {a.jobs} shared cores, load {os.getloadavg()[0]:.1f}; "
        f"screening {t2 - t1:.1f} s).",
        "",
        f"Settings: statistics z {s.screen_z:g}, floor {s.screen_min_spread:g}; envelopes z "
        f"{s.screen_envelope_z:g}, floor {s.screen_envelope_spread:g}, "
        f"{s.screen_envelope_points} points. Fault welds are screened each with one clean "
        f"set of {a.n} ({a.components[0]}).",
        "",
        "| welds | screened | left out: statistics only | left out: with envelopes "
        "| envelope z: highest fault-free, lowest fault weld |",
        "| --- | --- | --- | --- | --- |",
        *rows,
        "",
        *(dict.fromkeys(notes) or ["- no fault-free weld left out"]),
    ]))  # fmt: skip


if __name__ == "__main__":
    import screening

    screening.main()
