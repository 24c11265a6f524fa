"""``lfwbatch diagnose``: is this weld healthy, and if not, what is wrong and what to do."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from lfwbatch.cli import common
from lfwbatch.cli.output import Cell, print_table
from lfwbatch.cli.progress import stage, weld_progress

STYLE = {"healthy": "green", "fault": "bold red", "failed": "yellow", "duplicate": "dim"}
#: The table's words for a status where the --json value reads wrongly to a technician
#: ("failed" is the weld that could not be diagnosed, not a weld that failed), as the HTML
#: report says it.
LABEL = {"failed": "not diagnosed"}


def exit_code(statuses: list[str]) -> int:
    """1 if any weld has a fault (whatever else happened), else 2 if any could not be
    diagnosed (bad input), else 0: a cron job alerting on 1 never misses a fault."""
    return common.batch_exit_code(statuses, ("fault",), ("failed",))


def command(
    welds: common.WeldsArg,
    limits: Annotated[
        Path, typer.Option("--limits", "-l", help="Limits database folder.", metavar="DB")
    ],
    report: Annotated[
        Path | None,
        typer.Option(
            "--report",
            help="Write the HTML fault report: this summary page, and one page per weld in "
            "the folder beside it named after it (REPORT.html → REPORT/).",
            metavar="REPORT.html",
        ),
    ] = None,
    any_machine: common.AnyMachineOpt = False,
    jobs: common.JobsOpt = 1,
    machine: common.MachineOpt = None,
    channels: common.ChannelsOpt = None,
    meta: common.MetaOpt = None,
    repair: common.RepairOpt = False,
    repair_max_gap: common.RepairGapOpt = 0.02,
    resample: common.ResampleOpt = None,
    backend: common.BackendOpt = "loky",
    scheduler: common.SchedulerOpt = None,
    json_out: common.JsonOpt = False,
) -> None:
    """Diagnose welds against a limits database.

    Residual trips, persistence and spikes, then isolation to a named fault with the
    action to take (thesis chapter 6).

    Exit code 1 if a fault was found in any weld (whatever else happened), else 2 if a weld
    could not be diagnosed (bad input; "not diagnosed" in the table, status "failed" in
    --json), else 0. --json prints one JSON object per weld
    (JSON Lines), the same exit code; its "signals" give, per signal, the peak |residual| /
    limit and the time [s] of that closest approach, to trend the margin to the limits
    over welds.

    Limits are learnt per machine: a weld of a machine its component's limits were not
    learnt from (its machine_id) is not diagnosed (exit 2), unless --any-machine.

    Example: lfwbatch diagnose weld.parquet --limits limits-db --report weld.html
    """
    from lfwbatch.batch.diagnose import DiagnoseOptions, diagnose_batch
    from lfwbatch.io.recording import find_weld_files

    files = find_weld_files(welds)
    options = DiagnoseOptions(
        limits=str(limits),
        sim=common.simulate_options(machine, channels, meta, repair, repair_max_gap, resample),
        keep_arrays=report is not None,
        any_machine=any_machine,
    )
    with weld_progress(len(files), "diagnose") as advance:
        results = diagnose_batch(files, options, jobs, backend, scheduler, on_row=advance)
    records = [r["record"] for r in results]
    if json_out:
        for rec in records:
            sys.stdout.write(json.dumps(rec, allow_nan=False) + "\n")
    else:
        print_table(
            ("weld", "status", "fault", "diagnosis", "action"),
            (
                (str(rec["weld_id"] or rec["source"]),
                 Cell(LABEL.get(rec["status"], rec["status"]), STYLE[rec["status"]]),
                 str(rec["fault_case"] or ""), rec["diagnosis"] or (rec.get("error") or ""),
                 rec["action"])
                for rec in records
            ),
            title="diagnose",
        )  # fmt: skip
    if report is not None:
        from lfwbatch.report.diagnosis import write_diagnosis_report  # matplotlib, on demand

        stage(f"writing the fault report {report}")
        path = write_diagnosis_report([r["view"] for r in results], report)
        common.err.print(f"report: {path}", highlight=False, markup=False)
    raise typer.Exit(exit_code([r["status"] for r in records]))
