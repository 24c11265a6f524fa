"""Self-contained HTML reports: a shared base template, embedded figures, sortable tables.

Reports open offline (no fetches, assets embedded) and escape every string they show.
"""

from lfwbatch.report.figures import Plot, embed, mpl_text, new_figure, overlay
from lfwbatch.report.render import render_html, write_html
from lfwbatch.report.validation import SignalExample, write_validation_report, zoom_window

__all__ = [
    "Plot",
    "SignalExample",
    "embed",
    "mpl_text",
    "new_figure",
    "overlay",
    "render_html",
    "write_html",
    "write_validation_report",
    "zoom_window",
]
