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


def test_usage_errors_exit_2_with_usage_not_internal_error():
    from tests.cli.conftest import invoke

    for args in (["check", ".", "--bogus"], ["nosuchcommand"], ["simulate"]):
        code, out, err = invoke(args)
        assert code == 2, args
        assert "internal error" not in out + err, args


def test_bad_jobs_and_backend_are_usage_errors(tmp_path):
    from lfwbatch.io.recording import write_weld
    from tests.cli.conftest import invoke
    from tests.weldfactory import make_weld

    write_weld(make_weld(), tmp_path / "w.parquet")
    for extra, words in (
        (["--jobs", "0"], "--jobs must be"),
        (["--backend", "nonsense"], "--backend"),
    ):
        code, out, err = invoke(
            ["simulate", tmp_path / "w.parquet", "--out", tmp_path / "o", *extra]
        )
        assert code == 2 and words in err and "internal error" not in err, extra


def test_error_text_in_brackets_is_not_eaten_as_markup(tmp_path):
    from tests.cli.conftest import invoke

    bad = tmp_path / "map.toml"
    bad.write_text("[nonsense]\nx = 1\n")
    code, out, err = invoke(["check", tmp_path, "--channels", bad])
    assert code == 2 and "nonsense" in out + err
