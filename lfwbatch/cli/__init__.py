"""The ``lfwbatch`` command line: one Typer app per command group, combined here.

Commands are thin: they parse options, call one library function and print. Errors derived
from :class:`~lfwbatch.errors.LfwError` become a one-line message and exit code 2;
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import sys

import typer

from lfwbatch import __version__
from lfwbatch.cli import common
from lfwbatch.cli.help import ManGroup

app = typer.Typer(
    name="lfwbatch",
    help=(
        "Model-based monitoring of linear friction welders (LF60 in-plane axis).\n\n"
        "Example: lfwbatch demo"
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    cls=ManGroup,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"lfwbatch {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
    debug: bool = typer.Option(False, "--debug", help="Show Python tracebacks on errors."),
) -> None:
    common.STATE.debug = debug


def _register() -> None:
    from lfwbatch.cli import commands

    commands.register(app)


def main() -> None:
    """Console-script entry point."""
    from lfwbatch.batch.heap import keep_freed_memory

    keep_freed_memory()  # the batches' workers inherit it
    _register()
    sys.exit(common.run(app))
