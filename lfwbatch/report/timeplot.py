"""Panels stacked on one time axis, drawn as SVG text (no plotting library).

The fault report draws every monitored signal of a faulty weld as two to five panels on
one time axis (thesis figures 61-72). Drawn with matplotlib, 15 signals took 2.6-2.9 s of
CPU per weld (text layout and the artists' Python machinery, not the pixels: matplotlib's
own SVG output took as long), the work of 26 fault-free welds in the nightly run. Written
here as SVG they take a few milliseconds each.

Coordinates are whole pixels, each line a path of relative steps, with the inner points of
level runs left out: a trace thinned by :func:`minmax_decimate` to about two points per
pixel column looks the same and a plot stays some tens of kilobytes. The style follows
:mod:`lfwbatch.report.figures`: a light grid below the data, no top or right frame,
legends to the right of the data, every other weld phase shaded.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lfwbatch.report.plot import ALARM, GRID, INK, SVG_FONT, svg_text

PHASE_SHADE = "#eceff4"
PHASE_EDGE = "#aab2bd"
#: Margins [px]: left (tick labels, y label), right (legends), top (title, phase names),
#: bottom (time axis).
MARGINS = (82, 150, 52, 46)
#: Gap between panels [px].
GAP = 14


@dataclass(frozen=True)
class Line:
    """A trace [display unit] on the panel's time axis; NaN leaves a gap."""

    y: np.ndarray
    colour: str
    width: float = 0.8
    label: str | None = None
    dash: str | None = None  # an SVG stroke-dasharray [px], e.g. "4 2"


@dataclass(frozen=True)
class Band:
    """The area between ``low`` and ``high`` [display unit], at ``opacity``."""

    low: np.ndarray
    high: np.ndarray
    colour: str
    opacity: float
    label: str | None = None


@dataclass(frozen=True)
class Panel:
    """One panel: its bands and lines (drawn in that order), its y label, and optionally a
    fixed value range (low < high) and ticks, or ``bottom``, the lowest value shown (the
    range's top from the data; values below are cut off), or ``note``, a text in place of
    data."""

    items: Sequence[Line | Band]
    y_label: str
    y_range: tuple[float, float] | None = None
    y_ticks: Sequence[float] | None = None
    bottom: float | None = None
    note: str | None = None

    def __post_init__(self) -> None:
        if self.y_range is not None and not self.y_range[0] < self.y_range[1]:
            raise ValueError(f"panel {self.y_label!r}: y_range must rise, got {self.y_range}")


def nice_ticks(low: float, high: float, most: int = 6) -> list[float]:
    """Round values inside ``low``..``high`` (low < high) at a step of 1, 2, 2.5 or 5 times a
    power of ten, at most ``most`` of them."""
    span = high - low
    if not span > 0:
        return [low]
    for scale in (1.0, 2.0, 2.5, 5.0, 10.0):
        step = scale * 10.0 ** math.floor(math.log10(span / most))
        first = math.ceil(low / step - 1e-9)
        ticks = [k * step for k in range(first, math.floor(high / step + 1e-9) + 1)]
        if len(ticks) <= most:
            return [0.0 if abs(v) < 1e-9 * step else v for v in ticks]
    return [low, high]


def tick_text(value: float, ticks: Sequence[float]) -> str:
    """``value`` with the digits the ticks' step needs, so that no two ticks read alike: fixed
    decimals, or scientific notation when the ticks are very large or small."""
    step = min((abs(b - a) for a, b in zip(ticks, ticks[1:], strict=False)), default=abs(value))
    largest = max((abs(v) for v in ticks), default=abs(value))
    if step <= 0 or not math.isfinite(step):
        return f"{value:g}"
    decimals = -math.floor(math.log10(step))
    if not math.isclose(step, round(step, decimals), rel_tol=1e-6):
        decimals += 1  # 2.5, 0.25, ...
    if largest >= 1e6 or largest < 1e-3:
        digits = math.floor(math.log10(largest)) + decimals + 1
        return f"{value:.{max(digits, 1)}g}"
    return f"{value:.{max(decimals, 0)}f}"


