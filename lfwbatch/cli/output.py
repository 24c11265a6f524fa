"""Tables on stdout: boxed and coloured on a terminal, tab-separated everywhere else.

Every command prints its tables through :func:`print_table`. On a terminal a rich table
fits the window (a long cell folds onto a second line, it is never cut with an ellipsis).
Off a terminal (cron logs, pipes, files) the table is plain text for scripts: an optional
``# title`` line, a header line, then one line per row, cells separated by a tab, never
wrapped or shortened, no colour or markup; ``cut -f1`` gives the first column. A cell's
tabs and line breaks become spaces so that a row stays one line.

Column headers carry their unit in brackets where the column has one (``wall [s]``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from rich.console import Console
from rich.table import Table
from rich.text import Text

from lfwbatch.cli import common


@dataclass(frozen=True)
class Cell:
    """A table cell with a rich style used on a terminal only (``"bold red"``)."""

    text: str
    style: str = ""


def _plain(value: str | Cell) -> str:
    text = value.text if isinstance(value, Cell) else str(value)
    return " ".join(text.replace("\t", " ").splitlines())


def _rich(value: str | Cell) -> Text:
    if isinstance(value, Cell):
        return Text(value.text, style=value.style)
    return Text(str(value))


def print_table(
    columns: Sequence[str],
    rows: Iterable[Sequence[str | Cell]],
    title: str | None = None,
    console: Console | None = None,
) -> None:
    """Print a table on ``console`` (stdout by default); cells are text, never markup."""
    console = console or common.out
    rows = [list(r) for r in rows]
    for row in rows:
        if len(row) != len(columns):
            raise ValueError(f"table row has {len(row)} cells for {len(columns)} columns")
    if console.is_terminal:
        table = Table(title=None if title is None else _rich(title))
        for column in columns:  # text, not markup: "wall [s]" keeps its unit
            table.add_column(_rich(column), overflow="fold")
        for row in rows:
            table.add_row(*(_rich(c) for c in row))
        console.print(table, soft_wrap=False)
        return
    lines = [] if title is None else [f"# {_plain(title)}"]
    lines.append("\t".join(_plain(c) for c in columns))
    lines += ["\t".join(_plain(c) for c in row) for row in rows]
    console.file.write("\n".join(lines) + "\n")
    console.file.flush()
