"""Matplotlib figures for reports, embedded as ``data:`` URIs (no files, no network).

Figures are made with :class:`matplotlib.figure.Figure` directly, never through pyplot,
so nothing global is touched and figures are freed when dropped. Text that comes from a
recording goes through :func:`mpl_text` so that a ``$`` is not read as mathtext.
"""

from __future__ import annotations

import io
import textwrap
from functools import cache

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from lfwbatch.io.weld import Weld
from lfwbatch.report.plot import ALARM as ALARM  # the colours, for the reports' figures
from lfwbatch.report.plot import LIMIT, MODEL, RECORDING, Plot, data_uri
from lfwbatch.report.units import axis_label, display_scale

DPI = 96
#: Colours in an embedded PNG's palette.
PALETTE = 128


@cache
def _font_codepoints() -> frozenset[int]:
    """The code points the default matplotlib font can draw."""
    from matplotlib import font_manager, ft2font, rcParams

    path = font_manager.findfont(font_manager.FontProperties(family=rcParams["font.family"]))
    return frozenset(ft2font.FT2Font(path).get_charmap())


def mpl_text(text: object, width: int = 60) -> str:
    """``text`` made safe for a matplotlib label: ``$`` escaped, wrapped onto lines of at
    most ``width`` characters at spaces (never cut: a weld id or a unit stays whole), and
    characters the font has no glyph for written as ``U+XXXX`` (a unicode weld id then draws
    without matplotlib's glyph warnings on stderr; the page's text keeps it whole)."""
    s = "\n".join(textwrap.wrap(str(text), width, break_long_words=False) or [""])
    drawable = _font_codepoints()
    s = "".join(c if ord(c) in drawable or c.isspace() else f"U+{ord(c):04X}" for c in s)
    return s.replace("$", r"\$")


def new_figure(
    width_in: float = 11.0,
    height_in: float = 3.2,
    nrows: int = 1,
    ncols: int = 1,
    sharex: bool = False,
) -> tuple[Figure, np.ndarray]:
    """A figure with a grid of styled axes (always returned as a 2-D array), laid out by
    matplotlib's constrained layout."""
    fig = Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained", facecolor="white")
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    for ax in axes.flat:
        style_axes(ax)
    return fig, axes


def style_axes(ax: Axes) -> None:
    """The house style: light grid below the data, no top/right frame."""
    ax.grid(True, color="#d9dde3", linewidth=0.6)
    ax.set_axisbelow(True)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    ax.tick_params(labelsize=8)


def embed(fig: Figure, alt: str, caption: str = "", fmt: str = "png") -> Plot:
    """Render ``fig`` to a data URI: a PNG with an adaptive palette of ``PALETTE`` colours
    (a quarter of the size of a full-colour one, no visible difference on line plots),
    or an SVG (``fmt="svg"``, for figures with few points)."""
    if fmt == "png":
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        rgb = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3])
        buf = io.BytesIO()
        rgb.quantize(colors=PALETTE, method=Image.Quantize.FASTOCTREE).save(buf, format="PNG")
        mime = "image/png"
    elif fmt == "svg":
        buf = io.BytesIO()
        fig.savefig(buf, format="svg", facecolor="white")
        mime = "image/svg+xml"
    else:
        raise ValueError(f"figure format must be 'png' or 'svg', got {fmt!r}")
    width, height = fig.get_size_inches() * fig.dpi
    return Plot(data_uri(buf.getvalue(), mime), alt, int(round(width)), int(round(height)), caption)


def overlay(
    ax: Axes,
    time_s: np.ndarray,
    actual: np.ndarray,
    model: np.ndarray,
    channel: str,
    window: tuple[float, float] | None = None,
) -> None:
    """Recording and model of ``channel`` against time [s], in display units, with legend.

    ``window`` (start, end) [s] limits the plot to that span.
    """
    scale, _ = display_scale(channel)
    t = np.asarray(time_s, dtype=float)
    a = np.asarray(actual, dtype=float)
    m = np.asarray(model, dtype=float)
    if window is not None:
        keep = (t >= window[0]) & (t <= window[1])
        t, a, m = t[keep], a[keep], m[keep]
        if t.size:
            ax.set_xlim(window)
    ax.plot(t, a * scale, color=RECORDING, linewidth=0.9, label="recording")
    ax.plot(t, m * scale, color=MODEL, linewidth=0.9, linestyle="--", label="model")
    ax.set_xlabel("time [s]", fontsize=9)
    ax.set_ylabel(mpl_text(axis_label(channel), 24), fontsize=9)
    legend_outside(ax)


#: Colour of a refitted model (calibrated, or with a discovered term) beside the old one.
REFITTED = "#2a9d3a"


def before_after(
    weld: Weld,
    window: tuple[float, float],
    signals: list[str],
    before: dict[str, np.ndarray],
    after: dict[str, np.ndarray] | None,
    labels: tuple[str, str],
    alt: str,
    caption: str,
) -> Plot:
    """``signals`` of ``weld`` over ``window`` (start, end) [s], one panel each: the
    recording, the old model's ``before`` channels (dashed) and the refitted ``after``
    (none: only the old one), named by ``labels``; in display units."""
    fig, axes = new_figure(10.0, 2.0 * len(signals) + 0.5, nrows=len(signals), sharex=True)
    keep = (weld.time_s >= window[0]) & (weld.time_s <= window[1])
    if not keep.any():
        keep = np.ones_like(weld.time_s, dtype=bool)
    t = weld.time_s[keep]
    for ax, s in zip(axes[:, 0], signals, strict=True):
        k, _ = display_scale(s)
        ax.plot(t, weld[s][keep] * k, color=RECORDING, linewidth=1.0, label="recording")
        ax.plot(t, before[s][keep] * k, color=MODEL, linewidth=0.9, linestyle="--",
                label=labels[0])  # fmt: skip
        if after is not None:
            ax.plot(t, after[s][keep] * k, color=REFITTED, linewidth=0.9, label=labels[1])
        ax.set_ylabel(mpl_text(axis_label(s), 40), fontsize=8)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("time [s]", fontsize=9)
    return embed(fig, alt, caption=caption)


def periods_window(span: tuple[float, float], frequency_hz: float, periods: int) -> tuple:
    """``periods`` periods [s] from the middle of ``span`` (start, end) [s], within it."""
    start, end = span
    mid = 0.5 * (start + end)
    return mid, min(end, mid + periods / max(frequency_hz, 1.0))


def legend_outside(ax: Axes, fontsize: float = 8) -> None:
    """The axes' legend to the right of its plot area, never over the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=fontsize, frameon=False)


def band(ax: Axes, low: float, high: float, label: str) -> None:
    """A shaded horizontal band (a limit) with dashed edges, labelled once in the legend."""
    ax.axhspan(low, high, color=LIMIT, alpha=0.12, linewidth=0, label=label)
    for y in (low, high):
        ax.axhline(y, color=LIMIT, linewidth=0.9, linestyle="--")
