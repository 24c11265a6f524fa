"""Run the ``lfwbatch`` command line in-process: ``invoke(args) -> (exit_code, stdout, stderr)``.

The helper goes through :func:`lfwbatch.cli.common.run`, so exit codes and error messages
are the ones a user gets from the console script.
"""

from __future__ import annotations

import io
import sys
from collections.abc import Callable, Sequence
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
import typer

from lfwbatch import cli
from lfwbatch.cli import common


def root_app() -> typer.Typer:
    """The root Typer app with every command of ``COMMANDS`` registered (once)."""
    if not cli.app.registered_commands and not cli.app.registered_groups:
        cli._register()
    return cli.app


def invoke(args: Sequence[str | Path]) -> tuple[int, str, str]:
    """Run ``lfwbatch ARGS...``; returns the exit code, stdout and stderr."""
    app = root_app()
    stdout, stderr = io.StringIO(), io.StringIO()
    argv = sys.argv
    sys.argv = ["lfwbatch", *(str(a) for a in args)]
    common.STATE.debug = False
    try:
        with redirect_stdout(stdout), redirect_stderr(stderr):
            code = common.run(app)
    finally:
        sys.argv = argv
        common.STATE.debug = False
    return code, stdout.getvalue(), stderr.getvalue()


@pytest.fixture(name="invoke")
def invoke_fixture() -> Callable[[Sequence[str | Path]], tuple[int, str, str]]:
    """:func:`invoke` as a fixture."""
    return invoke


@pytest.fixture
def cli_app() -> typer.Typer:
    """The root app with all commands registered."""
    return root_app()
