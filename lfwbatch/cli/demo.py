"""``lfwbatch demo``: the whole chain on a synthetic archive the tool makes itself."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from lfwbatch.cli import common


def command(
    out_dir: Annotated[
        Path | None, typer.Argument(help="Folder for everything (default lfwbatch-demo).")
    ] = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Same as DIR.")] = None,
    jobs: common.JobsOpt = 2,
    n_train: Annotated[
        int, typer.Option("--n-train", help="Fault-free welds to learn limits from.")
    ] = 10,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the synthetic archive.")] = 2026,
    json_out: common.JsonOpt = False,
) -> None:
    """Run the whole chain on a synthetic archive: synth, check, validate, limits build,
    diagnose; then compare each diagnosis with what the plant put in.

    Writes OUT/archive (welds and truth), OUT/validation/validation.html, OUT/limits,
    OUT/diagnosis.html, OUT/diagnosis.jsonl and OUT/demo_summary.json.
    The table at the end compares each diagnosis with the truth the plant recorded (the
    tool itself never reads it). Exit code 0 when the chain ran.

    Example: lfwbatch demo lfwbatch-demo --jobs 2
    """
    out = out_dir or out or Path("lfwbatch-demo")
    from lfwbatch.pipelines.demo import DemoPlan, run_demo  # plotting: imported on use

    result = run_demo(
        out, DemoPlan(n_train=n_train, seed=seed), jobs=jobs,
        say=lambda msg: common.err.print(f"[bold]>[/] {msg}", highlight=False),
    )  # fmt: skip
    if json_out:
        sys.stdout.write(
            json.dumps({"outcomes": result.outcomes, "correct": result.correct}) + "\n"
        )
    else:
        pos = result.validation_summary["signals"].get("position_m", {})
        common.out.print(
            f"validation: in-plane displacement NRMSE {100 * (pos.get('nrmse_mean') or 0):.1f} % "
            f"(thesis on the real LF60: 7 %); report {result.out_dir / 'validation' / 'validation.html'}"
        )
        common.out.print(
            f"limits: {result.limits_welds} welds accepted, {len(result.screened_out)} screened out"
        )
        table = Table("weld", "set", "truth", "diagnosed", "ok", title="diagnosis vs truth")
        for o in result.outcomes:
            table.add_row(
                o["weld_id"], o["set"], o["truth"] or "healthy", o["fault_case"] or o["status"],
                "yes" if o["correct"] else ("early" if o["early"] else "[red]no[/]"),
            )  # fmt: skip
        common.out.print(table)
        common.out.print(
            f"{result.correct} of {len(result.outcomes)} welds diagnosed as the truth says; "
            f"fault report {result.out_dir / 'diagnosis.html'}"
        )
