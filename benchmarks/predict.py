"""Fault-prediction benchmark on synthetic wear trends and wear-free archives (issue 13, item 5).

    python benchmarks/predict.py                 # 3 trends x 240 welds, 5 machines x 3 months
    python benchmarks/predict.py --quick         # 2 trends x 240 welds, 4 machines x 3 months
    python benchmarks/predict.py --records /tmp/predict.jsonl   # keep per-weld rows, reuse

Welds are made in-process by the synthetic plant (``lfwbatch.synth``: valve A wears 3 x
faster than B, the wear accelerating over the trend; welds at a production rate over
working days) and go through the same library calls as ``lfwbatch predict``
(:func:`lfwbatch.predict.flows.flow_difference` per weld,
:func:`lfwbatch.predict.machine.predict_machine` per machine). The truth (true wear per
weld, the weld at which the plant's hold goes unstable) comes from the synthetic plant
and is used only to score.

1. **Wear trends** (seeds ``--seed`` + 1, 2, ...; never the seeds the method was developed
   on, 5 and 11): the site's limit is the flow difference at which the instability starts
   (the median change from the baseline, beyond its noise floor, over the blisk around the
   true instability weld, as a site would read it off its previous instability). Forecasts are
   made after every blisk (24 welds) with only the welds so far: the first ``warning``, its
   lead before the instability weld (target >= 20 % of the trend's length), the forecast's
   error there (target within +-15 % of the instability weld index), and the PHM08 score
   of every forecast made before the instability (d = forecast - true weld; late costs
   exp(d/10) - 1, early exp(-d/13) - 1; mean per forecast). Rank correlation of the per-weld
   flow difference (its change from the baseline) with the true wear over the second half of
   each trend (target >= 0.9).
2. **Wear-free archives**: machines x months of nominal welds with the default learnt limit;
   a machine-month is a false warning when any forecast made after a blisk in that month
   says ``warning`` or ``out_of_limit`` (target <= 1 % of machine-months). Only months with
   at least one forecast count (the first ~60 welds only build the baseline).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
from joblib import Parallel, delayed
from scipy.stats import spearmanr

from lfwbatch.machine import load_machine
from lfwbatch.predict.flows import flow_difference
from lfwbatch.predict.machine import (
    MIN_FORECAST_WELDS,
    LimitSpec,
    PredictSettings,
    predict_machine,
)
from lfwbatch.synth.cases import BLADES_PER_BLISK, case_specs
from lfwbatch.synth.generate import WeldSpec, generate_weld
from lfwbatch.synth.instability import wear_trend_truth

DURATION_SCALE = 0.5  # shorter conditioning, burn-off and forging; ramps as recorded
FREE_DURATION_SCALE = 0.35  # wear-free archives: many more welds
TREND_BLISKS_PER_DAY = 2.0
FREE_BLISKS_PER_DAY = 0.1  # about 2 blisks (53 welds) a month per machine


def weld_row(spec: WeldSpec) -> dict[str, Any]:
    """One synthetic weld through the sub-model: its row (and its true wear)."""
    machine = load_machine()
    weld, _ = generate_weld(spec, machine)
    fd = flow_difference(weld, machine)
    return {
        "machine_id": spec.machine_id, "weld_id": spec.weld_id, "started_at": spec.started_at,
        "status": "ok", "flow_diff_mean_l_min": fd.mean_l_min,
        "flow_diff_rms_l_min": fd.rms_l_min, "flow_diff_inphase_l_min": fd.inphase_l_min,
        "flow_diff_quadrature_l_min": fd.quadrature_l_min, "wear": spec.wear or 0.0,
    }  # fmt: skip


def rows_for(
    specs: list[WeldSpec], jobs: int, cache: dict[str, dict], records: Path | None = None
) -> list[dict[str, Any]]:
    """The rows of ``specs``, made where ``cache`` lacks them (appended to ``records``)."""
    todo = [s for s in specs if s.weld_id not in cache]
    made = Parallel(n_jobs=jobs)(delayed(weld_row)(s) for s in todo)
    for row in made:
        cache[row["weld_id"]] = row
    if records is not None and made:
        with records.open("a", encoding="utf-8") as f:
            f.writelines(json.dumps(r) + "\n" for r in made)
    return [cache[s.weld_id] for s in specs]


def phm08(d: float) -> float:
    """PHM08 asymmetric score of one forecast error ``d`` [welds] (late: d > 0)."""
    return math.exp(d / 10.0) - 1.0 if d > 0 else math.exp(-d / 13.0) - 1.0


def trend_case(
    seed: int, n: int, jobs: int, cache: dict[str, dict], records: Path | None
) -> dict[str, Any]:
    machine = load_machine()
    specs = case_specs(
        "wear-trend", machine, n=n, seed=seed, component="blisk-a",
        machine_id=f"LF60-T{seed}", duration_scale=DURATION_SCALE,
        blisks_per_day=TREND_BLISKS_PER_DAY,
    )  # fmt: skip
    truth = wear_trend_truth(specs, machine)
    inst = truth["instability_weld_index"]
    rows = rows_for(specs, jobs, cache, records)
    full = predict_machine(rows[0]["machine_id"], rows)  # the change per weld, all welds
    y = np.array([r["change_l_min"] - r["baseline_l_min"] for r in full.welds])
    wear = np.array([r["wear"] for r in rows])
    half = n // 2
    rho = float(spearmanr(y[half:], wear[half:]).correlation)
    out: dict[str, Any] = {"seed": seed, "n": n, "instability": inst, "rank_correlation": rho}
    if inst is None:
        out["note"] = "the plant stayed stable: no instability weld"
        return out
    b = BLADES_PER_BLISK
    limit = float(np.median(y[max(inst - b // 2, 0) : inst + b // 2]))
    out["limit_l_min"] = limit
    if not limit > 0:
        out["note"] = "the flow difference had not grown above its baseline at the instability"
        return out
    settings = PredictSettings(limit=LimitSpec(limit, "--limit"))
    forecasts = []
    first_warning = None
    for k in range(settings.trend.baseline_welds + b, inst + 1, b):
        p = predict_machine(rows[0]["machine_id"], rows[:k], settings=settings)
        forecasts.append((k, p.status, p.forecast_weld))
        if first_warning is None and p.status in ("warning", "out_of_limit"):
            first_warning = (k - 1, p.status, p.forecast_weld)
    scores = [phm08(f - inst) for _, _, f in forecasts if f is not None]
    out.update(forecasts=forecasts,
               phm08_mean=float(np.mean(scores)) if scores else None)  # fmt: skip
    if first_warning is not None:
        weld, status, fw = first_warning
        out.update(
            first_warning_weld=weld, first_status=status, forecast_at_warning=fw,
            lead_welds=inst - weld, lead_fraction=(inst - weld) / n,
            forecast_error=None if fw is None else (fw - inst) / inst,
        )  # fmt: skip
    return out


def free_case(
    machine_id: str, months: int, seed: int, jobs: int, cache: dict[str, dict], records
) -> dict[str, Any]:
    machine = load_machine()
    n = int(months * 21.7 * FREE_BLISKS_PER_DAY * BLADES_PER_BLISK)
    specs = case_specs(
        "nominal", machine, n=n, seed=seed, component="blisk-a", machine_id=machine_id,
        duration_scale=FREE_DURATION_SCALE, blisks_per_day=FREE_BLISKS_PER_DAY,
    )  # fmt: skip
    rows = rows_for(specs, jobs, cache, records)
    start = datetime.fromisoformat(rows[0]["started_at"])
    flagged: dict[int, bool] = {}
    settings = PredictSettings()
    needed = settings.trend.baseline_welds + MIN_FORECAST_WELDS
    for k in range(BLADES_PER_BLISK, n + 1, BLADES_PER_BLISK):
        if k < needed:
            continue  # no forecast yet: such months would only pad the denominator
        month = int((datetime.fromisoformat(rows[k - 1]["started_at"]) - start).days // 30.44)
        p = predict_machine(machine_id, rows[:k], settings=settings)
        flagged[month] = flagged.get(month, False) or p.status != "ok"
    return {"machine_id": machine_id, "welds": n, "months": len(flagged),
            "false_months": sum(flagged.values())}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--records", type=Path, help="JSON Lines cache of per-weld rows")
    ap.add_argument("--trends", type=int, help="number of wear trends")
    ap.add_argument("--machines", type=int, help="number of wear-free machines")
    ap.add_argument("--months", type=int, help="months of each wear-free machine")
    args = ap.parse_args(argv)
    trends, n, machines, months = (2, 240, 4, 3) if args.quick else (3, 240, 5, 3)
    trends = args.trends if args.trends is not None else trends
    machines = args.machines if args.machines is not None else machines
    months = args.months if args.months is not None else months
    cache: dict[str, dict] = {}
    if args.records and args.records.exists():
        for line in args.records.read_text().splitlines():
            r = json.loads(line)
            cache[r["weld_id"]] = r
    t0 = time.time()
    load = os.getloadavg()
    results = [
        trend_case(args.seed + i + 1, n, args.jobs, cache, args.records) for i in range(trends)
    ]
    free = [
        free_case(
            f"LF60-F{args.seed + i}", months, args.seed + 100 + i, args.jobs, cache, args.records
        )
        for i in range(machines)
    ]
    print(f"predict benchmark: {trends} wear trends x {n} welds, {machines} wear-free machines "
          f"x {months} months; seed {args.seed}; load average at start {load[0]:.1f}, "
          f"{time.time() - t0:.0f} s")  # fmt: skip
    print(f"{'trend':>6} {'inst.':>5} {'limit':>7} {'1st warn':>8} {'lead':>11} "
          f"{'forecast':>8} {'error':>7} {'PHM08':>8} {'rho(2nd half)':>13}")  # fmt: skip
    for r in results:
        lead = (
            f"{r.get('lead_welds', '-')} ({100 * r['lead_fraction']:.0f} %)"
            if "lead_fraction" in r
            else "-"
        )
        err = f"{100 * r['forecast_error']:+.1f} %" if r.get("forecast_error") is not None else "-"
        print(f"{r['seed']:>6} {str(r['instability']):>5} {r.get('limit_l_min', float('nan')):>7.3f} "
              f"{str(r.get('first_warning_weld', '-')):>8} {lead:>11} "
              f"{str(r.get('forecast_at_warning', '-')):>8} {err:>7} "
              f"{r.get('phm08_mean') or float('nan'):>8.2f} {r['rank_correlation']:>13.3f}")  # fmt: skip
    false = sum(f["false_months"] for f in free)
    total = sum(f["months"] for f in free)
    leads = [r["lead_fraction"] for r in results if "lead_fraction" in r]
    errs = [abs(r["forecast_error"]) for r in results if r.get("forecast_error") is not None]
    rhos = [r["rank_correlation"] for r in results]
    print()
    print(f"{'figure':<58} {'measured':>16} {'target':>10}")
    print(f"{'warning lead before the instability (worst trend)':<58} "
          f"{100 * min(leads) if leads else float('nan'):>14.0f} % {'>= 20 %':>10}")  # fmt: skip
    print(f"{'forecast error at the first warning (worst trend)':<58} "
          f"{100 * max(errs) if errs else float('nan'):>14.1f} % {'<= 15 %':>10}")  # fmt: skip
    print(f"{'rank correlation with true wear, 2nd half (worst trend)':<58} "
          f"{min(rhos) if rhos else float('nan'):>16.3f} {'>= 0.9':>10}")  # fmt: skip
    print(
        f"{'PHM08 score per forecast (mean over trends)':<58} "
        f"{np.nanmean([r.get('phm08_mean') or np.nan for r in results]):>16.2f} {'(lower)':>10}"
    )
    print(
        f"{'false warnings, wear-free machine-months with a forecast':<58} "
        f"{false:>7d} of {total:<5d}   {'<= 1 %':>10}"
    )
    print(
        f"  ({100 * false / max(total, 1):.1f} %; with {total} machine-months a rate below "
        f"{100 / max(total, 1):.1f} % cannot be resolved)"
    )
    missed = []
    if results and (not leads or min(leads) < 0.2):
        missed.append("lead")
    if results and (not errs or max(errs) > 0.15):
        missed.append("forecast error")
    if rhos and min(rhos) < 0.9:
        missed.append("rank correlation")
    if total and false / total > 0.01:
        missed.append("false warnings")
    print("targets missed: " + (", ".join(missed) if missed else "none"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
