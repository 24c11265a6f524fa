"""``lfwbatch predict``: the valve A/B flow difference trended per machine, with a forecast."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from lfwbatch.cli import common
from lfwbatch.cli.output import print_table
from lfwbatch.cli.progress import weld_progress


def command(
    archive: Annotated[
        list[Path],
        typer.Argument(help="Weld files or folders of them.", metavar="WELDS_OR_ARCHIVE..."),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Results folder.", metavar="DIR")],
    limit: Annotated[
        float | None,
        typer.Option(
            "--limit",
            metavar="L",
            help="The site's limit [l/min] of trend_l_min (change of the flow difference "
            "from the machine's healthy baseline); default: the sheet's [prediction], else learnt.",
        ),
    ] = None,
    service_log: Annotated[
        Path | None,
        typer.Option(
            "--service-log",
            metavar="FILE",
            help="CSV machine_id,date,note: a service restarts the machine's baseline.",
            dir_okay=False,
        ),
    ] = None,  # fmt: skip
    horizon: Annotated[
        str,
        typer.Option(
            "--horizon",
            metavar="HORIZON",
            help="Warn when the crossing is this near: welds (50), "
            "% of the history (20%), days (30d), comma-separated.",
        ),
    ] = "20%,30d",  # fmt: skip
    machine_ids: Annotated[
        list[str] | None,
        typer.Option("--machine-id", help="Only this machine (repeat for more).", metavar="ID"),
    ] = None,
    baseline_welds: Annotated[
        int, typer.Option("--baseline-welds", help="Welds of the healthy baseline.", metavar="N")
    ] = 48,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the forecast bootstrap.")] = 0,
    jobs: common.JobsOpt = 1,
    machine: common.MachineOpt = None,
    channels: common.ChannelsOpt = None,
    meta: common.MetaOpt = None,
    repair: common.RepairOpt = False,
    repair_max_gap: common.RepairGapOpt = 0.02,
    resample: common.ResampleOpt = None,
    json_out: common.JsonOpt = False,
) -> None:
    """Predict valve instability: the 4th-stage valve A/B flow difference (thesis 5.3, 6.4)
    per weld, trended per machine from its healthy baseline, with a forecast of the weld
    and date at which it reaches its limit.

    Writes OUT/flow_difference.parquet (one row per weld), OUT/flow_difference_blisks.parquet,
    OUT/predict.json and OUT/predict.html. Exit 0 whatever it found, 2 on bad input.

    Example: lfwbatch predict archive/welds --out results --limit 1.6 --json
    """
    from dataclasses import replace  # heavy imports on use: lfwbatch --help stays fast

    from lfwbatch.batch.predict import predict_archive
    from lfwbatch.batch.simulate import SimulateOptions
    from lfwbatch.errors import LfwError
    from lfwbatch.io.options import read_options
    from lfwbatch.io.recording import find_weld_files
    from lfwbatch.predict.forecast import ForecastSettings
    from lfwbatch.predict.machine import Horizon, LimitSpec, PredictSettings, status_label
    from lfwbatch.predict.service import read_service_log
    from lfwbatch.predict.trend import TrendSettings

    if baseline_welds < 3:
        raise LfwError(f"--baseline-welds must be at least 3, got {baseline_welds}")
    settings = PredictSettings(
        trend=replace(TrendSettings(), baseline_welds=baseline_welds),
        forecast=replace(ForecastSettings(), seed=seed),
        horizon=Horizon.parse(horizon),
        limit=LimitSpec(limit, "--limit") if limit is not None else LimitSpec(),
    )
    services = read_service_log(service_log) if service_log is not None else []
    files = find_weld_files(archive)
    options = SimulateOptions(
        machine_path=str(machine) if machine else None,
        read=read_options(channels, meta, repair, repair_max_gap, resample),
    )
    with weld_progress(len(files), "predict") as advance:
        result = predict_archive(
            files, out, options, settings, services, jobs, machine_ids, on_row=advance
        )
    predicted = {m["machine_id"] for m in result.summary["machines"]}
    for machine_id in sorted({s.machine_id for s in services} - predicted):
        common.err.print(
            f"[yellow]warning:[/] the service log {escape(str(service_log))} names machine "
            f"{escape(machine_id)}, which none of these welds is from: its services are not "
            "used (check the machine_id spelling)",
            highlight=False,
            soft_wrap=True,
        )
    bad = result.welds.filter(result.welds["status"] != "ok")
    for row in bad.iter_rows(named=True):
        common.err.print(
            f"[yellow]{row['status']}:[/] {escape(row['source'])}: {escape(row['reason'] or '')}",
            highlight=False,
            soft_wrap=True,
        )
    if json_out:
        sys.stdout.write(json.dumps(result.summary) + "\n")
    else:
        rows = []
        for m in result.summary["machines"]:
            low, high = m["forecast_interval"]
            interval = "" if low is None else f"{low}-{'' if high is None else high}"
            rows.append((
                m["machine_id"], status_label(m), _num(m["latest"]), _num(m["limit"]),
                "" if m["forecast_weld"] is None else str(m["forecast_weld"]), interval,
                m["forecast_date"] or "",
            ))  # fmt: skip
        print_table(("machine", "status", "latest [l/min]", "limit [l/min]", "forecast weld",
                     "interval", "date"), rows, title="valve A/B flow difference")  # fmt: skip
        for m in result.summary["machines"]:
            common.out.print(f"{escape(m['machine_id'])}: {escape(m['message'])}",
                             highlight=False, soft_wrap=True)  # fmt: skip
    if result.report:
        common.err.print(f"report: {result.report}", highlight=False, soft_wrap=True)
    if bad.height == result.welds.height:
        raise LfwError(
            f"none of the {bad.height} weld(s) could be used (reasons above); "
            "the prediction needs readable recordings with both spool positions"
        )


def _num(value: float | None) -> str:
    return "" if value is None else f"{value:.3g}"
