"""The SVG time panels of the fault report: ticks, compact paths that keep every point's
place, gaps, bands, and the document itself."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from lfwbatch.report.timeplot import (
    Band,
    Line,
    Panel,
    band_data,
    nice_ticks,
    path_data,
    tick_text,
    time_panels,
)


def decode(d: str) -> list[list[tuple[int, int]]]:
    """The absolute points of each subpath of ``path_data``'s output."""
    out = []
    for sub in re.findall(r"M[^M]+", d):
        head, _, body = sub.rstrip("z").partition("l")
        x, y = (int(v) for v in re.findall(r"-?\d+", head.replace("h0", "")))
        points = [(x, y)]
        steps = [int(v) for v in re.findall(r"-?\d+", body)]
        for dx, dy in zip(steps[0::2], steps[1::2], strict=True):
            x, y = x + dx, y + dy
            points.append((x, y))
        out.append(points)
    return out


@pytest.mark.parametrize(("low", "high"), [(0.0, 6.05), (-23.7, 21.2), (1e-4, 3.3e-4), (-0.1, 1.25),
                                           (199.3e5, 200.4e5), (-2e7, 2e7), (-6e6, 6e6),
                                           (-1e-3, -2e-4)])  # fmt: skip
def test_ticks_are_round_inside_the_range_and_few(low, high):
    ticks = nice_ticks(low, high, 6)
    assert 2 <= len(ticks) <= 6
    assert all(low - 1e-12 * abs(high) <= v <= high + 1e-12 * abs(high) for v in ticks)
    steps = np.diff(ticks)
    assert np.allclose(steps, steps[0])
    mantissa = steps[0] / 10.0 ** np.floor(np.log10(steps[0]))
    assert any(np.isclose(mantissa, m) for m in (1.0, 2.0, 2.5, 5.0))
    labels = [tick_text(v, ticks) for v in ticks]
    assert len(set(labels)) == len(labels)  # no two ticks read alike


def test_tick_text_shows_what_the_step_needs():
    assert [tick_text(v, [0.0, 0.25, 0.5]) for v in (0.0, 0.25, 0.5)] == ["0.00", "0.25", "0.50"]
    assert tick_text(150.0, [100.0, 150.0, 200.0]) == "150"
    assert tick_text(1.5e7, [0.0, 5e6, 1e7, 1.5e7]) == "1.5e+07"
    ticks = nice_ticks(-6e6, 6e6, 5)  # a step of 2.5e6
    assert [tick_text(v, ticks) for v in ticks] == ["-5e+06", "-2.5e+06", "0", "2.5e+06", "5e+06"]


def test_paths_keep_every_point_on_the_line_and_break_at_gaps():
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 900, 3000))
    y = np.round(np.cumsum(rng.normal(0, 0.6, 3000)))  # many level runs and repeats
    y[1000:1100] = np.nan
    subpaths = decode(path_data(x, y))
    assert len(subpaths) == 2
    for run, points in zip((slice(0, 1000), slice(1100, 3000)), subpaths, strict=True):
        original = list(zip(np.rint(x[run]).astype(int), np.rint(y[run]).astype(int), strict=True))
        assert len(points) < 0.8 * len(original)  # level runs and repeats left out
        k = 0
        for p in original:  # each original point is a kept one or on a level segment
            while p != points[k] and not (
                k + 1 < len(points)
                and points[k][1] == points[k + 1][1] == p[1]
                and points[k][0] <= p[0] <= points[k + 1][0]
            ):
                k += 1
                assert k < len(points), f"{p} is not on the drawn line"
        assert points[-1] == original[-1] and points[0] == original[0]


def test_a_band_is_one_closed_outline_per_run():
    x = np.arange(10.0) * 10
    low, high = np.zeros(10), np.arange(10.0)
    high[4] = np.nan
    d = band_data(x, low, high)
    outlines = decode(d)
    assert d.count("z") == 2 and len(outlines) == 2
    assert outlines[0][0] == (0, 0) and (30, 3) in outlines[0] and (30, 0) in outlines[0]


def test_the_document_is_valid_svg_with_escaped_text():
    t = np.linspace(0.0, 2.0, 500)
    panels = [
        Panel([Band(-np.ones(500), np.ones(500), "#2a9d3a", 0.2, "± limit"),
               Line(np.sin(9 * t), "#222222", 0.6, "<residual> & co")], "residual [kN]"),
        Panel([], "signal [mm]", note="recording or model not available"),
    ]  # fmt: skip
    svg = time_panels(t, panels, [3.0, 1.0], (800, 300), 'Weld "<x>"', phases=[
        ("contact", 0.0, 0.5), ("hold", 0.5, 1.5), ("forging", 1.5, 2.0)], marker_s=1.2)  # fmt: skip
    root = ET.fromstring(svg)  # well-formed XML
    assert root.get("width") == "800" and root.get("height") == "300"
    texts = [e.text for e in root.iter("{http://www.w3.org/2000/svg}text")]
    assert 'Weld "<x>"' in texts and "<residual> & co" in texts and "forging" in texts
    assert "recording or model not available" in texts
    assert svg.count('<g class="panel"') == 2
    assert svg.count('stroke-dasharray="1.5 2.5"') == 2  # the marker through both panels


def test_phases_stay_inside_the_axis_and_bottom_cuts_below():
    """A phase running past the axis is shaded only up to its end; a panel with ``bottom``
    starts there, its values below cut off, and a constant signal still gets a range."""
    t = np.linspace(1.0, 2.0, 200)
    spike = Panel([Line(np.r_[-5.0, np.zeros(199)], "#7b3294", 0.6, "spike")], "s", bottom=0.0)
    flat = Panel([Line(np.full(200, 3.0), "#222222")], "flat")
    svg = time_panels(t, [spike, flat], [1.0, 1.0], (400, 300), "t",
                      phases=[("a", 0.0, 1.2), ("b", 1.2, 3.0)])  # fmt: skip
    root = ET.fromstring(svg)
    shaded = [e for e in root.iter("{http://www.w3.org/2000/svg}rect")
              if e.get("fill") == "#eceff4"]  # fmt: skip
    assert shaded and all(
        float(e.get("x")) + float(e.get("width")) <= 400 - 150 + 0.5 for e in shaded
    )
    first = svg.split('data-panel="0"')[1].split("</g>")[0]
    labels = re.findall(r'text-anchor="end" fill="#1d232b">([^<]+)<', first)
    assert float(labels[0]) == 0.0 and all(float(v) >= 0 for v in labels)
    second = svg.split('data-panel="1"')[1].split("</g>")[0]
    assert len(re.findall(r'text-anchor="end" fill="#1d232b">([^<]+)<', second)) >= 2


def test_control_characters_are_dropped_and_bad_layouts_refused():
    t = np.linspace(0.0, 1.0, 50)
    svg = time_panels(t, [Panel([Line(t, "#222222", label="a\x01b")], "y")], [1.0], (400, 200),
                      "weld \x07<x>")  # fmt: skip
    ET.fromstring(svg)  # well-formed: the control characters are gone
    assert "weld &lt;x&gt;" in svg and ">ab<" in svg
    with pytest.raises(ValueError, match="y_range must rise"):
        Panel([], "y", y_range=(1.0, 1.0))
    with pytest.raises(ValueError, match="positive height ratio"):
        time_panels(t, [Panel([], "y")], [0.0], (400, 200), "t")
