"""Where a report's per-weld pages go and what they are called (no plotting imports, so
the morning page can link to them)."""

from __future__ import annotations

from pathlib import Path

from lfwbatch.io.store import safe_name


def pages_folder(path: str | Path) -> Path:
    """Where the per-weld pages of the report at ``path`` go: ``faults.html`` → ``faults/``
    (``faults`` → ``faults_welds/``)."""
    path = Path(path)
    return path.with_suffix("") if path.suffix else path.with_name(f"{path.name}_welds")


def page_names(weld_ids: list[str]) -> list[str]:
    """Deterministic, distinct page names for welds (``WELD.html``; a repeated id gets
    ``WELD~2.html``): a rerun overwrites the same pages."""
    seen: dict[str, int] = {}
    out = []
    for weld_id in weld_ids:
        stem = safe_name(weld_id)
        seen[stem] = seen.get(stem, 0) + 1
        out.append(f"{stem}.html" if seen[stem] == 1 else f"{stem}~{seen[stem]}.html")
    return out
