"""A line chart on a logarithmic value axis, drawn as SVG text (no plotting library).

The morning page's drift plot is a few dozen points per signal; drawing it with matplotlib
meant importing matplotlib in the nightly run's tail (0.6 s of one core on a 500-weld
night, more than the drawing itself), so it is written here directly. The chart follows
the house style of :mod:`lfwbatch.report.figures` (light grid below the data, no top or
right frame, matplotlib's default colours) and scales with the page like an image.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from lfwbatch.report.plot import GRID, INK, SVG_FONT, svg_text

#: Line colours, in order (matplotlib's default colour cycle).
COLOURS = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
)  # fmt: skip
#: Margins of the plotting area [px]: left, right (the legend), top, bottom (the x labels).
MARGINS = (64, 190, 12, 78)
#: Most value ticks on the axis (an 11 px label needs about 20 px).
MAX_TICKS = 10


def log_ticks(low: float, high: float) -> list[float]:
    """Tick values [value units] inside ``low``..``high`` (both > 0) on a log axis: 1, 2
    and 5 times the powers of ten, or every digit when those are fewer than two, or the
    ends rounded inward to the fewest significant digits that keep them apart; more than
    :data:`MAX_TICKS` are thinned to every k-th power of ten."""
    first, last = math.floor(math.log10(low)), math.ceil(math.log10(high))
    for digits in ((1, 2, 5), tuple(range(1, 10))):
        ticks = [
            m * 10.0**k
            for k in range(first, last + 1)
            for m in digits
            if low <= m * 10.0**k <= high
        ]
        if len(ticks) > MAX_TICKS:
            decades = [10.0**k for k in range(first, last + 1) if low <= 10.0**k <= high]
            return decades[:: -(-len(decades) // MAX_TICKS)]
        if len(ticks) >= 2:
            return ticks
    for significant in range(2, 16):
        step = 10.0 ** (math.floor(math.log10(high)) - significant + 1)
        ends = [math.ceil(low / step) * step, math.floor(high / step) * step]
        ends = [float(f"{v:.{significant}g}") for v in ends]
        if low <= ends[0] < ends[1] <= high:
            return ends
    return [low, high]


def log_line_chart(
    series: Sequence[tuple[str, Sequence[float], Sequence[float]]],
    x_labels: Sequence[str],
    y_label: str,
    width_px: int,
    height_px: int,
    every: int = 1,
) -> str:
    """An SVG document: each of ``series`` (label, x positions [index into ``x_labels``],
    values > 0) as a line with round markers on a log value axis; every ``every``-th x label
    is written under the axis, turned 30 degrees. Values that are not positive and finite
    are left out (a log axis cannot show them)."""
    left, right, top, bottom = MARGINS
    plot_w, plot_h = width_px - left - right, height_px - top - bottom
    kept = [
        (label, [(x, y) for x, y in zip(xs, ys, strict=True) if math.isfinite(y) and y > 0])
        for label, xs, ys in series
    ]
    values = [y for _, points in kept for _, y in points]
    low, high = (min(values), max(values)) if values else (1.0, 10.0)
    if high <= low * 1.0001:  # one value: a decade around it
        low, high = low / math.sqrt(10.0), high * math.sqrt(10.0)
    pad = 0.05 * math.log10(high / low)
    lo, hi = math.log10(low) - pad, math.log10(high) + pad
    n = max(len(x_labels), 1)

    def px(x: float) -> float:
        return left + (plot_w * (x + 0.5) / n if n > 1 else plot_w / 2)

    def py(y: float) -> float:
        return top + plot_h * (hi - math.log10(y)) / (hi - lo)

    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width_px}" height="{height_px}" '
        f'viewBox="0 0 {width_px} {height_px}" style="{SVG_FONT};font-size:11px">',
        f'<rect width="{width_px}" height="{height_px}" fill="white"/>',
    ]
    for v in log_ticks(10.0**lo, 10.0**hi):
        y = py(v)
        out.append(f'<line x1="{left}" x2="{left + plot_w}" y1="{y:.1f}" y2="{y:.1f}" '
                   f'stroke="{GRID}" stroke-width="0.8"/>')  # fmt: skip
        out.append(f'<text x="{left - 6}" y="{y + 4:.1f}" text-anchor="end" fill="{INK}">'
                   f"{v:g}</text>")  # fmt: skip
    for i in range(0, len(x_labels), max(every, 1)):
        x = px(i)
        out.append(f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{top}" y2="{top + plot_h}" '
                   f'stroke="{GRID}" stroke-width="0.8"/>')  # fmt: skip
        out.append(
            f'<text transform="translate({x + 4:.1f},{top + plot_h + 14}) rotate(-30)" '
            f'text-anchor="end" fill="{INK}">{svg_text(x_labels[i])}</text>'
        )
    out.append(f'<path d="M{left},{top}V{top + plot_h}H{left + plot_w}" fill="none" '
               f'stroke="{INK}" stroke-width="0.8"/>')  # fmt: skip
    mid = top + plot_h / 2
    out.append(f'<text transform="translate(16,{mid:.1f}) rotate(-90)" text-anchor="middle" '
               f'fill="{INK}">{svg_text(y_label)}</text>')  # fmt: skip
    for k, (label, points) in enumerate(kept):
        colour = COLOURS[k % len(COLOURS)]
        xy = " ".join(f"{px(x):.1f},{py(y):.1f}" for x, y in points)
        if len(points) > 1:
            out.append(f'<polyline points="{xy}" fill="none" stroke="{colour}" '
                       f'stroke-width="1.5"/>')  # fmt: skip
        out.extend(
            f'<circle cx="{px(x):.1f}" cy="{py(y):.1f}" r="2.5" fill="{colour}"/>'
            for x, y in points
        )
        ly = top + 8 + 16 * k
        lx = left + plot_w + 14
        out.append(f'<line x1="{lx}" x2="{lx + 22}" y1="{ly}" y2="{ly}" stroke="{colour}" '
                   f'stroke-width="1.5"/><circle cx="{lx + 11}" cy="{ly}" r="2.5" '
                   f'fill="{colour}"/>')  # fmt: skip
        out.append(f'<text x="{lx + 28}" y="{ly + 4}" fill="{INK}">{svg_text(label)}</text>')
    out.append("</svg>")
    return "\n".join(out)
