"""Every command has ``--help`` with an example; a command without one fails this test."""

from __future__ import annotations

import re
import shlex

import pytest
import typer

from lfwbatch.cli.commands import COMMANDS
from lfwbatch.synth.cases import DEFAULT_MACHINE_ID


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
        (["--scheduler", "tcp://127.0.0.1:1"], "is for --backend dask"),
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


def _help_pages(root, width: int):
    """(path, help text) of every command and group, rendered ``width`` columns wide."""
    for path, command in _walk(root):
        ctx = command.make_context(
            "lfwbatch", [], resilient_parsing=True, terminal_width=width, max_content_width=width
        )
        yield path, command.get_help(ctx)


TYPE_TAG = re.compile(r"<[A-Za-z_][\w\[\], |]*>|\{[a-z_]+\}")


def test_help_has_metavars_not_type_tags(cli_app):
    root = typer.main.get_command(cli_app)
    for path, text in _help_pages(root, 80):
        where = f"lfwbatch {' '.join(path)} --help"
        assert not TYPE_TAG.findall(text), f"{where} shows type tags {TYPE_TAG.findall(text)}"
        assert "\\[" not in text, f"{where} shows a markup escape"
        options = text.split("\nOptions:\n", 1)[1] if "\nOptions:\n" in text else ""
        for line in options.splitlines():
            m = re.match(r"\s+(?:-\w, )?(--[\w-]+)(?: (\S+))?\s{2,}", line)
            if m and m.group(1) not in ("--help", "--version", "--debug", "--json", "--list"):
                if m.group(2) is None:
                    continue  # a flag: no metavar
                assert m.group(2).isupper() or "=" in m.group(2) or "." in m.group(2), line


def test_help_never_breaks_a_sentence_where_the_docstring_did(cli_app):
    """Rendered 10 000 columns wide, every paragraph and every option is one line: a line
    break left is one from the source, which must not reach the terminal."""
    root = typer.main.get_command(cli_app)
    for path, text in _help_pages(root, 10_000):
        where = f"lfwbatch {' '.join(path)} --help"
        body, _, rest = text.partition("\nArguments:\n")
        if not rest:
            body, _, rest = text.partition("\nOptions:\n")
        lines = body.splitlines()[1:]  # after the usage line
        in_example = False
        for line in lines:
            if not line.strip():
                in_example = False
                continue
            if line.strip() == "Example:":
                in_example = True
                continue
            if in_example:
                assert line.strip().startswith("lfwbatch "), f"{where}: {line!r}"
                continue
            assert re.search(r"[.:)]$", line), f"{where}: paragraph broken after {line!r}"
        for line in rest.splitlines():
            if line.strip() and not line.endswith(":"):
                assert re.match(r"  \S", line), f"{where}: option help broken before {line!r}"


def _examples(root):
    from lfwbatch.cli.help import examples

    for path, command in _walk(root):
        for example in examples(command.help):
            yield path, example


def test_every_example_parses_as_written(cli_app):
    """Each example's words go through the real parser (types, required options, choices),
    without running the command."""
    root = typer.main.get_command(cli_app)
    seen = 0
    for path, example in _examples(root):
        words = shlex.split(example)
        assert words[0] == "lfwbatch", example
        command, ctx, args = root, None, words[1:]
        while hasattr(command, "commands") and args and not args[0].startswith("-"):
            ctx = command.make_context("lfwbatch", [], parent=ctx, resilient_parsing=True)
            command = command.commands[args.pop(0)]
        if hasattr(command, "commands"):  # a group example: its options only
            continue
        command.make_context(path[-1] if path else "lfwbatch", args, parent=ctx)
        seen += 1
    assert seen >= len(COMMANDS) + 3  # every command and limits build/rebuild/show/remove


def test_a_broken_example_is_caught_by_the_parser(cli_app):
    root = typer.main.get_command(cli_app)
    command = root.commands["diagnose"]
    usage = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")
    with pytest.raises(usage):
        command.make_context("diagnose", ["weld.parquet", "--limits"])  # DB missing
    with pytest.raises(usage):
        command.make_context("diagnose", ["weld.parquet", "--limit", "db"])  # no such option


def test_the_limits_remove_example_uses_a_weld_id_synth_would_write(cli_app):
    root = typer.main.get_command(cli_app)
    (example,) = _examples_of(root, ("limits", "remove"))
    weld_id = shlex.split(example)[-1]
    # synth names welds MACHINE-YYYYMMDD-NNNNNNNN (lfwbatch/synth/cases.py)
    assert re.fullmatch(rf"{DEFAULT_MACHINE_ID}-20\d{{6}}-\d{{8}}", weld_id), weld_id


def _examples_of(root, path):
    return [e for p, e in _examples(root) if p == path]


def test_synth_help_default_machine_id_is_the_cases_default():
    from lfwbatch.cli import synth

    assert synth.DEFAULT_MACHINE_ID == DEFAULT_MACHINE_ID
