"""``lfwbatch calibrate``: fit the sheet's uncertain values to fault-free welds."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.markup import escape

from lfwbatch.cli import common
from lfwbatch.cli.output import print_table
from lfwbatch.cli.progress import stage
from lfwbatch.errors import LfwError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from lfwbatch.calibrate import CalibrationResult
    from lfwbatch.calibrate.run import ParameterResult


def _si(value: float | None) -> str:
    return "–" if value is None else f"{value:.4g}"


def command(
    welds: Annotated[
        list[Path],
        typer.Argument(help="Fault-free weld files or folders of them.", metavar="WELDS..."),
    ],
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            "-o",
            help="Calibrated machine sheet to write (TOML).",
            metavar="CALIBRATED.toml",
        ),
    ],
    machine: common.MachineOpt = None,
    params: Annotated[
        str | None,
        typer.Option(
            "--params",
            metavar="NAME,...",
            help="Comma-separated sheet keys to fit (section.key, components.NAME.key, "
            "components.*.KEY, a term's terms.ID.key); default: the sheet's assumed values "
            "these welds inform; +NAME adds NAME to them "
            "(+terms.sensor-gain.position_gain: the position feedback's gain error).",
        ),
    ] = None,
    held_out: Annotated[
        int | None,
        typer.Option(
            "--held-out", help="Welds held out for scoring (default: a quarter).", metavar="K"
        ),
    ] = None,
    jobs: common.JobsOpt = 1,
    backend: common.BackendOpt = "loky",
    scheduler: common.SchedulerOpt = None,
    channels: common.ChannelsOpt = None,
    meta: common.MetaOpt = None,
    repair: common.RepairOpt = False,
    repair_max_gap: common.RepairGapOpt = 0.02,
    resample: common.ResampleOpt = None,
    measured_supply: common.MeasuredSupplyOpt = False,
    json_out: common.JsonOpt = False,
    report: Annotated[
        Path | None,
        typer.Option("--report", help="Write an HTML page of the fit here.", metavar="FILE.html"),
    ] = None,
) -> None:
    """Calibrate the machine sheet to fault-free welds by bounded nonlinear least squares:
    says which values the welds can tell (interval, correlation) and which not (and why),
    scores prior and calibrated sheets on held-out welds and writes OUT only if they
    improve. Exit 0: sheet written; 1: not written (no improvement); 2: bad input.

    Example: lfwbatch calibrate archive/welds --out lf60-calibrated.toml --jobs 2 --report fit.html
    """
    from lfwbatch.calibrate import CalibrateOptions, calibrate  # scipy: imported on use
    from lfwbatch.io.recording import find_weld_files

    names = None if params is None else tuple(p.strip() for p in params.split(",") if p.strip())
    if names is not None and (not names or any(n == "+" for n in names)):
        raise LfwError(
            f"--params {params!r} names no parameter: give NAME,... (or +NAME to add to the "
            "default set); lfwbatch calibrate --help lists them"
        )
    files = find_weld_files(welds)
    if report is not None:
        from lfwbatch.io.store import check_writable

        check_writable(report.parent, "--report")  # before the fit, not after it
    options = CalibrateOptions(
        simulate=common.simulate_options(
            machine, channels, meta, repair, repair_max_gap, resample, measured_supply
        ),
        params=names,
        held_out=held_out,
        jobs=jobs,
        backend=backend,
        scheduler=scheduler,
    )
    result = calibrate(files, out, options, say=stage)
    for path, reason in result.copies:  # a message, not progress: cron logs keep it
        common.err.print(f"duplicate: {escape(path)}: {escape(reason)}", highlight=False)
    for weld_id, reason in result.dropped:
        common.err.print(
            f"dropped weld {escape(weld_id)}: not fault-free: {escape(reason)}", highlight=False
        )
    if report is not None:
        from lfwbatch.calibrate.report import write_report

        common.err.print(f"report: {write_report(result, report)}", highlight=False)
    if json_out:
        sys.stdout.write(json.dumps(result.to_json()) + "\n")
    else:
        _print(result)
    for note in result.notes:
        common.err.print(note, highlight=False)
    if not result.written:
        raise typer.Exit(common.EXIT_FOUND)


PARAMETER_COLUMNS = ("parameter", "prior", "value", "95 % interval", "unit", "identifiable",
                     "reason")  # fmt: skip


def parameter_rows(parameters: Sequence[ParameterResult]) -> list[tuple[str, ...]]:
    """One row per parameter [SI] (:data:`PARAMETER_COLUMNS`); ``identifiable`` is ``yes``,
    ``no``, ``stand-in`` (fitted in the stead of held values it cannot be told from) or
    ``trade-off`` (fitted, one point of a curved valley along which it trades off)."""
    rows = []
    for p in parameters:
        interval = "–" if p.ci95 is None else f"{_si(p.ci95[0])} to {_si(p.ci95[1])}"
        if p.ci95 is not None and p.stands_in_for:  # the welds' interval, the partner held
            interval += f" given {', '.join(p.stands_in_for)} at the prior"
        verdict = (
            "yes" if p.identifiable
            else "stand-in" if p.stands_in_for
            else "trade-off" if p.trades_with
            else "no"
        )  # fmt: skip
        rows.append((p.name, _si(p.prior), _si(p.value), interval, p.unit, verdict, p.reason))
    return rows


def _print(result: CalibrationResult) -> None:
    print_table(PARAMETER_COLUMNS, parameter_rows(result.parameters), title="calibration [SI]")
    print_table(
        ("signal", "NRMSE prior [%]", "NRMSE calibrated [%]"),
        [(s, f"{100 * b:.2f}", f"{100 * result.after.nrmse[s]:.2f}")
         for s, b in result.before.nrmse.items()],
        title=f"held-out welds: {', '.join(result.welds_held_out)}",
    )  # fmt: skip
    if result.written:
        common.out.print(f"wrote {result.out}", highlight=False, soft_wrap=True)
