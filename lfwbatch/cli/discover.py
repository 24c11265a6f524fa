"""``lfwbatch discover``: locate model/recording mismatches, name the physics left out."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from lfwbatch.cli import common

if TYPE_CHECKING:
    from lfwbatch.discover import DiscoveryResult


@contextmanager
def _progress() -> Iterator[tuple[Callable[[str], None], Callable[[int], None]]]:
    """(say, tick): stage lines and a running count of model runs on stderr (terminal only)."""
    if not common.progress_enabled():
        yield (lambda _line: None), (lambda _n: None)
        return
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    with Progress(
        SpinnerColumn(), TextColumn("[bold]discover"), TextColumn("{task.completed} model runs"),
        TimeElapsedColumn(), TextColumn("{task.fields[stage]}"), console=common.err,
    ) as bar:  # fmt: skip
        task = bar.add_task("discover", total=None, stage="")

        def say(line: str) -> None:
            bar.update(task, stage=line.strip()[:70])
            bar.console.print(line, highlight=False, markup=False)

        yield say, lambda n: bar.update(task, advance=n)


def command(
    welds: Annotated[
        list[Path],
        typer.Argument(
            help="Fault-free weld files (or folders of them) of one component, at most a "
            "dozen is enough.",
            metavar="WELDS...",
        ),
    ],
    out: Annotated[
        Path,
        typer.Option(
            "--out", "-o", help="Folder for machine.toml and discover.html.", metavar="DIR"
        ),
    ],
    machine: common.MachineOpt = None,
    jobs: common.JobsOpt = 1,
    held_out: Annotated[
        int | None,
        typer.Option(
            "--held-out", help="Welds held out for judging (default: a quarter).", metavar="K"
        ),
    ] = None,
    no_calibrate: Annotated[
        bool,
        typer.Option(
            "--no-calibrate",
            help="Skip the calibration of the sheet's assumed values that runs first.",
        ),
    ] = False,
    candidates: Annotated[
        str | None,
        typer.Option(
            "--candidates",
            metavar="ID,...",
            help="Comma-separated effect ids to consider (default: the whole library).",
        ),
    ] = None,
    channels: common.ChannelsOpt = None,
    meta: common.MetaOpt = None,
    repair: common.RepairOpt = False,
    repair_max_gap: common.RepairGapOpt = 0.02,
    resample: common.ResampleOpt = None,
    json_out: common.JsonOpt = False,
) -> None:
    """Find the physics the model leaves out: calibrate the sheet on training welds,
    locate where the residual sits (signal x phase x kind, against noise and weld-to-weld
    spread), rank the candidate physics by their own signatures, fit the best, accept one
    only if held-out welds improve beyond their spread, and say "unexplained" where no
    known physics explains the mismatch. Writes DIR/machine.toml (the calibrated sheet
    with the accepted terms, for --machine) and DIR/discover.html. Exit 0 when it ran
    (whatever it found), 2 on bad input.

    Example: lfwbatch discover archive/welds --out found --jobs 2

    Example: lfwbatch discover archive/welds --out found --json --no-calibrate

    A machine the sheet does not describe: calibrate it first, then discover on its sheet.

    Example: lfwbatch calibrate archive/welds --out cal.toml --jobs 2

    Example: lfwbatch discover archive/welds --machine cal.toml --out found --jobs 2
    """
    from lfwbatch.discover import DiscoverOptions, discover  # scipy: imported on use
    from lfwbatch.io.options import read_options
    from lfwbatch.io.recording import find_weld_files
    from lfwbatch.report.discover import write_report

    files = find_weld_files(welds)
    options = DiscoverOptions(
        machine_path=str(machine) if machine else None,
        read=read_options(channels, meta, repair, repair_max_gap, resample),
        jobs=jobs,
        held_out=held_out,
        candidates=None
        if candidates is None
        else tuple(c.strip() for c in candidates.split(",") if c.strip()),
        **({"calibrate_params": ()} if no_calibrate else {}),
    )
    with _progress() as (say, tick):
        result = discover(files, out, options, say=say, tick=tick)
        say("writing the report")
        page = write_report(result, Path(out) / "discover.html")
    common.err.print(f"sheet: {result.sheet}\nreport: {page}", highlight=False)
    for note in result.notes:
        common.err.print(note, highlight=False, markup=False)
    if json_out:
        sys.stdout.write(json.dumps(result.to_json()) + "\n")
    else:
        _print(result)


def _print(result: DiscoveryResult) -> None:
    from lfwbatch.cli.output import print_table

    rows = []
    for f in [*result.findings, *result.uncertain]:
        params = ", ".join(
            f"{k.split('.')[-1]}={v['value']:.4g} {v['unit']}" for k, v in f.parameters.items()
        )
        before, after = f.nrmse_before.get(f.signal), f.nrmse_after.get(f.signal)
        spectral = f.nrmse_by_spectrum_before.get(f.signal), f.nrmse_by_spectrum_after.get(f.signal)
        rows.append({
            "effect": f.effect + (" (uncertain)" if f.uncertain else ""),
            "signal": f.signal, "phase": f.phase, "kind": f.kind, "where": f.where,
            "share": f"{100 * f.share:.0f} %",
            "NRMSE before -> after": "-" if before is None else f"{100 * before:.1f} -> {100 * after:.1f} %",
            "by spectrum in contact, forging": "-" if None in spectral
            else f"{100 * spectral[0]:.1f} -> {100 * spectral[1]:.1f} %",
            "stability": f"{f.stability:.2f}", "parameters": params or "-",
        })  # fmt: skip
    if not rows:
        common.out.print("no mismatch beyond noise and weld-to-weld spread", highlight=False)
        return
    print_table(list(rows[0]), [list(r.values()) for r in rows], title="findings (held-out welds)")
