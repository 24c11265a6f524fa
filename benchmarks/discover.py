"""Missing-physics discovery, proved blind (issue 12): one concealed plant effect per
archive, and archives without one.

For every effect of the synthetic plant (:data:`lfwbatch.synth.effects.EFFECTS`) an
archive of N blisk-a welds is made with that effect at magnitude M (default 4: the plant's
magnitude 1 keeps each footprint below a tenth of the signal's std; at 4 the affected
signals' NRMSE reaches the 10-40 % of the thesis's Table 6), plus the ``nominal`` archive
(machine spread and weld-to-weld variation, no effect) with the same seed, so its welds are
the effect archives' twins sample by sample (same variation, same noise). ``lfwbatch
discover`` runs on the weld files only; this script alone reads truth/ to score it:

- named top-1: the first finding's effect is the one the plant has (for an effect the
  library has no term for, "unexplained" is the right answer);
- share explained: of the located mismatch energy on the held-out welds;
- held-out NRMSE of the most affected signal before -> after, and the part of it the effect
  causes: NRMSE on the effect welds minus NRMSE of the same model on the twin nominal welds
  (target: down by at least half); beside it the same with contact and forging compared
  by spectrum, as discovery locates (a hunting in forging that the model has, but not in
  step with the recording, can only grow the sample-wise NRMSE: the plant's own friction
  values do that too);
- fitted parameter vs truth (target: within 25 %); wall time (target: 10 min, 12 welds);
- what each phase with at least a tenth of a fit's information alone makes of the
  candidate's magnitude, as a ratio to the fit (rule 6 of ``lfwbatch.discover.accept``),
  for every candidate fitted.

Side by side, a generic baseline as a user of a sparse-regression library would set it up:
PySINDy (the ``test`` extra; skipped with a note when it is not installed) fitting the
residual of the most affected signal from the model's states, scored on the same held-out
welds. Figures are from the synthetic plant.

    python benchmarks/discover.py [--out DIR] [--n 10] [--magnitude 4] [--jobs 2]
        [--effects a,b] [--no-calibrate] [--skip-nominal] [--moved SEED [--calibrate-first]]
        [--calibrate-params NAME,...]

``--moved SEED``: every archive's plant is a machine the sheet does not describe, its
assumed values moved 10-30 % as in ``lfwbatch synth --case moved-plant --seed SEED``
(cage mass, guide friction, bulk modulus, 4th-stage flow gain, pilot natural frequency,
actuator leakage, peak weld friction, pre-charges), beside the effect; archives under
``DIR/moved-SEED/``. ``--calibrate-first`` runs ``lfwbatch calibrate`` (its default set)
on discovery's own training welds first and gives discovery its sheet (``--machine``),
the workflow docs/discover.md gives for a machine the tool has not seen.
``--calibrate-params`` sets the values discovery's own calibration step fits (its
``calibrate_params``; default ``lfwbatch.discover.run.CALIBRATE_PARAMS``), to compare sets.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from lfwbatch.calibrate import CalibrateOptions, calibrate
from lfwbatch.discover import DiscoverOptions, discover, engine
from lfwbatch.discover.library import library
from lfwbatch.discover.locate import pooled_nrmse, weld_cells
from lfwbatch.discover.run import CALIBRATE_PARAMS, split_welds
from lfwbatch.io.recording import find_weld_files
from lfwbatch.machine import Machine, load_machine
from lfwbatch.synth.archive import synthesize
from lfwbatch.synth.effects import EFFECTS
from lfwbatch.synth.moved import moved_values

#: The library's effect id for each plant effect (None: the library has no such term, so
#: "unexplained" is the right answer).
EXPECTED = {
    "compliance": "structural-compliance", "seal-friction": "seal-friction",
    "valve-viscous": "spool-friction", "spool-lap": "spool-overlap",
    "valve-hysteresis": "valve-hysteresis", "flow-force": "flow-force",
    "cross-port-bleed": "actuator-leakage", "supply-drop": "supply-pressure-drop",
    "resonator-friction": "resonator-piston-friction",
    "weld-hysteresis": "weld-friction-hysteresis", "resonator-offset": "sensor-offset",
    "pressure-sensor-lag": "pressure-sensor-lag",
}  # fmt: skip


def _rated() -> float:
    m = load_machine()
    return sum(m.stage("fourth_stage", v).rated_flow for v in ("valve_a", "valve_b"))


#: (model parameter, its true value from the plant's entries) per plant effect.
TRUTH = {
    "spool-lap": ("fourth_stage.overlap", lambda e: 100 * e["lap_a"]),
    "valve-hysteresis": ("third_stage.hysteresis", lambda e: 200 * e["hysteresis_a"]),
    "flow-force": ("fourth_stage.flow_force_per_land_1", lambda e: e["flow_force_n_pa"]),
    "supply-drop": ("supply.supply_pressure_drop", lambda e: e["supply_drop_pa_s2_m6"] * _rated() ** 2),
    "seal-friction": ("terms.seal-friction.coulomb_n", lambda e: e["seal_coulomb_n"]),
    "resonator-offset": ("terms.sensor-offset.resonator_x1_m", lambda e: e["resonator_x1_offset_m"]),
    "pressure-sensor-lag": ("terms.pressure-sensor-lag.tau_s", lambda e: e["pressure_sensor_tau_s"]),
    "weld-hysteresis": ("terms.weld-friction-hysteresis.lag_s", lambda e: e["weld_lag_s"]),
    "resonator-friction": ("terms.resonator-piston-friction.piston_coulomb_n", lambda e: e["resonator_seal_n"]),
    "cross-port-bleed": ("actuator.cross_port_bleed", lambda e: e["bleed_m3_s_pa05"]),
    "valve-viscous": ("fourth_stage.viscous_friction", lambda e: e["spool4_viscous_n_s_m"]),
    "compliance": ("terms.structural-compliance.compliance_m_n", lambda e: e["compliance_m_n"]),
}  # fmt: skip


def _archive(
    root: Path, case: str, n: int, magnitude: float, seed: int, plant: Machine | None
) -> Path:
    folder = root / case
    if not (folder / "truth" / "case.json").exists():
        synthesize(folder, case, plant, n=n, seed=seed, component="blisk-a", magnitude=magnitude)
    return folder


def _calibrated_first(paths: list[str], folder: Path, jobs: int) -> str:
    """``lfwbatch calibrate`` (default set) on the welds discovery will train on (its own
    split), written to ``folder/calibrated-first.toml``; returns the sheet's path."""
    train, _ = split_welds(sorted(paths), DiscoverOptions())
    out = folder / "calibrated-first.toml"
    res = calibrate([r.path for r in train], out, CalibrateOptions(jobs=jobs), say=lambda _: None)
    if not res.written:
        raise SystemExit(f"calibration of {folder} wrote no sheet: {res.notes}")
    return str(out)


