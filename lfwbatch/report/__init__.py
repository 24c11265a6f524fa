"""Self-contained HTML reports: a shared base template, embedded figures, sortable tables.

Reports open offline (no fetches, assets embedded) and escape every string they show. The
names below are imported on first use, so that a page without new figures (the morning
page of a quiet night) does not pay for matplotlib.
"""

from lfwbatch.lazy import lazy_attributes

#: Each public name and the module of this package that defines it.
_HOMES = {
    "Plot": "plot",
    "embed": "figures",
    "mpl_text": "figures",
    "new_figure": "figures",
    "overlay": "figures",
    "render_html": "render",
    "write_html": "render",
    "SignalExample": "validation",
    "write_validation_report": "validation",
    "zoom_window": "validation",
}

__all__ = sorted(_HOMES)

__getattr__ = lazy_attributes(__name__, _HOMES)