def minmax_decimate(
    time_s: np.ndarray, series: list[np.ndarray], max_points: int = 2000
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Thin traces sharing ``time_s`` [s] to at most ``max_points`` points each, for plotting.

    The samples are cut into equal buckets; each bucket keeps its minimum and its maximum
    (in the order they occur) at the bucket's first and last time, so no spike is lost,
    however short. A bucket of NaN only stays NaN (a gap in the line). Traces that are
    short enough come back unchanged (as float arrays).
    """
    t = np.asarray(time_s, dtype=np.float64)
    ys = [np.asarray(y, dtype=np.float64) for y in series]
    n = t.size
    if n <= max_points:
        return t, ys
    k = math.ceil(n / (max_points // 2))  # samples per bucket
    nb = math.ceil(n / k)
    first = np.arange(nb) * k
    t_out = np.empty(2 * nb)
    t_out[0::2] = t[first]
    t_out[1::2] = t[np.minimum(first + k - 1, n - 1)]
    rows = np.arange(nb)
    out = []
    for y in ys:
        grid = np.concatenate([y, np.full(nb * k - n, np.nan)]).reshape(nb, k)
        nan = np.isnan(grid)
        i_lo = np.where(nan, np.inf, grid).argmin(axis=1)
        i_hi = np.where(nan, -np.inf, grid).argmax(axis=1)
        lo, hi = grid[rows, i_lo], grid[rows, i_hi]
        lo_first = i_lo <= i_hi
        thin = np.empty(2 * nb)
        thin[0::2] = np.where(lo_first, lo, hi)
        thin[1::2] = np.where(lo_first, hi, lo)
        out.append(thin)
    return t_out, out


def runs(ok: np.ndarray) -> list[slice]:
    """The runs of True in the boolean array ``ok``, as slices."""
    edges = np.flatnonzero(np.diff(np.r_[0, ok.astype(np.int8), 0]))
    return [slice(int(a), int(b)) for a, b in zip(edges[0::2], edges[1::2], strict=True)]


def path_data(x: np.ndarray, y: np.ndarray) -> str:
    """SVG path data through the points (``x``, ``y``) [px], rounded to whole pixels, one
    subpath per run of finite points (a NaN leaves a gap). Repeated points and the inner
    points of level runs are left out (they draw nothing)."""
    return "".join(_subpath(x[run], y[run]) for run in runs(np.isfinite(x) & np.isfinite(y)))


def band_data(x: np.ndarray, low: np.ndarray, high: np.ndarray) -> str:
    """SVG path data of the area between ``low`` and ``high`` [px] over ``x`` [px]: one
    closed outline per run where both are finite."""
    ok = np.isfinite(x) & np.isfinite(low) & np.isfinite(high)
    return "".join(
        _subpath(np.r_[x[run], x[run][::-1]], np.r_[high[run], low[run][::-1]]) + "z"
        for run in runs(ok)
    )


def _subpath(x: np.ndarray, y: np.ndarray) -> str:
    """One subpath through finite points [px]: an absolute move, then relative steps."""
    xi = np.rint(x).astype(np.int64)
    yi = np.rint(y).astype(np.int64)
    keep = np.ones(xi.size, dtype=bool)
    keep[1:-1] = ~((yi[1:-1] == yi[:-2]) & (yi[1:-1] == yi[2:]))
    xi, yi = xi[keep], yi[keep]
    new = np.r_[True, (np.diff(xi) != 0) | (np.diff(yi) != 0)]
    xi, yi = xi[new], yi[new]
    steps = np.empty(2 * (xi.size - 1), dtype=np.int64)
    steps[0::2], steps[1::2] = np.diff(xi), np.diff(yi)
    body = " ".join(map(str, steps.tolist())).replace(" -", "-")
    return f"M{xi[0]} {yi[0]}" + (f"l{body}" if body else "h0")


def _value_range(panel: Panel) -> tuple[float, float]:
    """The panel's shown values [display unit]: fixed, or the data's with a 5 % margin (from
    ``bottom`` up when it is set)."""
    if panel.y_range is not None:
        return panel.y_range
    parts = [np.asarray(a, dtype=np.float64) for item in panel.items
             for a in ((item.low, item.high) if isinstance(item, Band) else (item.y,))]  # fmt: skip
    values = np.concatenate([p[np.isfinite(p)] for p in parts]) if parts else np.empty(0)
    if panel.bottom is not None:
        low = panel.bottom
        high = float(values.max()) if values.size else low
        return (low, high + 0.05 * (high - low) if high > low else low + 1.0)
    if values.size == 0:
        return (0.0, 1.0)
    low, high = float(values.min()), float(values.max())
    if high - low <= 1e-12 * max(abs(low), abs(high)):
        pad = 0.05 * abs(high) if high else 1.0
        return (low - pad, high + pad)
    pad = 0.05 * (high - low)
    return (low - pad, high + pad)


def time_panels(
    time_s: np.ndarray,
    panels: Sequence[Panel],
    ratios: Sequence[float],
    size_px: tuple[int, int],
    title: str,
    title_colour: str = INK,
    phases: Sequence[tuple[str, float, float]] = (),
    marker_s: float | None = None,
    marker_colour: str = ALARM,
) -> str:
    """An SVG document of ``panels`` stacked on the time axis ``time_s`` [s] (heights in
    proportion to ``ratios``, all positive), ``size_px`` (width, height) [px]; the weld
    ``phases`` (name, start_s, end_s) shaded every other one and named above the top panel
    where the name fits; ``marker_s`` [s]: a dotted vertical line through every panel (the
    first fault)."""
    if len(ratios) != len(panels) or not all(r > 0 for r in ratios):
        raise ValueError(f"one positive height ratio per panel, got {list(ratios)}")
    width, height = size_px
    left, right, top, bottom = MARGINS
    plot_w = width - left - right
    total_h = height - top - bottom - GAP * (len(panels) - 1)
    t = np.asarray(time_s, dtype=np.float64)
    t0, t1 = (float(t[0]), float(t[-1])) if t.size >= 2 and t[-1] > t[0] else (0.0, 1.0)
    axis = _TimeAxis(t0, t1, left, plot_w)
    spans = [(name, max(a, t0), min(b, t1)) for name, a, b in phases]  # clipped to the axis
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'viewBox="0 0 {width} {height}" style="{SVG_FONT};font-size:10px">',
        f'<rect width="{width}" height="{height}" fill="white"/>',
        f'<text x="10" y="18" style="font-size:13px" fill="{title_colour}">'
        f"{svg_text(title)}</text>",
    ]
    x_ticks = nice_ticks(t0, t1, 12)
    y = float(top)
    for k, (panel, ratio) in enumerate(zip(panels, ratios, strict=True)):
        box = (y, total_h * ratio / sum(ratios))
        values = _value_range(panel)
        out.append(f'<g class="panel" data-panel="{k}">')
        out += _frame(panel, values, axis, box, x_ticks, spans)
        out += _data(panel, values, axis, box, axis.px(t))
        if marker_s is not None and t0 <= marker_s <= t1:
            xm = axis.px(marker_s)
            out.append(f'<line x1="{xm:.1f}" x2="{xm:.1f}" y1="{y:.1f}" y2="{y + box[1]:.1f}" '
                       f'stroke="{marker_colour}" stroke-dasharray="1.5 2.5"/>')  # fmt: skip
        out.append("</g>")
        if k == 0:
            out += _phase_names(spans, axis, y)
        y += box[1] + GAP
    base = y - GAP
    for v in x_ticks:
        out.append(f'<text x="{axis.px(v):.1f}" y="{base + 14:.1f}" text-anchor="middle" '
                   f'fill="{INK}">{tick_text(v, x_ticks)}</text>')  # fmt: skip
    out.append(f'<text x="{left + plot_w / 2:.1f}" y="{base + 34:.1f}" text-anchor="middle" '
               f'style="font-size:11px" fill="{INK}">time [s]</text>')  # fmt: skip
    out.append("</svg>")
    return "\n".join(out)


@dataclass(frozen=True)
class _TimeAxis:
    """Time ``t0``..``t1`` [s] across the plotting area from ``left``, ``width`` [px] wide."""

    t0: float
    t1: float
    left: float
    width: float

    def px(self, t):
        """The x [px] of times ``t`` [s] (a number or an array)."""
        return self.left + self.width * (np.asarray(t, dtype=np.float64) - self.t0) / (
            self.t1 - self.t0
        )


def _frame(
    panel: Panel,
    values: tuple[float, float],
    axis: _TimeAxis,
    box: tuple[float, float],
    x_ticks: list[float],
    spans: list[tuple[str, float, float]],
) -> list[str]:
    """Phase shading, grid, axes, y ticks and label, and the legend of one panel whose
    values ``values`` (low, high) [display unit] span ``box`` (top, height) [px]."""
    left, plot_w = axis.left, axis.width
    (lo, hi), (y, h) = values, box
    out = []
    for _, start, end in spans[1::2]:
        if end <= start:  # outside the axis
            continue
        x0, x1 = axis.px(start), axis.px(end)
        out.append(f'<rect x="{x0:.1f}" y="{y:.1f}" width="{x1 - x0:.1f}" height="{h:.1f}" '
                   f'fill="{PHASE_SHADE}"/>')  # fmt: skip
    for _, start, end in spans[1:]:
        if end <= start or start <= axis.t0:
            continue
        xe = axis.px(start)
        out.append(f'<line x1="{xe:.1f}" x2="{xe:.1f}" y1="{y:.1f}" y2="{y + h:.1f}" '
                   f'stroke="{PHASE_EDGE}" stroke-width="0.5"/>')  # fmt: skip
    for v in x_ticks:
        xv = axis.px(v)
        out.append(f'<line x1="{xv:.1f}" x2="{xv:.1f}" y1="{y:.1f}" y2="{y + h:.1f}" '
                   f'stroke="{GRID}" stroke-width="0.6"/>')  # fmt: skip
    y_ticks = list(panel.y_ticks) if panel.y_ticks is not None else nice_ticks(lo, hi, 5)
    for v in y_ticks:
        yv = y + h * (hi - v) / (hi - lo)
        out.append(f'<line x1="{left}" x2="{left + plot_w}" y1="{yv:.1f}" y2="{yv:.1f}" '
                   f'stroke="{GRID}" stroke-width="0.6"/>')  # fmt: skip
        out.append(f'<text x="{left - 5}" y="{yv + 3.5:.1f}" text-anchor="end" fill="{INK}">'
                   f"{tick_text(v, y_ticks)}</text>")  # fmt: skip
    out.append(f'<path d="M{left} {y:.1f}V{y + h:.1f}H{left + plot_w}" fill="none" '
               f'stroke="{INK}" stroke-width="0.8"/>')  # fmt: skip
    out.append(f'<text transform="translate(16,{y + h / 2:.1f}) rotate(-90)" '
               f'text-anchor="middle" fill="{INK}">{svg_text(panel.y_label)}</text>')  # fmt: skip
    lx = left + plot_w + 12
    for k, item in enumerate(item for item in panel.items if item.label):
        ly = y + 8 + 15 * k
        if isinstance(item, Band):
            out.append(f'<rect x="{lx}" y="{ly - 5:.1f}" width="18" height="10" '
                       f'fill="{item.colour}" fill-opacity="{item.opacity}"/>')  # fmt: skip
        else:
            dash = f' stroke-dasharray="{item.dash}"' if item.dash else ""
            out.append(f'<line x1="{lx}" x2="{lx + 18}" y1="{ly:.1f}" y2="{ly:.1f}" '
                       f'stroke="{item.colour}" stroke-width="{max(item.width, 1.0)}"{dash}/>')  # fmt: skip
        out.append(f'<text x="{lx + 24}" y="{ly + 3.5:.1f}" fill="{INK}">'
                   f"{svg_text(item.label)}</text>")  # fmt: skip
    return out


def _data(
    panel: Panel, values: tuple[float, float], axis: _TimeAxis, box: tuple[float, float],
    x: np.ndarray,
) -> list[str]:  # fmt: skip
    """The panel's bands and lines at ``x`` [px], clipped to its plotting area ``box`` (top,
    height) [px] for ``values`` (low, high) [display unit], or its note."""
    (lo, hi), (y, h) = values, box
    left, plot_w = axis.left, axis.width
    if panel.note is not None:
        return [f'<text x="{left + plot_w / 2:.1f}" y="{y + h / 2:.1f}" text-anchor="middle" '
                f'style="font-size:11px" fill="{INK}">{svg_text(panel.note)}</text>']  # fmt: skip

    def py(v: np.ndarray) -> np.ndarray:
        return y + h * (hi - np.asarray(v, dtype=np.float64)) / (hi - lo)

    out = [f'<svg x="{left}" y="{y:.1f}" width="{plot_w}" height="{h:.1f}" '
           f'viewBox="{left} {y:.1f} {plot_w} {h:.1f}" overflow="hidden">']  # fmt: skip
    for item in panel.items:
        if isinstance(item, Band):
            d = band_data(x, py(item.low), py(item.high))
            if d:
                out.append(f'<path d="{d}" fill="{item.colour}" fill-opacity="{item.opacity}"/>')
            continue
        d = path_data(x, py(item.y))
        if d:  # a line with no finite value is a legend entry only
            dash = f' stroke-dasharray="{item.dash}"' if item.dash else ""
            out.append(f'<path d="{d}" fill="none" stroke="{item.colour}" '
                       f'stroke-width="{item.width}" stroke-linejoin="round"{dash}/>')  # fmt: skip
    out.append("</svg>")
    return out


def _phase_names(spans: list[tuple[str, float, float]], axis: _TimeAxis, y: float) -> list[str]:
    """Phase names above the top panel, whose top is at ``y`` [px]; a name too long for its
    phase is left out."""
    out = []
    for name, start, end in spans:
        text = name.replace("_", " ")
        if axis.px(end) - axis.px(start) < 5.5 * len(text):  # too short, or outside the axis
            continue
        xm = axis.px((start + end) / 2)
        out.append(f'<text x="{xm:.1f}" y="{y - 4:.1f}" text-anchor="middle" '
                   f'style="font-size:9px" fill="#5b6573">{svg_text(text)}</text>')  # fmt: skip
    return out
