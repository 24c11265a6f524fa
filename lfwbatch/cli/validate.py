"""``lfwbatch validate``: the thesis's accuracy measures over an archive, with an HTML report."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from lfwbatch.cli import common
from lfwbatch.cli.output import Cell, print_table
from lfwbatch.cli.progress import stage, weld_progress


def _pct(value: float | None) -> str:
    return "" if value is None else f"{100 * value:.1f}"


def _verdict(s: dict) -> Cell:
    fit = s.get("fit_for_limits")
    if fit is None:
        return Cell("no thesis figure")
    return Cell("yes", "green") if fit else Cell("no", "bold red")


def command(
    archive: common.WeldsArg,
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
    """Validate the model against recordings, like the thesis's Table 6.

    NRMSE, amplitude ratio and phase difference per weld, signal and phase (thesis chapter
    5), each signal judged against the thesis's figures for the real LF60.

    Writes OUT/validation.parquet, OUT/validation_summary.json and OUT/validation.html;
    reuses simulation results already in OUT. --json prints the summary on stdout (its
    "inputs" count and list every file with its state) with "report" (the report's path)
    and "rows": per weld, signal and phase the measures and the verdicts against the
    thesis's bands (AR within 1 ± 10 %, PD within ± 36°). Exit code 1 when a simulation
    failed, else 2 when an input was unusable, else 0.

    Example: lfwbatch validate archive/welds --out results --jobs 2 --json
    """
    from lfwbatch.batch.validate import validate_archive
    from lfwbatch.io.recording import find_weld_files
    from lfwbatch.metrics.summary import weld_rows

    files = find_weld_files(archive)
    options = common.simulate_options(
        machine, channels, meta, repair, repair_max_gap, resample, measured_supply
    )
    with weld_progress(len(files), "validate") as advance:
        result = validate_archive(
            files, out, options, jobs, backend, scheduler, on_row=advance, on_stage=stage
        )
    report = None if result.report is None else str(result.report)
    if json_out:
        doc = {**result.summary, "report": report, "rows": weld_rows(result.table)}
        sys.stdout.write(json.dumps(doc, allow_nan=False) + "\n")
    else:
        print_table(
            ("signal", "NRMSE mean [%]", "NRMSE max [%]", "NRMSE/std [%]", "AR out [%]",
             "PD out [%]", "thesis NRMSE [%]", "fit for limits"),
            (
                (name, _pct(s["nrmse_mean"]), _pct(s["nrmse_max"]), _pct(s["nrmse_std_mean"]),
                 _pct(s["ar_out_of_limits"]), _pct(s["pd_out_of_limits"]),
                 _pct(s.get("thesis_nrmse")), _verdict(s))
                for name, s in result.summary["signals"].items()
            ),
            title=f"validation over {result.summary['welds']} welds",
        )  # fmt: skip
        common.out.print(
            "AR / PD out: share of welds outside the thesis's bands (AR 1 ± 10 %, PD ± 36°); "
            "thesis NRMSE: the thesis's mean for the real LF60 (Table 6); fit for limits: "
            "within the thesis's NRMSE and AR / PD shares",
            highlight=False,
            markup=False,
        )
        if result.summary.get("synthetic_welds"):
            common.out.print(
                f"{result.summary['synthetic_welds']} weld(s) come from lfwbatch synth: these "
                "figures are the model checked against a synthetic plant built from its own "
                "subsystems, not comparable with the thesis's figures for the real LF60",
                highlight=False,
                markup=False,
            )
        if report:
            common.out.print(f"report: {report}", highlight=False, markup=False)
    statuses = result.simulation["status"].to_list()
    for row in result.simulation.iter_rows(named=True):
        if row["status"] in ("unreadable", "failed", "duplicate"):
            common.err.print(
                f"[yellow]{row['status']}:[/] {escape(row['source'])}: {escape(row['reason'])}"
            )
    raise typer.Exit(common.batch_exit_code(statuses, ("failed",), ("unreadable",)))
