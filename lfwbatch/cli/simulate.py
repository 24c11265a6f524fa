"""``lfwbatch simulate``: the model beside each recording, in parallel."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.markup import escape
from rich.table import Table

from lfwbatch.cli import common
from lfwbatch.cli.progress import weld_progress

if TYPE_CHECKING:
    from lfwbatch.pipelines.simulate import SimulateOptions

BackendOpt = Annotated[
    str, typer.Option("--backend", help="loky (processes, default), threading, or dask.")
]
SchedulerOpt = Annotated[
    str | None, typer.Option("--scheduler", help="dask.distributed scheduler address.")
]
MeasuredSupplyOpt = Annotated[
    bool,
    typer.Option(
        "--measured-supply",
        help="Drive the model with the recorded supply_pressure_pa instead of the sheet's.",
    ),
]


def simulate_options(
    machine: Path | None,
    channels: Path | None,
    meta: list[str] | None,
    repair: bool,
    repair_max_gap: float,
    resample: float | None,
    measured_supply: bool = False,
) -> SimulateOptions:
    """The batch options every simulating command builds from its command-line values."""
    from lfwbatch.io.options import read_options
    from lfwbatch.pipelines.simulate import SimulateOptions

    return SimulateOptions(
        machine_path=str(machine) if machine else None,
        read=read_options(channels, meta, repair, repair_max_gap, resample),
        measured_supply=measured_supply,
    )


def command(
    paths: Annotated[list[Path], typer.Argument(help="Weld files or folders of them.")],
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
    """Simulate the in-plane model beside each weld recording.

    Writes OUT/model/component=C/date=D/WELD.parquet (the contract's columns, model values)
    and OUT/simulation_summary.parquet (weld, component, status, reason, wall time).
    Results already stored for the same weld, model and machine are reused.
    Exit code 1 when a simulation failed (whatever else happened), else 2 when an input was
    unusable, else 0; a byte-identical copy of another file is a duplicate row, not run.

    Example: lfwbatch simulate archive/welds --out results --jobs 2
    """
    from lfwbatch.io.recording import find_weld_files
    from lfwbatch.pipelines.simulate import simulate_batch

    files = find_weld_files(paths)
    options = simulate_options(
        machine, channels, meta, repair, repair_max_gap, resample, measured_supply
    )
    with weld_progress(len(files), "simulate") as advance:
        summary = simulate_batch(files, out, options, jobs, backend, scheduler, on_row=advance)
    if json_out:
        for row in summary.to_dicts():
            sys.stdout.write(json.dumps(row) + "\n")
    else:
        table = Table("weld", "component", "status", "wall [s]", "reason", title="simulate")
        for row in summary.iter_rows(named=True):
            table.add_row(
                escape(str(row["weld_id"] or row["source"])), escape(str(row["component"] or "")),
                row["status"], f"{row['wall_s']:.3f}", escape(row["reason"]),
            )  # fmt: skip
        common.out.print(table)
    raise typer.Exit(common.batch_exit_code(summary["status"], ("failed",), ("unreadable",)))
