"""``lfwbatch synth``: write a synthetic weld archive (welds and their truth, kept apart)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from lfwbatch.cli import common
from lfwbatch.cli.progress import weld_progress
from lfwbatch.errors import LfwError

#: The welder id when --machine-id is not given (lfwbatch.synth.cases.DEFAULT_MACHINE_ID;
#: tests/cli/test_help.py checks they agree: the synth modules are too heavy to import
#: for --help).
DEFAULT_MACHINE_ID = "LF60-1"


def command(
    out_dir: Annotated[
        Path | None,
        typer.Argument(
            help="Archive folder: welds/ and truth/ are written in it.", metavar="OUT_DIR"
        ),
    ] = None,
    case: Annotated[
        str | None, typer.Option("--case", help="Case to make (see --list).", metavar="CASE")
    ] = None,
    n: Annotated[int, typer.Option("--n", help="Number of welds.", metavar="N")] = 1,
    seed: Annotated[
        int, typer.Option("--seed", help="Root seed; same seed, same bytes.", metavar="SEED")
    ] = 0,
    component: Annotated[
        str | None,
        typer.Option(
            "--component",
            help="Weld this component only (default: all, in blocks).",
            metavar="NAME",
        ),
    ] = None,
    machine_id: Annotated[
        str,
        typer.Option("--machine-id", help="Welder id: fixes its parameter spread.", metavar="ID"),
    ] = DEFAULT_MACHINE_ID,
    magnitude: Annotated[
        float,
        typer.Option(
            "--magnitude", help="Multiplier of the fault or effect magnitude [1].", metavar="X"
        ),
    ] = 1.0,
    onset: Annotated[
        float | None,
        typer.Option(
            "--onset",
            help="Fault onset time [s] after the weld's start (default: in the fault's phase).",
            metavar="SECONDS",
        ),
    ] = None,
    fmt: Annotated[
        str,
        typer.Option("--format", help="parquet, or csv with JSON sidecars.", metavar="FORMAT"),
    ] = "parquet",
    blisks_per_day: Annotated[
        float | None,
        typer.Option(
            "--blisks-per-day", help="Spread the welds over working days at this rate.", metavar="N"
        ),
    ] = None,
    machine: common.MachineOpt = None,
    jobs: common.JobsOpt = 1,
    list_cases: Annotated[bool, typer.Option("--list", help="List the cases and exit.")] = False,
) -> None:
    """Write synthetic LF60 welds made by a plant richer than the model.

    Welds go to OUT_DIR/welds/ (contract files, neutral names, metadata generator "lfwbatch
    synth"), what was put into each to OUT_DIR/truth/ (JSON). Same seed, same bytes, for
    any --jobs.

    Example: lfwbatch synth archive --case fc3 --n 4 --seed 1
    """
    from lfwbatch.machine import load_machine
    from lfwbatch.synth.archive import FORMATS, synthesize
    from lfwbatch.synth.cases import CASES

    if list_cases:
        width = max(len(name) for name in CASES)
        for name, summary in CASES.items():
            common.out.print(f"{name:<{width}}  {summary}", highlight=False, markup=False)
        return
    if out_dir is None or case is None:
        raise LfwError("give OUT_DIR and --case CASE (lfwbatch synth --list shows the cases)")
    if fmt not in FORMATS:
        raise LfwError(f"--format {fmt!r} is not one of {', '.join(FORMATS)}")
    sheet = load_machine(machine)
    with weld_progress(n, f"synth {case}") as advance:
        report = synthesize(
            out_dir, case, sheet, n=n, seed=seed, component=component, machine_id=machine_id,
            magnitude=magnitude, onset_s=onset, fmt=fmt, jobs=jobs, blisks_per_day=blisks_per_day,
            progress=lambda w: advance({"weld_id": w.weld_id}),
        )  # fmt: skip
    common.out.print(
        f"wrote {len(report.welds)} weld(s) to {report.out_dir / 'welds'} and their truth to "
        f"{report.case_truth.parent}",
        highlight=False,
        markup=False,
    )
