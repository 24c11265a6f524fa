"""Every command has ``--help`` with an example; a command without one fails this test."""

from __future__ import annotations

import typer

from lfwbatch.cli.commands import COMMANDS


def _walk(command, path: tuple[str, ...] = ()):
    """Every (path, command) of the tree (typer vendors click: groups are found by their
    ``commands``)."""
    yield path, command
    if hasattr(command, "commands"):
        for name, sub in command.commands.items():
            yield from _walk(sub, (*path, name))


def test_every_command_has_help_with_an_example(cli_app, invoke):
    root = typer.main.get_command(cli_app)
    seen = list(_walk(root))
    names = {path[0] for path, _ in seen if path}
    assert {name for _, _, name in COMMANDS} <= names
    for path, command in seen:
        assert "Example" in (command.help or ""), (
            f"lfwbatch {' '.join(path)} has no example in its help"
        )
        code, out, err = invoke([*path, "--help"])
        assert code == 0, err
        assert "Example" in out, f"lfwbatch {' '.join(path)} --help shows no example"


def test_root_help_lists_the_commands(invoke):
    code, out, _ = invoke(["--help"])
    assert code == 0
    for _, _, name in COMMANDS:
        assert name in out