def _truth_entries(folder: Path) -> dict[str, float]:
    one = sorted((folder / "truth").glob("LF*.json"))[0]
    effects = json.loads(one.read_text())["effects"]
    return effects[0]["parameters"] if effects else {}


def _nrmse(paths, values, setup, signal) -> float:
    """Pooled NRMSE (eq 1) of ``signal`` over welds ``paths`` at ``values``."""
    e2 = a2 = 0.0
    for p in paths:
        w = engine.weld(p, setup).weld
        r = engine.run(p, values, setup)
        a, m = np.asarray(w[signal]), np.asarray(r.channels[signal])
        ok = np.isfinite(a)
        e2 += float(np.sum((a[ok] - m[ok]) ** 2))
        a2 += float(np.sum(a[ok] ** 2))
    return float(np.sqrt(e2 / a2))


def _nrmse_by_spectrum(paths, values, setup, signal) -> float:
    """The same with contact and forging compared by spectrum, as discovery locates
    (:func:`lfwbatch.discover.locate.pooled_nrmse`)."""
    machine = engine.model_for(setup).machine
    welds, cells = [], []
    for p in paths:
        prep = engine.weld(p, setup)
        run = engine.run(p, values, setup)
        welds.append(prep.weld)
        cells.append(weld_cells(prep.weld, prep.phases, run.channels, machine))
    return pooled_nrmse(welds, cells)[signal]


