"""``lfwbatch validate``: the thesis's accuracy measures over an archive, with an HTML report."""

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
from lfwbatch.cli.simulate import BackendOpt, MeasuredSupplyOpt, SchedulerOpt, simulate_options


def _pct(value: float | None) -> str:
    return "" if value is None else f"{100 * value:.1f} %"


def command(
    archive: Annotated[list[Path], typer.Argument(help="Weld files or folders of them.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Results folder.")],
    jobs: common.JobsOpt = 1,
    machine: common.MachineOpt = None,
    channels: common.ChannelsOpt = None,
    meta: common.MetaOpt = None,
    repair: common.RepairOpt = False,
    repair_max_gap: common.RepairGapOpt = 0.02,
    resample: common.ResampleOpt = None,
    measured_supply: MeasuredSupplyOpt = False,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    json_out: common.JsonOpt = False,
) -> None:
    """Validate the model against recordings: NRMSE, amplitude ratio and phase difference
    per weld, signal and phase (thesis chapter 5), like the thesis's Table 6.

    Writes OUT/validation.parquet, OUT/validation_summary.json and OUT/validation.html;
    reuses simulation results already in OUT. --json prints the summary on stdout (its
    "inputs" count and list every file with its state). Exit code 1 when a simulation
    failed, else 2 when an input was unusable, else 0.

    Example: lfwbatch validate archive/welds --out results --jobs 2 --json
    """
    from lfwbatch.io.recording import find_weld_files
    from lfwbatch.pipelines.validate import validate_archive  # plotting: imported on use

    files = find_weld_files(archive)
    options = simulate_options(
        machine, channels, meta, repair, repair_max_gap, resample, measured_supply
    )
    with weld_progress(len(files), "validate") as advance:
        result = validate_archive(files, out, options, jobs, backend, scheduler, on_row=advance)
    if json_out:
        sys.stdout.write(json.dumps(result.summary) + "\n")
    else:
        table = Table(
            "signal", "NRMSE mean", "NRMSE max", "NRMSE/std", "AR out", "PD out",
            "thesis NRMSE (real LF60)", title=f"validation over {result.summary['welds']} welds",
        )  # fmt: skip
        for name, s in result.summary["signals"].items():
            table.add_row(
                name, _pct(s["nrmse_mean"]), _pct(s["nrmse_max"]), _pct(s["nrmse_std_mean"]),
                _pct(s["ar_out_of_limits"]), _pct(s["pd_out_of_limits"]),
                _pct(s.get("thesis_nrmse")),
            )  # fmt: skip
        common.out.print(table)
        if result.report:
            common.err.print(f"report: {result.report}")
    statuses = result.simulation["status"].to_list()
    for row in result.simulation.iter_rows(named=True):
        if row["status"] in ("unreadable", "failed", "duplicate"):
            common.err.print(
                f"[yellow]{row['status']}:[/] {escape(row['source'])}: {escape(row['reason'])}"
            )
    raise typer.Exit(common.batch_exit_code(statuses, ("failed",), ("unreadable",)))
