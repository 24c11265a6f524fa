"""``lfwbatch demo``: the whole chain on a synthetic archive the tool makes itself."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from lfwbatch.cli import common
from lfwbatch.cli.output import Cell, print_table
from lfwbatch.cli.progress import stage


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
    json_out: common.JsonOpt = False,
) -> None:
    """Run the whole chain on a synthetic archive the tool makes itself.

    synth, check, validate, limits build and diagnose; then each diagnosis is compared
    with what the synthetic plant put in.

    Writes DIR/archive (welds and truth), DIR/validation/validation.html, DIR/limits,
    DIR/diagnosis.html, DIR/diagnosis.jsonl and DIR/demo_summary.json. The table at the end
    compares each diagnosis with the truth the plant recorded (the tool itself never reads
    it). Exit code 0 when the chain ran.

    Example: lfwbatch demo lfwbatch-demo --jobs 2
    """
    out = out_dir or out or Path("lfwbatch-demo")
    from lfwbatch.batch.demo import DemoPlan, run_demo  # plotting: imported on use

    result = run_demo(
        out, DemoPlan(n_train=n_train, seed=seed), jobs=jobs,
        say=stage,
    )  # fmt: skip
    if json_out:
        sys.stdout.write(
            json.dumps({"outcomes": result.outcomes, "correct": result.correct}) + "\n"
        )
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
