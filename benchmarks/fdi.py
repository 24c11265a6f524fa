"""FDI benchmark on synthetic archives, DAMADICS-style (issue 6, item 7).

    python benchmarks/fdi.py --write-doc docs/fdi-benchmark.md   # ~1 min on 2 cores
    python benchmarks/fdi.py --quick                   # < 1 min: 20/30 fault-free, 3 per case
    python benchmarks/fdi.py --out /tmp/fdi --records /tmp/fdi/records.jsonl   # keep, reuse

Everything runs in-process through the library (``lfwbatch.synth.archive.synthesize``,
``lfwbatch.batch.limits.build_from_archive``, ``lfwbatch.limits.diagnose_residuals``)
with joblib workers (``--jobs``, default 2):

1. limits from ``--train`` nominal welds of one component on one machine id (limits are
   per machine and component in practice: training, held-out and fault welds share both);
2. diagnosis of ``--healthy`` held-out nominal welds (other seeds): the false alarm rate;
3. diagnosis of ``--per-case`` welds of each fault case at each of ``--magnitudes`` x its
   default: true detection rate, isolation accuracy, detection delay after the truth's
   onset (FC3: after each burst's start, FC4: after each spike), alarms before the onset.

A weld's detection time is the first sample at which any signal's fault mask (level or
spike, i.e. after the persistence time) is set. Archives and model results are kept under
``--out`` and reused by a rerun with the same seeds. FC3 welds are synthesised one archive
per weld: within one archive of several welds FC3 grows from 0.5 x to 1.5 x its magnitude
(the thesis's four occurrences), and here every weld must carry the magnitude of its row.
Seeds are derived from ``--seed``; the signatures and settings were tuned with
``--seed 11`` and the table in docs/fdi-benchmark.md is measured on ``--seed 2024``.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import shutil
import sys
import tempfile
import time
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from joblib import Parallel, delayed

from lfwbatch.batch.limits import build_from_archive, model_hash
from lfwbatch.batch.residuals import residuals, resolution_floors
from lfwbatch.batch.simulate import (
    SimulateOptions,
    machine_for,
    new_row,
    read_for,
    simulate_loaded,
)
from lfwbatch.io.phases import detect_phases
from lfwbatch.io.store import write_json
from lfwbatch.limits import LimitSettings, diagnose_residuals, open_limits
from lfwbatch.sim.version import model_version
from lfwbatch.synth.archive import synthesize

CASES = ("fc1", "fc2", "fc3", "fc4")
DELAY_TARGET_S = 0.05  # issue 6: detection within 50 ms of onset (FC1, FC2, each FC3 burst)
DETECTED_SHARE = 0.9  # a magnitude counts as "still detected" at >= 90 % of its welds
FC3_GRACE_S = 0.25  # a burst's detection may come this long after the burst ends [s]
FC4_GRACE_S = 0.05  # a spike's detection may come this long after the spike ends [s]
#: Detections this long before an event's start still belong to it [s]: the spike detector's
#: zero-phase high-pass (sosfiltfilt) answers a step up to ~10 ms before it.
EARLY_S = 0.015
DOC_BEGIN, DOC_END = "<!-- fdi-benchmark:begin -->", "<!-- fdi-benchmark:end -->"


@dataclasses.dataclass(frozen=True)
class Plan:
    """What to synthesise and diagnose."""

    seed: int
    train: int
    healthy: int
    per_case: int
    magnitudes: tuple[float, ...]
    component: str
    machine_id: str


def derived_seed(base: int, *names: object) -> int:
    """A deterministic seed for one archive, independent of the others."""
    text = "/".join(str(x) for x in (base, *names)).encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:4], "little")


# ---------------------------------------------------------------------- archives
@cache
def source_version() -> str:
    """Hash of the plant's and the model's sources: an archive made by other code is stale."""
    digest = hashlib.sha256(model_version().encode())
    folder = resources.files("lfwbatch.synth")
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".py"):
            digest.update(entry.name.encode() + entry.read_bytes())
    return digest.hexdigest()[:16]


def archive(folder: Path, case: str, plan: Plan, n: int, seed: int, magnitude: float, jobs: int):
    """Synthesise ``n`` welds of ``case`` into ``folder`` unless an identical archive (same
    parameters and sources) is there; returns [(weld path, truth path)]."""
    case_file = folder / "truth" / "case.json"
    want = {"case": case, "n": n, "seed": seed, "magnitude": magnitude}
    want |= {"component": plan.component, "machine_id": plan.machine_id}
    want["sources"] = source_version()
    if case_file.exists():
        have = json.loads(case_file.read_text())
        if all(have.get(k) == v for k, v in want.items()):
            return [(folder / w["file"], folder / "truth" / Path(w["file"]).with_suffix(".json").name)
                    for w in have["welds"]]  # fmt: skip
    for sub in ("welds", "truth"):  # another archive's welds must not stay beside the new ones
        shutil.rmtree(folder / sub, ignore_errors=True)
    report = synthesize(
        folder, case, n=n, seed=seed, component=plan.component, machine_id=plan.machine_id,
        magnitude=magnitude, jobs=jobs,
    )  # fmt: skip
    written = json.loads(case_file.read_text())
    write_json(written | {"sources": want["sources"]}, case_file)
    return [(w.weld_path, w.truth_path) for w in report.welds]


def make_archives(root: Path, plan: Plan, jobs: int) -> dict[tuple[str, float], list]:
    """All archives of the plan: {(group, magnitude): [(weld, truth)]}; group ``train``,
    ``healthy`` or a fault case."""
    groups: dict[tuple[str, float], list] = {}
    groups[("train", 0.0)] = archive(
        root / "train", "nominal", plan, plan.train, derived_seed(plan.seed, "train"), 1.0, jobs
    )
    groups[("healthy", 0.0)] = archive(
        root / "healthy", "nominal", plan, plan.healthy, derived_seed(plan.seed, "healthy"),
        1.0, jobs,
    )  # fmt: skip
    for case in CASES:
        for m in plan.magnitudes:
            base = root / f"{case}-x{m:g}"
            if case == "fc3":  # one weld per archive: no growth over the archive
                seeds = [derived_seed(plan.seed, case, m, i) for i in range(plan.per_case)]
                runs = Parallel(n_jobs=jobs)(
                    delayed(archive)(base / f"w{i:03d}", case, plan, 1, s, m, 1)
                    for i, s in enumerate(seeds)
                )
                groups[(case, m)] = [w for r in runs for w in r]
            else:
                seed = derived_seed(plan.seed, case, m)
                groups[(case, m)] = archive(base, case, plan, plan.per_case, seed, m, jobs)
    return groups


# ---------------------------------------------------------------------- diagnosis
@cache
def _limits(db: str, component: str):
    machine = machine_for(None)
    return open_limits(db).component_limits(
        component, sheet_sha256=machine.sha256, model_sha256=model_hash(SimulateOptions())
    )


def events(truth: dict[str, Any]) -> list[tuple[float, float]]:
    """(start, end) [s] of each fault event of the truth, during which it must be found."""
    out = []
    for f in truth["faults"]:
        p = f["parameters"]
        if f["name"] == "fc3" and p.get("bursts_s"):
            out += [(a, b + FC3_GRACE_S) for a, b in p["bursts_s"]]
        elif f["name"] == "fc4" and p.get("spikes"):
            out += [(s["time_s"], s["time_s"] + s["width_s"] + FC4_GRACE_S) for s in p["spikes"]]
        else:
            out.append((f["onset_s"], f["end_s"]))
    return sorted(out)


def weld_residuals(weld_path: str, cache_dir: str):
    """(weld, residuals, phase boundaries, resolution floors) of one weld, its simulation
    reused from ``cache_dir``."""
    options = SimulateOptions()
    weld = read_for(weld_path, options)
    model = simulate_loaded(weld, cache_dir, options, new_row(weld_path))
    if model is None:
        raise RuntimeError(f"{weld_path}: the model failed")
    machine = machine_for(None)
    phases = detect_phases(weld).boundaries
    return weld, residuals(weld, model, machine), phases, resolution_floors(machine)


def diagnose_one(weld_path: str, truth_path: str, db: str, cache_dir: str, settings: dict):
    """Diagnose one weld (simulation reused from ``cache_dir``) against its truth."""
    truth = json.loads(Path(truth_path).read_text())
    weld, res, phases, floors = weld_residuals(weld_path, cache_dir)
    limits = _limits(db, weld.component)
    d = diagnose_residuals(
        res, weld.time_s, phases, limits,
        settings=dataclasses.replace(limits.settings, **settings), floors=floors,
    )  # fmt: skip
    t = weld.time_s
    alarm = np.zeros(t.size, dtype=bool)
    for s in d.signals.values():
        alarm |= s.fault | s.spike_fault
    alarm_t = t[alarm]
    evs = events(truth)
    delays = []
    for a, b in evs:
        hit = alarm_t[(alarm_t >= a - EARLY_S) & (alarm_t <= b)]
        delays.append(float(hit[0] - a) if hit.size else None)
    first_event = evs[0][0] - EARLY_S if evs else math.inf
    return {
        "weld_id": weld.weld_id,
        "case": truth["case"],
        "status": d.status,
        "fault_case": d.fault_case,
        "candidates": [(c.fault_case, round(c.score, 3), dict(c.parts)) for c in d.candidates[:3]],
        "tripped": {
            s: {
                "t": x.first_trip_s,
                "phase": x.first_trip_phase,
                "ratio": round(x.peak_ratio, 2),
                "level": x.episodes.round(4).tolist(),
                "spike": x.spike_episodes.round(4).tolist(),
            }
            for s, x in d.signals.items()
            if x.tripped
        },  # fmt: skip
        "worst": max((round(x.peak_ratio, 3), s) for s, x in d.signals.items()),
        "worst_spike": max((round(x.spike_peak_ratio, 3), s) for s, x in d.signals.items()),
        "detect_s": float(alarm_t[0]) if alarm_t.size else None,
        "delays_s": delays,
        "pre_onset_alarm": bool(alarm_t.size and alarm_t[0] < first_event),
        "phases": phases,
    }


def diagnose_all(groups, db: Path, cache_dir: Path, settings: dict, jobs: int):
    """Records of every held-out and fault weld, by group."""
    tasks = [(key, str(w), str(tr)) for key, ws in groups.items() if key[0] != "train"
             for w, tr in ws]  # fmt: skip
    recs = Parallel(n_jobs=jobs)(
        delayed(diagnose_one)(w, tr, str(db), str(cache_dir), settings) for _, w, tr in tasks
    )
    out: dict[tuple[str, float], list] = {}
    for (key, _, _), r in zip(tasks, recs, strict=True):
        out.setdefault(key, []).append(r)
    return out


# ---------------------------------------------------------------------- metrics
def row_metrics(case: str, recs: list[dict]) -> dict[str, Any]:
    """Detection, isolation and delay figures of one fault case and magnitude."""
    n = len(recs)
    delays = [x for r in recs for x in r["delays_s"]]
    found = [x for x in delays if x is not None]
    return {
        "n": n,
        "detection": sum(r["status"] == "fault" for r in recs) / n,
        "isolation": sum(r["fault_case"] == case for r in recs) / n,
        "events": len(delays),
        "events_found": len(found) / len(delays) if delays else math.nan,
        "mean_delay_s": float(np.mean(found)) if found else math.nan,
        "max_delay_s": float(np.max(found)) if found else math.nan,
        "within_target": sum(x <= DELAY_TARGET_S for x in found) / len(delays) if delays else 0,
        "pre_onset": sum(r["pre_onset_alarm"] for r in recs) / n,
        "confused": sorted({r["fault_case"] or "unknown" for r in recs if r["fault_case"] != case}),
    }


def _ms(x: float) -> str:
    return "–" if math.isnan(x) else f"{1e3 * x:.0f}"


def _pct(x: float) -> str:
    return "–" if math.isnan(x) else f"{100 * x:.0f} %" if x in (0, 1) else f"{100 * x:.1f} %"


def _trips(rec: dict) -> str:
    return ", ".join(
        f"{s} at {v['t']:.3f} s ({v['phase']}, x{v['ratio']})" for s, v in rec["tripped"].items()
    )


def table(results, plan: Plan) -> str:
    """The benchmark's markdown table and summary lines."""
    healthy = results[("healthy", 0.0)]
    alarms = [r for r in healthy if r["status"] == "fault"]
    fa = len(alarms) / len(healthy)
    lines = [
        f"False alarm rate on {len(healthy)} held-out fault-free welds: **{_pct(fa)}** "
        f"({len(alarms)} welds)",
        *(
            f"- false alarm {r['weld_id']}: {r['fault_case'] or 'unknown'}, {_trips(r)}"
            for r in alarms
        ),  # fmt: skip
        "",
        "| fault | magnitude | welds | detected | isolated | false alarms | events found | "
        "mean delay [ms] | max delay [ms] | within 50 ms | alarms before onset | isolated as |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    smallest = []
    for case in CASES:
        det_ok, iso_ok = [], []
        for m in plan.magnitudes:
            x = row_metrics(case, results[(case, m)])
            confused = ", ".join(x["confused"]) or "–"
            lines.append(
                f"| {case} | {m:g} × | {x['n']} | {_pct(x['detection'])} | {_pct(x['isolation'])} "
                f"| {_pct(fa)} | {_pct(x['events_found'])} of {x['events']} "
                f"| {_ms(x['mean_delay_s'])} | {_ms(x['max_delay_s'])} | {_pct(x['within_target'])} "
                f"| {_pct(x['pre_onset'])} | {confused} |"
            )
            if x["detection"] >= DETECTED_SHARE:
                det_ok.append(m)
            if x["isolation"] >= DETECTED_SHARE:
                iso_ok.append(m)
        smallest.append(
            f"- {case}: smallest magnitude detected in ≥ {DETECTED_SHARE:.0%} of welds: "
            f"{min(det_ok):g} ×"
            if det_ok
            else f"- {case}: detected at no magnitude tried"
        )
        smallest[-1] += f", correctly isolated: {min(iso_ok):g} ×" if iso_ok else ", isolated: none"
    return "\n".join(lines + [""] + smallest)


def write_doc(path: Path, text: str) -> None:
    """Replace the generated section of ``path`` (between the markers) with ``text``."""
    block = f"{DOC_BEGIN}\n{text}\n{DOC_END}"
    old = path.read_text() if path.exists() else f"# FDI benchmark\n\n{DOC_BEGIN}\n{DOC_END}\n"
    head, _, rest = old.partition(DOC_BEGIN)
    _, _, tail = rest.partition(DOC_END)
    path.write_text(head + block + tail)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, help="folder for archives and limits (reused); default temp")
    p.add_argument("--quick", action="store_true", help="small run: 20/30 welds, 3 per case")
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--train", type=int, default=20)
    p.add_argument("--healthy", type=int, default=300)
    p.add_argument("--per-case", type=int, default=10)
    p.add_argument("--magnitudes", default="0.25,0.5,1,2")
    p.add_argument("--component", default="blisk-a")
    p.add_argument("--machine-id", default="LF60-1")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a LimitSettings field (margin, persistence_s, screen_z, ...)")  # fmt: skip
    p.add_argument("--records", type=Path, help="write every weld's record as JSON Lines")
    p.add_argument("--write-doc", type=Path, help="put the table into this markdown file")
    a = p.parse_args()
    if a.quick:
        a.train, a.healthy, a.per_case, a.magnitudes = 20, 30, 3, "0.5,1"
    overrides = {
        k: type(getattr(LimitSettings(), k))(v) for k, v in (s.split("=", 1) for s in a.set)
    }
    plan = Plan(a.seed, a.train, a.healthy, a.per_case,
                tuple(float(m) for m in a.magnitudes.split(",")), a.component, a.machine_id)  # fmt: skip
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="lfw-fdi-") as tmp:
        root = a.out or Path(tmp)
        groups = make_archives(root / f"seed-{plan.seed}", plan, a.jobs)
        t1 = time.perf_counter()
        print(f"archives ready ({t1 - t0:.0f} s)", file=sys.stderr, flush=True)
        db = root / f"seed-{plan.seed}" / "limits"
        built = build_from_archive(
            [w for w, _ in groups[("train", 0.0)]], db, SimulateOptions(),
            settings=dataclasses.replace(LimitSettings(), **overrides), rebuild=True, jobs=a.jobs,
        ).reports[0]  # fmt: skip
        screened = "; ".join(f"{w}: {why}" for w, why in built.screened_out) or "none"
        t2 = time.perf_counter()
        print(f"limits built ({t2 - t1:.0f} s)", file=sys.stderr, flush=True)
        results = diagnose_all(
            groups, db, root / f"seed-{plan.seed}" / "model-cache", overrides, a.jobs
        )
        t3 = time.perf_counter()
    command = "python benchmarks/fdi.py " + " ".join(sys.argv[1:])
    s = dataclasses.replace(LimitSettings(), **overrides)
    text = "\n".join([
        f"Command: `{command}` (seed {plan.seed}; {t3 - t0:.0f} s wall on {a.jobs} shared cores, "
        f"diagnosis {t3 - t2:.0f} s).",
        "",
        f"Limits: {built.n_welds} of {plan.train} nominal {plan.component} welds on machine "
        f"{plan.machine_id} accepted; screened out: {screened}. Settings: margin {s.margin}, "
        f"spike margin {s.spike_margin}, persistence {1e3 * s.persistence_s:g} ms, "
        f"min score {s.min_score}.",
        "",
        table(results, plan),
    ])  # fmt: skip
    print(text)
    if a.records:
        with a.records.open("w") as f:
            for (group, m), recs in results.items():
                for r in recs:
                    f.write(json.dumps({"group": group, "magnitude": m, **r}) + "\n")
    if a.write_doc:
        write_doc(a.write_doc, text)


if __name__ == "__main__":
    # run as the importable module ``fdi`` so joblib's workers find its functions by name
    # (the script's folder is on sys.path, and loky passes sys.path to its workers)
    import fdi

    fdi.main()