def _sindy(train, held, setup, values, signal) -> tuple[float, float] | str:
    """Held-out NRMSE of ``signal`` before -> after a PySINDy-style sparse regression of the
    residual on the model's states (polynomial library, STLSQ), or why it did not run."""
    try:
        import pysindy as ps
    except ImportError:
        return "pysindy not installed (pip install lfwbatch[test])"

    def rows(paths):
        xs, ys, ms, acts = [], [], [], []
        for p in paths:
            w = engine.weld(p, setup).weld
            r = engine.run(p, values, setup)
            states = np.column_stack([r.channels[s] for s in ("position_m", "actuator_p1_pa",
                                      "actuator_p2_pa", "valve_a_spool_m", "force_n")])  # fmt: skip
            scale = states.std(axis=0) + 1e-30
            xs.append(states / scale)
            a = np.asarray(w[signal])
            ys.append(np.nan_to_num(a - r.channels[signal]))
            ms.append(r.channels[signal])
            acts.append(a)
        return xs, ys, ms, acts

    xs, ys, _, _ = rows(train)
    lib = ps.PolynomialLibrary(degree=2)
    opt = ps.STLSQ(threshold=1e-3)
    x = np.vstack(xs)
    theta = lib.fit_transform(x)
    opt.fit(theta, np.concatenate(ys)[:, None])
    xh, yh, _, ah = rows(held)
    e_before = e_after = a2 = 0.0
    for x1, y1, a1 in zip(xh, yh, ah, strict=True):
        pred = (lib.transform(x1) @ opt.coef_.T)[:, 0]
        e_before += float(np.sum(y1**2))
        e_after += float(np.sum((y1 - pred) ** 2))
        a2 += float(np.sum(np.nan_to_num(a1) ** 2))
    return float(np.sqrt(e_before / a2)), float(np.sqrt(e_after / a2))


def _ids(c) -> tuple[str, ...]:
    """Every effect id a library candidate can name."""
    return (c.effect, *(c.by_sign or ()))


def _without(effect: str) -> tuple[str, ...]:
    """The library's candidates but the one that names ``effect``."""
    return tuple(c.effect for c in library() if effect not in _ids(c))


def _also_named(res, expected: str) -> str:
    """The findings after the first that name physics, each marked WRONG unless it is the
    plant's own effect (naming the wrong physics is worse than "unexplained")."""
    named = [f.effect for f in res.findings[1:] if f.effect not in ("unexplained", "data-driven")]
    return ", ".join(e if e == expected else f"{e} (WRONG)" for e in named) or "-"


