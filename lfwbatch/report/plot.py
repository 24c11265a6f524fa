"""One embedded picture of a report, apart from matplotlib (a page can show a picture it
made before without importing it)."""

from __future__ import annotations

import base64
import re
from dataclasses import dataclass
from html import escape

#: Line colours: recording, model, and a third for limits or residuals; alarms.
RECORDING = "#1f4e9c"
MODEL = "#d95f02"
LIMIT = "#2a9d3a"
ALARM = "#c0262d"
#: The SVG plots' text and axes colour, grid colour and font.
INK = "#1d232b"
GRID = "#d9dde3"
SVG_FONT = "font-family:DejaVu Sans,Arial,sans-serif"
_NOT_XML = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f]")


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


def svg_text(text: object) -> str:
    """``text`` escaped for SVG, without the control characters XML cannot hold (a weld id
    comes from a recording)."""
    return escape(_NOT_XML.sub("", str(text)))
