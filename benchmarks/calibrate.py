"""Calibration on a plant whose assumed parameters are moved 10-30 % (issue 11, item 6).

    python benchmarks/calibrate.py                  # 8 welds of 6 s, 2 held out, 2 jobs
    python benchmarks/calibrate.py --archive DIR    # reuse (or write) the archive in DIR
    python benchmarks/calibrate.py --archive DIR --params +terms.sensor-gain.position_gain

Writes a ``moved-plant`` archive (``lfwbatch synth``; true values in truth/, which
calibration never reads), calibrates the packaged sheet to it with the default parameter
set, and prints side by side with the issue's targets:

- recovered vs true value per parameter, the identifiable set and the others' reasons;
- NRMSE per signal with the prior, the calibrated and the true values on the split's
  held-out welds (what the CLI reports), and the part of it above the fit's low-pass
  (``CUTOFF_HZ``: what the objective never sees);
- the same on ``--independent`` more welds of the same plant that the fit never saw
  (``DIR/independent/``: the same seed, so the same moved values and machine, and the
  case's next per-weld seeds, the archive's components in turn). Two held-out welds are
  one draw of the weld-to-weld variation (each weld's own friction): their score is
  mostly that draw, while a dozen welds average it out;
- wall time of the calibration and the machine load (``os.getloadavg``);
- the finite-difference check behind ``FD_STEP`` (difference quotients of the residual
  vector at steps 1e-1 ... 1e-6 for the cage mass and the bulk modulus on one weld).

"What the true values give" (the target's denominator, column ``true``) is the plant's
true sheet: the moved values of truth/case.json and the plant's position-feedback gain
(truth/WELD.json, ``terms.sensor-gain.position_gain``), with the weld friction at the
plant's population value, not at any weld's own. Column ``true, fit mu`` has the weld
friction at the fit welds' mean instead (what a fit from these welds can know at best).
Left out of ``true`` because the model has no term for them: the plant's sensor
calibration of the recorded channels (gains up to a few tenths of a percent), the load
cell's gain, the supply setting.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.signal import sosfiltfilt

from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.calibrate import CalibrateOptions, calibrate
from lfwbatch.calibrate.evaluate import model_at, prepared
from lfwbatch.calibrate.residual import CUTOFF_HZ, residual_vector, weld_residual
from lfwbatch.calibrate.split import Score, score
from lfwbatch.machine import load_machine
from lfwbatch.synth.archive import synthesize, write_specs
from lfwbatch.synth.cases import case_specs
from lfwbatch.synth.moved import CASE

TARGET_WITHIN = 0.05  # identifiable: within 5 % of the truth ...
TARGET_INTERVAL = 0.10  # ... or the truth inside an interval no wider than +-10 %
TARGET_NRMSE_RATIO = 1.10  # held-out NRMSE within 10 % of what the true values give
TARGET_WALL_S = 120.0  # 8 welds of 6 s on the 2-core machine
#: The plant's per-weld friction factors (truth/WELD.json) and the sheet keys they scale.
FRICTION_FACTORS = {"mu_max": "weld.mu_max", "mu_v0": "weld.v0", "mu_falling": "weld.falling_slope",
                    "mu_floor": "weld.mu_floor"}  # fmt: skip
FD_KEYS = ("mechanics.inner_cage_tooling_mass", "fluid.bulk_modulus")
#: The model's name of the plant's position-feedback gain (truth/WELD.json).
POSITION_GAIN = "terms.sensor-gain.position_gain"


def load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def archive(folder: Path, n: int, seed: int, jobs: int) -> tuple[list[Path], dict[str, float]]:
    """The archive's weld files and the plant's true sheet values (module docstring)."""
    case = folder / "truth" / "case.json"
    if not case.exists():
        synthesize(folder, CASE, n=n, seed=seed, jobs=jobs)
    doc = json.loads(case.read_text())
    files = [folder / w["file"] for w in doc["welds"]]
    truth = {k: v["true"] for k, v in doc["moved_parameters"].items()}
    first = json.loads((folder / "truth" / f"{doc['welds'][0]['weld_id']}.json").read_text())
    truth[POSITION_GAIN] = first["machine"]["plant_parameters"]["position_gain"]
    return files, truth


def independent(folder: Path, n: int, jobs: int) -> list[Path]:
    """``n`` more welds of the archive's plant in ``folder/independent`` (written once):
    the archive's seed, so the same moved values and machine; the case's per-weld seeds
    after the archive's own (weld k of the archive is seed k, these are N ... N + n - 1),
    so no weld shares a draw with the fit; the archive's components in turn."""
    out = folder / "independent"
    doc = json.loads((folder / "truth" / "case.json").read_text())
    base = len(doc["welds"])
    comps = list(dict.fromkeys(w["component"] for w in doc["welds"]))
    machine = load_machine()
    by_comp = {c: case_specs(CASE, machine, n=base + n, seed=doc["seed"], component=c)
               for c in comps}  # fmt: skip
    specs = [by_comp[comps[j % len(comps)]][base + j] for j in range(n)]
    assert not {s.weld_id for s in specs} & {w["weld_id"] for w in doc["welds"]}
    files = [out / "welds" / f"{s.weld_id}.parquet" for s in specs]
    if not all(f.exists() for f in files):
        files = [w.weld_path for w in write_specs(specs, out, machine, jobs=jobs)]
    return files


