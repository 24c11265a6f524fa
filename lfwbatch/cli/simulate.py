"""``lfwbatch simulate``: the model beside each recording, in parallel."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from lfwbatch.cli import common
from lfwbatch.cli.output import print_table
from lfwbatch.cli.progress import weld_progress


def command(
    paths: common.WeldsArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="Results folder.", metavar="FOLDER")],
    jobs: common.JobsOpt = 1,
    machine: common.MachineOpt = None,
    channels: common.ChannelsOpt = None,
    meta: common.MetaOpt = None,
    repair: common.RepairOpt = False,
    repair_max_gap: common.RepairGapOpt = 0.02,
    resample: common.ResampleOpt = None,
    measured_supply: common.MeasuredSupplyOpt = False,
    backend: common.BackendOpt = "loky",
    scheduler: common.SchedulerOpt = None,
    json_out: common.JsonOpt = False,
) -> None:
    """Simulate the in-plane model beside each weld recording.

    Writes OUT/model/component=C/date=D/WELD.parquet (the contract's columns, model values)
    and OUT/simulation_summary.parquet (weld, component, status, reason, wall time).
    Results already stored for the same weld, model and machine are reused. --json prints
    one JSON object per weld, a line each (JSON Lines: the summary's columns).
    Exit code 1 when a simulation failed (whatever else happened), else 2 when an input was
    unusable, else 0; a byte-identical copy of another file is a duplicate row, not run.

    Example: lfwbatch simulate archive/welds --out results --jobs 2
    """
    from lfwbatch.batch.simulate import simulate_batch
    from lfwbatch.io.recording import find_weld_files

    files = find_weld_files(paths)
    options = common.simulate_options(
        machine, channels, meta, repair, repair_max_gap, resample, measured_supply
    )
    with weld_progress(len(files), "simulate") as advance:
        summary = simulate_batch(files, out, options, jobs, backend, scheduler, on_row=advance)
    if json_out:
        for row in summary.to_dicts():
            sys.stdout.write(json.dumps(row) + "\n")
    else:
        print_table(
            ("weld", "component", "status", "wall [s]", "reason"),
            (
                (str(r["weld_id"] or r["source"]), str(r["component"] or ""), r["status"],
                 f"{r['wall_s']:.3f}", r["reason"])
                for r in summary.iter_rows(named=True)
            ),
            title="simulate",
        )  # fmt: skip
    raise typer.Exit(common.batch_exit_code(summary["status"], ("failed",), ("unreadable",)))
