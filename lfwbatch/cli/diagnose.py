"""``lfwbatch diagnose``: is this weld healthy, and if not, what is wrong and what to do."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from lfwbatch.cli import common
from lfwbatch.cli.progress import weld_progress
from lfwbatch.cli.simulate import BackendOpt, SchedulerOpt, simulate_options

STYLE = {"healthy": "green", "fault": "bold red", "failed": "yellow", "duplicate": "dim"}


def exit_code(statuses: list[str]) -> int:
    """1 if any weld has a fault (whatever else happened), else 2 if any could not be
    diagnosed (bad input), else 0: a cron job alerting on 1 never misses a fault."""
    return common.batch_exit_code(statuses, ("fault",), ("failed",))


def command(
    welds: Annotated[list[Path], typer.Argument(help="Weld files or folders of them.")],
    limits: Annotated[Path, typer.Option("--limits", "-l", help="Limits database folder.")],
    report: Annotated[
        Path | None, typer.Option("--report", help="Write an HTML fault report here.")
    ] = None,
    jobs: common.JobsOpt = 1,
    machine: common.MachineOpt = None,
    channels: common.ChannelsOpt = None,
    meta: common.MetaOpt = None,
    repair: common.RepairOpt = False,
    repair_max_gap: common.RepairGapOpt = 0.02,
    resample: common.ResampleOpt = None,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    json_out: common.JsonOpt = False,
) -> None:
    """Diagnose welds against a limits database: residual trips, persistence, spikes, and
    isolation to a named fault with the action to take.

    Exit code 1 if a fault was found in any weld (whatever else happened), else 2 if a weld
    could not be diagnosed (bad input), else 0. --json prints one JSON object per weld
    (JSON Lines), the same exit code.

    Example: lfwbatch diagnose weld.parquet --limits limits-db --report weld.html
    """
    from lfwbatch.io.recording import find_weld_files
    from lfwbatch.pipelines.diagnose import DiagnoseOptions, diagnose_batch

    files = find_weld_files(welds)
    options = DiagnoseOptions(
        limits=str(limits),
        sim=simulate_options(machine, channels, meta, repair, repair_max_gap, resample),
        keep_arrays=report is not None,
    )
    with weld_progress(len(files), "diagnose") as advance:
        results = diagnose_batch(files, options, jobs, backend, scheduler, on_row=advance)
    records = [r["record"] for r in results]
    if json_out:
        for rec in records:
            sys.stdout.write(json.dumps(rec) + "\n")
    else:
        table = Table("weld", "status", "fault", "diagnosis", "action", title="diagnose")
        for rec in records:
            style = STYLE[rec["status"]]
            table.add_row(
                escape(str(rec["weld_id"] or rec["source"])), f"[{style}]{rec['status']}[/]",
                str(rec["fault_case"] or ""),
                escape(rec["diagnosis"] or (rec.get("error") or "")), escape(rec["action"]),
            )  # fmt: skip
        common.out.print(table)
    if report is not None:
        from lfwbatch.report.diagnosis import write_diagnosis_report  # matplotlib, on demand

        path = write_diagnosis_report([r["view"] for r in results], report)
        common.err.print(f"report: {path}")
    raise typer.Exit(exit_code([r["status"] for r in records]))