def sample_friction(
    folder: Path, weld_ids: tuple[str, ...], truth: dict[str, float]
) -> dict[str, float]:
    """The weld-friction constants at the mean of ``weld_ids``' own factors (truth/): what
    the true values would be if the plant's weld friction were these welds' average."""
    machine = load_machine()
    out = {}
    for factor, key in FRICTION_FACTORS.items():
        mean = np.mean(
            [json.loads((folder / "truth" / f"{w}.json").read_text())["friction_factors"][factor]
             for w in weld_ids]
        )  # fmt: skip
        plant = truth.get(key, float(getattr(machine.weld, key.split(".")[1])))
        out[key] = plant * float(mean)
    return out


def bands(held: list, runs: Score) -> dict[str, tuple[float, float]]:
    """Per signal, (below, above) the fit's low-pass: NRMSE [fraction] of recording − model
    low-passed as the residual vector is, and of the rest, pooled over the held-out welds
    like :func:`lfwbatch.calibrate.split.score`."""
    err2: dict[str, np.ndarray] = {}
    act2: dict[str, float] = {}
    for prep, run in zip(held, runs.runs, strict=True):
        t = prep.weld.time_s
        for s in prep.plan.signals:
            a = np.asarray(prep.weld[s], dtype=float)
            ok = np.isfinite(a)
            e = np.interp(t, t[ok], a[ok]) - np.asarray(run.channels[s], dtype=float)
            low = sosfiltfilt(prep.plan.sos, e)
            err2[s] = err2.get(s, np.zeros(2)) + [np.sum(low[ok] ** 2), np.sum((e - low)[ok] ** 2)]
            act2[s] = act2.get(s, 0.0) + float(np.sum(a[ok] ** 2))
    return {s: tuple(np.sqrt(e / act2[s])) for s, e in err2.items()}  # type: ignore[misc]


