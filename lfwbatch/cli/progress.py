"""Progress on stderr, only on a terminal: a per-weld bar and stage lines.

The batch loops yield welds as they finish (joblib ``return_as="generator_unordered"``),
so the bar advances one weld at a time, naming the last weld done; the elapsed time runs
while the first welds are still being simulated (the model compiles on first use in a
fresh install). :func:`stage` says what a slow step after the welds is doing (drawing a
report). In cron, pipes and files nothing is printed: stdout stays the results only.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from rich.markup import escape

from lfwbatch.cli.common import err, progress_enabled


@contextmanager
def weld_progress(total: int, label: str) -> Iterator[Callable[[dict[str, Any]], None]]:
    """Yield a callback that advances the bar by one weld per call."""
    if not progress_enabled() or total == 0:
        yield lambda _row: None
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (
        SpinnerColumn(),
        TextColumn(f"[bold]{label}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("welds"),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
        TextColumn("{task.fields[last]}"),
    )
    with Progress(*columns, console=err, transient=False) as bar:
        task = bar.add_task(label, total=total, last="")
        yield lambda row: bar.update(task, advance=1, last=str(row.get("weld_id") or ""))


def stage(message: str) -> None:
    """One line on stderr saying what the command is doing now (only on a terminal)."""
    if progress_enabled():
        err.print(f"[bold]>[/] {escape(message)} ...", highlight=False)
