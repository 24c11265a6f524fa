"""``lfwbatch demo``: the whole chain on a synthetic archive the tool makes itself."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from lfwbatch.cli import common
from lfwbatch.cli.output import Cell, print_table
from lfwbatch.cli.progress import stage

if TYPE_CHECKING:
    from lfwbatch.batch.demo import DemoResult


def command(
    out_dir: Annotated[
        Path | None,
        typer.Argument(help="Folder for everything (default lfwbatch-demo).", metavar="DIR"),
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Same as DIR.", metavar="DIR")
    ] = None,
    jobs: common.JobsOpt = 2,
    n_train: Annotated[
        int, typer.Option("--n-train", help="Fault-free welds to learn limits from.", metavar="N")
    ] = 10,
    seed: Annotated[
        int, typer.Option("--seed", help="Seed of the synthetic archive.", metavar="SEED")
    ] = 2026,
    quick: Annotated[
        bool,
        typer.Option("--quick", help="Leave out calibrate and discover (most of the time)."),
    ] = False,
    json_out: common.JsonOpt = False,
) -> None:
    """Run the whole chain on a synthetic archive the tool makes itself.

    synth, check, validate, limits build and diagnose, each diagnosis compared with what
    the synthetic plant put in; then the nightly run over the whole archive (ledger,
    results tables, valve-wear prediction, morning page), calibrate and discover.

    Writes DIR/archive (welds and truth), DIR/validation/validation.html, DIR/limits,
    DIR/diagnosis.html, DIR/diagnosis.jsonl, DIR/nightly/index.html (the morning page),
    DIR/calibrated.toml (when the held-out welds improve) and DIR/calibration.html,
    DIR/discover/discover.html and DIR/demo_summary.json. The table compares each diagnosis
    with the truth the plant recorded (the tool itself never reads it). Exit code 0 when
    the chain ran.

    Example: lfwbatch demo lfwbatch-demo --jobs 2
    """
    out = out_dir or out or Path("lfwbatch-demo")
    from lfwbatch.batch.demo import DemoPlan, run_demo  # plotting: imported on use

    result = run_demo(
        out, DemoPlan(n_train=n_train, seed=seed, quick=quick), jobs=jobs,
        say=stage,
    )  # fmt: skip
    if json_out:
        sys.stdout.write(
            json.dumps(
                {"outcomes": result.outcomes, "correct": result.correct,
                 "nightly": result.nightly, "calibration": result.calibration,
                 "discovery": result.discovery}
            ) + "\n"
        )  # fmt: skip
        return
    pos = result.validation_summary["signals"].get("position_m", {})
    common.out.print(
        f"validation against the synthetic plant: in-plane displacement NRMSE "
        f"{100 * (pos.get('nrmse_mean') or 0):.2f} % (the thesis's model against the real "
        "LF60: 7 %; the synthetic plant is built from the model's own subsystems, so this is "
        "the model checked against its own kin, not a like-for-like figure); report "
        f"{result.out_dir / 'validation' / 'validation.html'}",
        highlight=False,
        markup=False,
    )
    common.out.print(
        f"limits: {result.limits_welds} welds accepted, {len(result.screened_out)} screened out",
        highlight=False,
    )
    print_table(
        ("weld", "set", "truth", "diagnosed", "ok"),
        (
            (o["weld_id"], o["set"], o["truth"] or "healthy", o["fault_case"] or o["status"],
             Cell("yes") if o["correct"] else Cell("early") if o["early"] else Cell("no", "red"))
            for o in result.outcomes
        ),
        title="diagnosis vs truth",
    )  # fmt: skip
    common.out.print(
        f"{result.correct} of {len(result.outcomes)} synthetic welds diagnosed as the plant's "
        "truth says; "
        f"fault report {result.out_dir / 'diagnosis.html'}",
        highlight=False,
        markup=False,
    )
    if any(o["early"] for o in result.outcomes):
        _say(
            "early: a weld of the valve-wear trend before the weld at which the plant's forging "
            "hold goes unstable, already diagnosed FC2 (worn valves): an early warning of the "
            "wear, not a false alarm on a healthy machine"
        )
    _print_rest(result)


def _say(text: str) -> None:
    common.out.print(text, highlight=False, markup=False, soft_wrap=True)


def _print_rest(result: DemoResult) -> None:
    """One line each for the nightly run, the calibration and the discovery."""
    night = result.nightly
    done = ", ".join(f"{n} {state}" for state, n in night["done"].items())
    _say(
        f"nightly: {night['files']} files ({done}; {night['not_diagnosed']} of the processed "
        f"not diagnosed), {night['faults']} with a fault; morning page {night['page']}"
    )
    cal = result.calibration
    if cal is not None:
        told = [p["name"] for p in cal["parameters"] if p["identifiable"]]
        better = sum(cal["nrmse_after"][k] < v for k, v in cal["nrmse_before"].items())
        _say(
            f"calibrate: {len(told)} of {len(cal['parameters'])} values identifiable from "
            f"{len(cal['welds_fit'])} welds; held-out NRMSE better on {better} of "
            f"{len(cal['nrmse_before'])} signals; "
            + (f"wrote {cal['sheet']}" if cal["written"] else "no sheet written (no gain)")
            + f"; report {cal['report']}"
        )
    found = result.discovery
    if found is not None:
        effects = ", ".join(f["effect"] for f in found["findings"])
        verdict = (
            f"found {effects}, which the nominal plant does not have: wrong"
            if effects
            else "nothing beyond noise: right, the nominal plant conceals no effect"
        )
        _say(f"discover: {verdict}; report {found['report']}")