def fd_check(path: Path) -> None:
    options = SimulateOptions()
    machine = load_machine()
    prep = prepared(str(path), options)

    def r(values: dict[str, float], high: bool) -> np.ndarray:
        run = model_at(prep.weld, machine, values, options, prep.forging_start_s)
        if not high:
            return residual_vector(prep.plan, run.channels)
        return weld_residual(prep.plan, run.channels, "", True)[0][prep.plan.size() :]

    print(f"\nfinite differences on weld {prep.weld.weld_id} (norm of dr/dx, x = value/prior), "
          "of the low bands and of the accelerometer's band above the low-pass:")  # fmt: skip
    for key in FD_KEYS:
        section, field = key.split(".")
        prior = float(getattr(getattr(machine, section), field))
        for high in (False, True):
            r0 = r({}, high)
            row = []
            for h in (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6):
                dr = r({key: prior * (1 + h)}, high) - r0
                row.append(f"{h:.0e}: {np.linalg.norm(dr) / h:.4g}")
            central = (r({key: prior * 1.01}, high) - r({key: prior * 0.99}, high)) / 0.02
            print(f"  {key:36s} {'high' if high else 'low ':4s} " + "  ".join(row)
                  + f"  central 1e-2: {np.linalg.norm(central):.4g}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--archive", type=Path, default=None)
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument(
        "--held-out",
        type=int,
        default=None,
        help="welds held out (default: calibrate's own, a quarter)",
    )
    ap.add_argument("--independent", type=int, default=12, help="welds of the same plant")
    ap.add_argument("--params", default=None, help="as calibrate's --params (NAME,...; +NAME)")
    ap.add_argument("--no-fd", action="store_true", help="skip the finite-difference check")
    args = ap.parse_args()
    folder = args.archive or Path(tempfile.mkdtemp(prefix="lfw-calibrate-"))
    files, truth = archive(folder, args.n, args.seed, args.jobs)
    others = independent(folder, args.independent, args.jobs)
    print(f"archive {folder}: {len(files)} moved-plant welds, {len(others)} more of the same "
          f"plant in {folder / 'independent'}; {load()}")  # fmt: skip
    params = None if args.params is None else tuple(args.params.split(","))
    options = CalibrateOptions(params=params, held_out=args.held_out, jobs=args.jobs)
    t0, c0 = time.perf_counter(), time.process_time()
    result = calibrate(files, folder / "calibrated.toml", options, say=lambda s: print("  " + s))
    wall, main_cpu = time.perf_counter() - t0, time.process_time() - c0
    print(
        f"calibration wall time {wall:.1f} s, {result.runs} model runs in the fit taking "
        f"{result.cpu_s:.1f} s of CPU in the workers ({1e3 * result.cpu_s / max(result.runs, 1):.0f} "
        f"ms per run), {main_cpu:.1f} s in the main process; {load()}"
    )

    print(f"\n{'parameter':44s} {'prior':>10s} {'true':>10s} {'value':>10s} {'error':>8s}  verdict")
    ok_params = True
    for p in result.parameters:
        true = truth.get(p.name, p.prior)
        err = p.value / true - 1.0 if true != 0 else p.value
        if p.identifiable:
            lo, hi = p.ci95
            inside = lo <= true <= hi and (hi - lo) / 2 <= TARGET_INTERVAL * abs(p.value)
            good = abs(err) <= TARGET_WITHIN or inside
            ok_params &= good
            verdict = f"identifiable, ci95 [{lo:.4g}, {hi:.4g}] {'PASS' if good else 'MISS'}"
        elif p.stands_in_for:
            verdict = (
                f"stand-in (not identifiable by itself) for {', '.join(p.stands_in_for)} "
                f"({', '.join('moved' if n in truth else 'at sheet value' for n in p.stands_in_for)})"
            )
        elif p.trades_with:
            lo, hi = p.ci95
            verdict = (
                f"trade-off (not identifiable) with {', '.join(p.trades_with)}, fitted, ci95 "
                f"[{lo:.4g}, {hi:.4g}] {'holds' if lo <= true <= hi else 'misses'} the truth"
            )
        else:
            verdict = (
                f"not identifiable ({'moved' if p.name in truth else 'at sheet value'}): "
                + p.reason
            )
        print(
            f"{p.name:44s} {p.prior:10.4g} {true:10.4g} {p.value:10.4g} {100 * err:7.2f}%  {verdict}"
        )
    a = result.assessment
    for name in (n for n in a.correlation_names if n.startswith("terms.")) if a else ():
        i = a.correlation_names.index(name)
        r = sorted(
            (
                (abs(v), v, n)
                for n, v in zip(a.correlation_names, a.correlation[i], strict=True)
                if n != name
            ),
            reverse=True,
        )
        print(f"{name} correlates most with " + ", ".join(f"{n} (r = {v:+.2f})"
                                                         for _, v, n in r[:3]))  # fmt: skip
    print(f"target: every identifiable parameter within {100 * TARGET_WITHIN:.0f} % of its true "
          f"value (or truth inside an interval <= +-{100 * TARGET_INTERVAL:.0f} %): "
          f"{'PASS' if ok_params else 'MISS'}")  # fmt: skip

    machine = load_machine()
    calibrated = {p.name: p.value for p in result.parameters if p.fitted}
    held = [prepared(str(f), options.simulate) for f in files]
    held = [p for p in held if p.weld.weld_id in result.welds_held_out]
    true_score = score(held, machine, truth, options.simulate)
    sample = {**truth, **sample_friction(folder, result.welds_fit, truth)}
    sample_score = score(held, machine, sample, options.simulate)
    print(f"\nheld-out NRMSE ({', '.join(result.welds_held_out)}), thesis eq 1; 'true, fit mu':")
    print("the true values with the weld friction at the fit welds' own mean (no fit can know")
    print("the plant's mean better than its welds' sample; the held-out welds have their own):")
    print(f"{'signal':20s} {'prior':>9s} {'calibrated':>11s} {'true':>9s} {'cal/true':>9s} "
          f"{'true, fit mu':>13s}")  # fmt: skip
    worst = 0.0
    for s, before in result.before.nrmse.items():
        after, best = result.after.nrmse[s], true_score.nrmse[s]
        worst = max(worst, after / best)
        print(
            f"{s:20s} {100 * before:8.3f}% {100 * after:10.3f}% {100 * best:8.3f}% "
            f"{after / best:9.3f} {100 * sample_score.nrmse[s]:12.3f}%"
        )
    print(
        f"target on the split's {len(held)} held-out welds: calibrated/true <= "
        f"{TARGET_NRMSE_RATIO} for every signal: worst {worst:.3f} "
        f"{'PASS' if worst <= TARGET_NRMSE_RATIO else 'MISS'}"
    )
    split = [bands(held, sc) for sc in (result.after, true_score, sample_score)]
    print(f"\nthe same NRMSE below / above the fit's {CUTOFF_HZ:.0f} Hz low-pass (the first fit "
          "sees only the part below; the later ones the acceleration's part above too):")  # fmt: skip
    print(f"{'signal':20s} {'calibrated':>17s} {'true':>17s} {'true, fit mu':>17s} "
          f"{'cal/true below':>15s}")  # fmt: skip
    for s in split[0]:
        cells = "".join(f" {100 * lo:7.3f}/{100 * hi:7.3f}%" for lo, hi in (b[s] for b in split))
        print(f"{s:20s}{cells} {split[0][s][0] / split[1][s][0]:15.3f}")

    more = [prepared(str(f), options.simulate) for f in others]
    at = {k: score(more, machine, v, options.simulate)
          for k, v in (("prior", {}), ("calibrated", calibrated), ("true", truth),
                       ("true, fit mu", sample))}  # fmt: skip
    parts = [bands(more, at[k]) for k in ("calibrated", "true")]
    print(f"\nNRMSE on {len(more)} independent welds of the same plant (never seen by the fit; "
          f"{', '.join(sorted({p.weld.component for p in more}))}), and below / above "
          f"{CUTOFF_HZ:.0f} Hz:")  # fmt: skip
    print(f"{'signal':20s} {'prior':>9s} {'calibrated':>11s} {'true':>9s} {'cal/true':>9s} "
          f"{'calibrated':>17s} {'true':>17s} {'fit mu/true':>12s}")  # fmt: skip
    worst_more, floor = 0.0, 0.0
    for s, before in at["prior"].nrmse.items():
        after, best = at["calibrated"].nrmse[s], at["true"].nrmse[s]
        oracle = at["true, fit mu"].nrmse[s] / best
        worst_more, floor = max(worst_more, after / best), max(floor, oracle)
        cells = "".join(f" {100 * lo:7.3f}/{100 * hi:7.3f}%" for lo, hi in (b[s] for b in parts))
        print(f"{s:20s} {100 * before:8.3f}% {100 * after:10.3f}% {100 * best:8.3f}% "
              f"{after / best:9.3f}{cells} {oracle:12.3f}")  # fmt: skip
    print(
        f"target on the {len(more)} independent welds: calibrated/true <= {TARGET_NRMSE_RATIO} "
        f"for every signal: worst {worst_more:.3f} "
        f"{'PASS' if worst_more <= TARGET_NRMSE_RATIO else 'MISS'}; the true machine with the "
        f"weld friction at the fit welds' mean ('fit mu/true': what the fit welds' sample of "
        f"the weld friction allows at best) scores {floor:.3f} at worst"
    )
    print(f"sheet written: {result.written} ({folder / 'calibrated.toml'})")
    print(
        f"\ntarget: wall time <= {TARGET_WALL_S:.0f} s for 8 welds of 6 s on 2 cores: "
        f"{wall:.1f} s {'PASS' if wall <= TARGET_WALL_S else 'MISS'} ({load()})"
    )
    if not args.no_fd:
        fd_check(files[0])


if __name__ == "__main__":
    main()
