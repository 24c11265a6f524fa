"""A rich progress bar on stderr for per-weld batches (silent when not on a terminal)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from lfwbatch.cli.common import err, progress_enabled


@contextmanager
def weld_progress(total: int, label: str) -> Iterator[Callable[[dict[str, Any]], None]]:
    """Yield a callback that advances the bar by one weld per call."""
    if not progress_enabled() or total == 0:
        yield lambda _row: None
        return
    columns = (
        TextColumn(f"[bold]{label}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[last]}"),
    )
    with Progress(*columns, console=err, transient=False) as bar:
        task = bar.add_task(label, total=total, last="")
        yield lambda row: bar.update(task, advance=1, last=str(row.get("weld_id") or ""))
