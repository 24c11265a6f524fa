"""``lfwbatch nightly``: the whole chain over the archive's new welds, from cron."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from lfwbatch.cli import common
from lfwbatch.cli.progress import stage, weld_progress

#: Exit code when another run holds the state folder (BSD's EX_TEMPFAIL: try again later).
EXIT_LOCKED = 75


def command(
    archive: Annotated[
        Path | None,
        typer.Argument(
            help="The weld archive: a folder searched for *.parquet and *.csv.", metavar="ARCHIVE"
        ),
    ] = None,
    state: Annotated[
        Path,
        typer.Option(
            "--state", metavar="DIR", help="State folder: ledger, results, log, morning page."
        ),
    ] = Path("lfwbatch-state"),
    limits: Annotated[
        Path | None,
        typer.Option("--limits", metavar="DB", help="Limits database: diagnose every new weld."),
    ] = None,
    learn: Annotated[
        bool,
        typer.Option("--learn", help="Add the new welds diagnosed healthy to the limits database."),
    ] = False,
    any_machine: common.AnyMachineOpt = False,
    show_status: Annotated[
        bool,
        typer.Option("--status", help="Show the ledger's counts and the last run; run nothing."),
    ] = False,
    machine: common.MachineOpt = None,
    channels: common.ChannelsOpt = None,
    meta: common.MetaOpt = None,
    repair: common.RepairOpt = False,
    repair_max_gap: common.RepairGapOpt = 0.02,
    resample: common.ResampleOpt = None,
    jobs: common.JobsOpt = 1,
    backend: common.BackendOpt = "loky",
    scheduler: common.SchedulerOpt = None,
    json_out: common.JsonOpt = False,
) -> None:
    """Process the archive's new welds, from cron: check, simulate, validate, diagnose.

    A weld is new by content (a renamed or copied file is not); an unchanged archive is not
    re-read. Every file ends as processed, quarantined (with check's reason) or failed (with
    the error; retried on the next runs; a quarantined file is read again when it changes or
    when the run reads differently: --repair, --resample, a channel map). A weld that could
    not be diagnosed (its component has no limits yet, or none learnt on its machine:
    --any-machine uses another machine's) is processed, its validation and valve-flow
    results kept, with the reason "not diagnosed: ..."; it is diagnosed again when its
    component's limits change. Safe to kill and run again. Writes
    DIR/ledger.parquet, DIR/results/ (Parquet tables), DIR/nightly.log and DIR/index.html
    (the morning page); --status shows the ledger without running. docs/nightly.md has
    the details and pipelines/nightly.sh the cron job.

    Exit codes: 0 the run finished (whatever it found), 2 bad input or an unwritable state
    folder, 75 another run holds the state folder.

    Example: lfwbatch nightly archive/welds --state lfw-state --limits limits-db --jobs 2
    """
    from lfwbatch.nightly.run import status

    if show_status:
        doc = status(state)
        if json_out:
            sys.stdout.write(json.dumps(doc) + "\n")
        else:
            _print_status(doc)
        return
    if archive is None:
        raise typer.BadParameter("give the ARCHIVE folder (or --status)", param_hint="ARCHIVE")
    if learn and limits is None:
        raise typer.BadParameter("--learn adds welds to a limits database: give --limits DB")
    if learn and any_machine:
        raise typer.BadParameter(
            "--learn would add welds diagnosed against another machine's limits to them: "
            "give --learn or --any-machine, not both"
        )
    read = (channels, meta, repair, repair_max_gap, resample)
    # absolute paths: the ledger, the results and the page's links are the same whether the
    # run starts by hand in one folder or from cron in another
    archive, state = Path(os.path.abspath(archive)), Path(os.path.abspath(state))
    _run(archive, state, limits, learn, any_machine, machine, read, jobs, backend, scheduler,
         json_out)  # fmt: skip


def _run(
    archive, state, limits, learn, any_machine, machine, read, jobs, backend, scheduler, json_out
):
    from dataclasses import asdict

    from lfwbatch.batch.loop import release_workers
    from lfwbatch.io.lock import LockHeld
    from lfwbatch.nightly.run import run_night
    from lfwbatch.nightly.weld import NightlyOptions

    sim = common.simulate_options(machine, *read)
    options = NightlyOptions(
        str(state), sim, str(limits) if limits else None, any_machine=any_machine
    )
    try:
        summary, page = run_night(
            archive, options, jobs, backend, scheduler, learn=learn, say=stage,
            progress=lambda n: weld_progress(n, "nightly"),
        )  # fmt: skip
    except LockHeld as exc:
        common.err.print(f"[bold red]nightly:[/] {escape(str(exc))}", highlight=False)
        raise typer.Exit(EXIT_LOCKED) from None
    if jobs != 1 and backend == "loky":  # idle now: not waited for at exit (0.4 s each)
        release_workers()
    if summary.files == 0:  # exit 0 (the run finished), but cron's mail should say it
        common.err.print(
            f"nightly: no weld files (*.parquet, *.csv) under {escape(str(archive))}: is it "
            "the right folder, and is the share mounted?", highlight=False,
        )  # fmt: skip
    if json_out:
        sys.stdout.write(json.dumps({**asdict(summary), "page": str(page)}) + "\n")
    else:
        done = ", ".join(f"{n} {state_}" for state_, n in summary.done.items())
        if summary.not_diagnosed:
            done += f"; {summary.not_diagnosed} of the processed not diagnosed"
        elif limits is None and summary.done["processed"]:
            done += "; none diagnosed: no --limits given"
        common.out.print(
            f"{summary.files} files: {summary.unchanged} unchanged, {summary.copies} copies, "
            f"{sum(summary.done.values())} read now ({done}); {summary.faults} with a fault; "
            f"{summary.wall_s:.1f} s; morning page {page}",
            soft_wrap=True, highlight=False,
        )  # fmt: skip


def _print_status(doc: dict) -> None:
    from lfwbatch.nightly.ledger import NOT_DIAGNOSED

    counts = doc["counts"]
    line = ", ".join(f"{n} {k}" for k, n in counts.items())
    if doc["welds"] != counts["processed"]:
        line += f" (files; {doc['welds']} distinct welds processed, the rest copies)"
    common.out.print(line, soft_wrap=True, highlight=False)
    for f in doc["files"]:
        if f["state"] != "processed" or f["reason"].startswith(NOT_DIAGNOSED):
            common.out.print(
                f"{f['state']}\t{escape(f['path'])}\t{escape(f['reason'])}",
                soft_wrap=True, highlight=False,
            )  # fmt: skip
    last = doc["last_run"]
    if last:
        common.out.print(
            f"last run: {last['started_at']} .. {last['finished_at']}, {last['wall_s']:.1f} s",
            soft_wrap=True, highlight=False,
        )  # fmt: skip
    else:
        common.out.print("no run has finished yet", highlight=False)
