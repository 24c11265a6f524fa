"""Shared command-line plumbing: option types, error handling, consoles, exit codes."""

from __future__ import annotations

import json
import sys
import traceback
from collections.abc import Collection, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape

from lfwbatch.errors import Interrupted, LfwError

EXIT_OK = 0
EXIT_FOUND = 1  # the command's answer is "found something" (a fault, a problem)
EXIT_BAD_INPUT = 2
EXIT_LOCKED = 75  # EX_TEMPFAIL: another writer holds the lock; try again later


def batch_exit_code(statuses: Iterable[str], found: Collection[str], bad: Collection[str]) -> int:
    """The exit code of a batch from its welds' statuses: 1 when any weld has a ``found``
    status (a fault), whatever else happened; else 2 when any has a ``bad`` one (bad
    input); else 0. The same with or without ``--json``."""
    seen = set(statuses)
    if seen & set(found):
        return EXIT_FOUND
    return EXIT_BAD_INPUT if seen & set(bad) else EXIT_OK


#: Results, tables and --json go to stdout; progress and logs to stderr. A line is never
#: wrapped or cut by the console (``soft_wrap``): off a terminal (cron, pipes) a weld id or a
#: path stays whole on its line; tables go through :mod:`lfwbatch.cli.output`.
out = Console(soft_wrap=True, emoji=False)
err = Console(stderr=True, soft_wrap=True, emoji=False)


@dataclass
class _State:
    debug: bool = False


STATE = _State()


def _click_errors() -> tuple[type, type]:
    """The usage-error and abort classes Typer raises, found through Typer's public names.

    Typer 0.29 vendors its own click (``typer._click``) and no longer depends on click;
    older Typer re-exports click's classes. ``typer.BadParameter`` derives from the usage
    error and ``typer.Abort`` is the abort in both, so neither ``click`` nor a private module
    is imported.
    """
    usage = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")
    return usage, typer.Abort


class _Watched:
    """``sys.stdout`` that remembers whether anything was written to it."""

    def __init__(self, stream):
        self.stream, self.written = stream, False

    def write(self, text: str) -> int:
        self.written = self.written or bool(text)
        return self.stream.write(text)

    def __getattr__(self, name: str):
        return getattr(self.stream, name)


def _json_error(stdout: _Watched, message: str, code: int) -> None:
    """Under ``--json``, a command stopped before it printed anything prints one document
    ``{"error", "exit_code"}``, so a script always gets one."""
    if "--json" in sys.argv[1:] and not stdout.written:
        stdout.write(json.dumps({"error": message, "exit_code": code}) + "\n")


def run(app: typer.Typer) -> int:
    """Run the Typer app, turning project errors into messages and exit code 2."""
    usage, abort = _click_errors()
    stdout = sys.stdout = _Watched(sys.stdout)
    try:
        code = app(standalone_mode=False, prog_name="lfwbatch")  # returns typer.Exit's code
    except LfwError as exc:
        if STATE.debug:
            traceback.print_exc()
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
        code = EXIT_LOCKED if type(exc).__name__ == "LockHeld" else EXIT_BAD_INPUT
        _json_error(stdout, str(exc), code)
        return code
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except SystemExit as exc:
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_BAD_INPUT
    except Interrupted as exc:  # SIGTERM or SIGINT during a batch: its workers are gone
        err.print(f"interrupted: {exc}; the welds finished so far are kept")
        return 128 + exc.signum
    except KeyboardInterrupt:
        err.print("interrupted")
        return 130
    except usage as exc:
        exc.show()
        _json_error(stdout, exc.format_message(), EXIT_BAD_INPUT)
        return EXIT_BAD_INPUT
    except abort:
        return EXIT_BAD_INPUT
    except Exception as exc:  # anything unexpected
        if STATE.debug:
            traceback.print_exc()
        text = f"{type(exc).__name__}: {exc}"
        err.print(
            f"[bold red]internal error:[/] {escape(text)} "
            "(run with --debug for the traceback and report it)",
            highlight=False,
        )
        _json_error(stdout, f"internal error: {text}", EXIT_BAD_INPUT)
        return EXIT_BAD_INPUT
    finally:
        sys.stdout = stdout.stream
    return code if isinstance(code, int) else EXIT_OK


def progress_enabled() -> bool:
    """Progress bars only on a terminal (never in cron or pipes)."""
    return sys.stderr.isatty()


MachineOpt = Annotated[
    Path | None,
    typer.Option(
        "--machine",
        help="Machine parameter sheet (TOML); default: the packaged LF60 sheet.",
        dir_okay=False,
        metavar="SHEET",
    ),
]
ChannelsOpt = Annotated[
    Path | None,
    typer.Option(
        "--channels",
        help="Channel map (TOML) for exports with other names or units.",
        metavar="MAP",
    ),
]
MetaOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--meta",
        help="Metadata default for exports that carry none (repeatable).",
        metavar="KEY=VALUE",
    ),
]
RepairOpt = Annotated[
    bool,
    typer.Option(
        "--repair",
        help="Fill NaN runs up to --repair-max-gap in the channels that drive the model "
        "(command, forge force, control mode) on read; lost samples of the others are left "
        "out of every comparison.",
    ),
]
RepairGapOpt = Annotated[
    float,
    typer.Option("--repair-max-gap", help="Longest NaN run --repair fills [s].", metavar="SECONDS"),
]
ResampleOpt = Annotated[
    float | None,
    typer.Option(
        "--resample", help="Resample onto a uniform grid at this rate [Hz] on read.", metavar="HZ"
    ),
]
JobsOpt = Annotated[
    int, typer.Option("--jobs", "-j", help="Parallel worker processes.", metavar="N")
]
AnyMachineOpt = Annotated[
    bool,
    typer.Option(
        "--any-machine",
        help="Diagnose welds of a machine the limits were not learnt from against them anyway "
        "(machines differ: expect false faults; the record notes it).",
    ),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print machine-readable JSON on stdout.")]
BackendOpt = Annotated[
    str,
    typer.Option(
        "--backend",
        help="Where welds run: loky (processes on this machine), threading, or dask.",
        metavar="NAME",
    ),
]
SchedulerOpt = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        help="dask.distributed scheduler address, for --backend dask.",
        metavar="ADDRESS",
    ),
]
MeasuredSupplyOpt = Annotated[
    bool,
    typer.Option(
        "--measured-supply",
        help="Drive the model with the recorded supply_pressure_pa instead of the sheet's.",
    ),
]
WeldsArg = Annotated[
    list[Path],
    typer.Argument(
        help="Weld files (.parquet, .csv) or folders searched for them.",
        metavar="WELD...",
        show_default=False,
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
) -> Any:
    """The batch options (``SimulateOptions``) every simulating command builds from its
    command-line values."""
    from lfwbatch.batch.options import SimulateOptions
    from lfwbatch.io.options import read_options

    return SimulateOptions(
        machine_path=str(machine) if machine else None,
        read=read_options(channels, meta, repair, repair_max_gap, resample),
        measured_supply=measured_supply,
    )
