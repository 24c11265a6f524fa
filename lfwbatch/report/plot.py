"""One embedded picture of a report, apart from matplotlib (a page can show a picture it
made before without importing it)."""

from __future__ import annotations

import base64
from dataclasses import dataclass

#: Line colours: recording, model, and a third for limits or residuals; alarms.
RECORDING = "#1f4e9c"
MODEL = "#d95f02"
LIMIT = "#2a9d3a"
ALARM = "#c0262d"


@dataclass(frozen=True)
class Plot:
    """One embedded picture: ``src`` a data URI, ``alt`` its text, size in CSS pixels."""

    src: str
    alt: str
    width_px: int
    height_px: int
    caption: str = ""


def data_uri(data: bytes, mime: str) -> str:
    """``data`` as a base64 ``data:`` URI of type ``mime`` (the only images a report's
    Content-Security-Policy allows)."""
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"
