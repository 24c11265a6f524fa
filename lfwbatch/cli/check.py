"""``lfwbatch check``: list every problem of weld recordings; exit 0 only if all are usable."""

from __future__ import annotations

import json
from typing import Annotated, Any

import typer
from rich.markup import escape

from lfwbatch.cli.common import (
    EXIT_BAD_INPUT,
    ChannelsOpt,
    JsonOpt,
    MachineOpt,
    MetaOpt,
    RepairGapOpt,
    RepairOpt,
    ResampleOpt,
    WeldsArg,
    out,
)

PhasesOpt = Annotated[
    bool, typer.Option("--phases", help="Also print the weld-cycle phase boundaries found.")
]


def _print_report(report: Any, show_phases: bool) -> None:
    """One file's ``FileReport``: usable or not, every problem with what to do."""
    path = escape(report.path)
    if report.usable:
        out.print(
            f"[green]ok[/]  {path}: weld {escape(report.weld_id or '')}, {report.samples} samples "
            f"at {report.sample_rate_hz:.6g} Hz, {report.duration_s:.4g} s",
            soft_wrap=True,
        )
    else:
        n_err, n_warn = len(report.errors), len(report.warnings)
        out.print(
            f"[bold red]NOT USABLE[/]  {path}: {n_err} error(s), {n_warn} warning(s)",
            soft_wrap=True,
        )
    for p in report.problems:
        style = "red" if p.is_error else "yellow"
        where = p.location()
        out.print(
            f"    [{style}]{p.severity}[/] {escape(where + ': ' if where else '')}"
            f"{escape(p.message)}.\n      what to do: {escape(p.fix)}",
            soft_wrap=True,
        )
    if report.processing:
        out.print(f"    applied on read: {escape(', '.join(report.processing))}", soft_wrap=True)
    if show_phases and report.phases is not None:
        ph = report.phases
        out.print(
            f"    phases (f = {ph.frequency_hz:.4g} Hz, amplitude {ph.amplitude_m:.4g} m):",
            soft_wrap=True,
        )
        for name, (start, end) in ph.boundaries.items():
            out.print(
                f"      {name:<13} {start:9.4f} s .. {end:9.4f} s  ({end - start:.4f} s)",
                soft_wrap=True,
            )
        for note in ph.notes:
            out.print(f"      note: {escape(note)}", soft_wrap=True)


def command(
    paths: WeldsArg,
    phases: PhasesOpt = False,
    json_out: JsonOpt = False,
    channels: ChannelsOpt = None,
    meta: MetaOpt = None,
    repair: RepairOpt = False,
    repair_max_gap: RepairGapOpt = 0.02,
    resample: ResampleOpt = None,
    machine: MachineOpt = None,
) -> None:
    """Check weld recordings against the data contract.

    Lists every problem of each file, with what to do about it. Pressures are checked
    against the machine sheet's supply pressure, positions against the actuator's stroke.
    Every other command reads welds through the same gate, so what check accepts they can
    process. Exit code 0 when every file is usable, 2 otherwise.

    Example: lfwbatch check archive/welds --phases

    Example: lfwbatch check export.csv --channels plant.toml --meta component=blisk-a --json
    """
    from lfwbatch.io.check import check_paths
    from lfwbatch.io.options import read_options
    from lfwbatch.machine.sheet import load_machine

    options = read_options(channels, meta, repair, repair_max_gap, resample)
    sheet = load_machine(machine)
    reports = check_paths(paths, options, sheet)
    usable = sum(r.usable for r in reports)
    if json_out:
        doc = {
            "total": len(reports),
            "usable": usable,
            "files": [r.to_dict() for r in reports],
        }
        if not phases:
            for f in doc["files"]:
                f.pop("phases")
        out.print(
            json.dumps(doc, indent=2), markup=False, highlight=False, emoji=False, soft_wrap=True
        )
    else:
        for report in reports:
            _print_report(report, phases)
        out.print(f"{usable} of {len(reports)} file(s) usable", soft_wrap=True)
    if usable < len(reports):
        raise SystemExit(EXIT_BAD_INPUT)
