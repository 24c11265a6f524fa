"""One embedded picture of a report, apart from matplotlib (a page can show a picture it
made before without importing it)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Plot:
    """One embedded picture: ``src`` a data URI, ``alt`` its text, size in CSS pixels."""

    src: str
    alt: str
    width_px: int
    height_px: int
    caption: str = ""
