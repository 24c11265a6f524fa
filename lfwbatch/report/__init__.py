"""Self-contained HTML reports: a shared base template, embedded figures, sortable tables.

Reports open offline (no fetches, assets embedded) and escape every string they show. The
names below are imported on first use (PEP 562), so that a page without figures (the
morning page of a quiet night) does not pay for matplotlib.
"""

from importlib import import_module
from typing import Any

#: {name: module} of the package's public names.
_WHERE = {
    "Plot": "lfwbatch.report.plot",
    "embed": "lfwbatch.report.figures",
    "mpl_text": "lfwbatch.report.figures",
    "new_figure": "lfwbatch.report.figures",
    "overlay": "lfwbatch.report.figures",
    "render_html": "lfwbatch.report.render",
    "write_html": "lfwbatch.report.render",
    "SignalExample": "lfwbatch.report.validation",
    "write_validation_report": "lfwbatch.report.validation",
    "zoom_window": "lfwbatch.report.validation",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'lfwbatch.report' has no attribute {name!r}")
    return getattr(import_module(_WHERE[name]), name)