def _phases(res) -> str:
    """What each informative phase alone makes of every fitted candidate's magnitude (ratio
    to its fit; rule 6 of lfwbatch.discover.accept), round by round."""
    from lfwbatch.discover.accept import MIN_PHASE_SHARE

    out = []
    for rd in res.rounds:
        for f, v in rd.fits:
            shown = [
                f"{k} {e.ratio:.3f}" for k, e in f.phases.items() if e.share >= MIN_PHASE_SHARE
            ]
            mark = "accepted" if v.accepted else "refused"
            out.append(f"{f.candidate.effect} ({mark}): {', '.join(shown) or '-'}")
    return "; ".join(out) or "-"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench-discover"))
    ap.add_argument("--n", type=int, default=10)
    ap.add_argument("--magnitude", type=float, default=4.0)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--effects", default=",".join(EFFECTS))
    ap.add_argument("--no-calibrate", action="store_true")
    ap.add_argument("--skip-nominal", action="store_true", help="score the effects only")
    ap.add_argument("--withhold", action="store_true", help="each effect's own term left out")
    ap.add_argument("--moved", type=int, default=None, metavar="SEED",
                    help="plants moved 10-30 %% from the sheet (moved-plant's values)")  # fmt: skip
    ap.add_argument("--calibrate-first", action="store_true",
                    help="lfwbatch calibrate on the training welds first, its sheet as --machine")  # fmt: skip
    ap.add_argument("--calibrate-params", default=None, metavar="NAME,...",
                    help="discovery's own calibration step fits these (default: its own set)")  # fmt: skip
    args = ap.parse_args()
    print(f"load: {os.getloadavg()}; {args.n} welds per archive, magnitude {args.magnitude}")
    moved = None
    if args.moved is not None:
        sheet = load_machine()
        moved = sheet.with_values(moved_values(sheet, args.moved), "moved plant (benchmark)")
        args.out = args.out / f"moved-{args.moved}"
        print(f"plants moved from the sheet as moved-plant --seed {args.moved}")
    nominal = _archive(args.out, "nominal", args.n, 1.0, args.seed, moved)
    cases = [] if args.skip_nominal else ["nominal"]
    cases += [f"effect-{e}" for e in args.effects.split(",") if e]
    header = ("archive", "expected", "named top-1", "ok", "explained", "signal", "NRMSE before->after",
              "effect part before->after",
              "by spectrum in contact/forging: before->after (effect part)", "param fit / truth", "wall s", "cpu s", "sindy before->after",
              "also named", "phases / fit")  # fmt: skip
    print(" | ".join(header))
    for case in cases:
        folder = (
            nominal
            if case == "nominal"
            else _archive(args.out, case, args.n, args.magnitude, args.seed, moved)
        )
        paths = [str(p) for p in find_weld_files([folder / "welds"])]
        t0, c0 = time.time(), time.process_time()
        first = _calibrated_first(paths, folder, args.jobs) if args.calibrate_first else None
        plant = case.removeprefix("effect-")
        expected = EXPECTED.get(plant, "none")
        withheld = args.withhold and case != "nominal"
        opts = DiscoverOptions(
            machine_path=first,
            jobs=args.jobs,
            calibrate_params=()
            if args.no_calibrate
            else tuple(args.calibrate_params.split(","))
            if args.calibrate_params
            else CALIBRATE_PARAMS,
            **({"candidates": _without(expected)} if withheld else {}),
        )
        res = discover(paths, args.out / ("found-withheld" if withheld else "found") / case, opts)
        wall, cpu = time.time() - t0, time.process_time() - c0
        top = res.findings[0].effect if res.findings else "none"
        known = {e for c in library() for e in _ids(c)}
        if withheld:
            named = [g.effect for g in res.findings if g.effect != "unexplained"]
            verdict = "WRONG" if named else ("yes" if top == "unexplained" else "miss")
            row = [case, f"unexplained (no {expected})", top, verdict]
            f = res.findings[0] if res.findings else None
            where = f"{f.signal}, {f.phase}, {f.kind}" if f else "-"
            print(" | ".join([*row, where, f"named: {','.join(named) or '-'}",
                              f"{wall:.0f}", f"{cpu:.0f}", _phases(res)]), flush=True)  # fmt: skip
            continue
        if case == "nominal":
            ok = not res.findings
        elif expected not in known:  # no such term: "unexplained" is the right answer
            ok = top == "unexplained"
        else:
            ok = top == expected
        row = [case, expected, top, "yes" if ok else "NO"]
        f = res.findings[0] if res.findings else None
        if f is not None and f.effect != "unexplained" and case != "nominal":
            sig = f.signal
            setup = engine.Setup(str(res.sheet), (), opts.read)
            held = [p for p in paths if engine.weld(p, setup).weld.weld_id in res.welds_held_out]
            twins = [str(nominal / "welds" / Path(p).name) for p in held]
            base_setup = engine.Setup(
                str(args.out / "found" / case / "calibrated.toml") if res.calibrated else first,
                (),
                opts.read,
            )
            floor = _nrmse(twins, {}, base_setup, sig)
            b, a = f.nrmse_before[sig], f.nrmse_after[sig]
            spec_floor = _nrmse_by_spectrum(twins, {}, base_setup, sig)
            sb, sa = f.nrmse_by_spectrum_before[sig], f.nrmse_by_spectrum_after[sig]
            name, truth_of = TRUTH.get(plant, (None, None))
            fitted = f.parameters.get(name, {}).get("value") if name else None
            truth = truth_of(_truth_entries(folder)) if truth_of else None
            ratio = f"{fitted / truth:.2f}" if fitted is not None and truth else "-"
            sindy = _sindy([p for p in paths if p not in held], held, base_setup, {}, sig)
            sindy_txt = (
                sindy if isinstance(sindy, str) else f"{100 * sindy[0]:.1f}->{100 * sindy[1]:.1f} %"
            )
            row += [f"{100 * f.share_explained:.0f} %", sig, f"{100 * b:.1f}->{100 * a:.1f} %",
                    f"{100 * (b - floor):.1f}->{100 * (a - floor):.1f} %",
                    f"{100 * sb:.1f}->{100 * sa:.1f} % ({100 * (sb - spec_floor):.1f}->"
                    f"{100 * (sa - spec_floor):.1f} %)", ratio]  # fmt: skip
        else:
            sindy_txt = "-"
            row += ["-", f.signal if f else "-", "-", "-", "-", "-"]
        row += [f"{wall:.0f}", f"{cpu:.0f}", sindy_txt, _also_named(res, expected), _phases(res)]
        print(" | ".join(row), flush=True)
    print(f"load: {os.getloadavg()}")


if __name__ == "__main__":
    main()
