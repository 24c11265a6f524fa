"""The SVG line chart of the morning page's drift plot: a true log axis, ticks that label it."""

import math
import re
import xml.etree.ElementTree as ET

import pytest

from lfwbatch.report.linechart import MARGINS, log_line_chart, log_ticks

SVG = "{http://www.w3.org/2000/svg}"


def _chart(series, labels=("d0", "d1", "d2", "d3"), **kw):
    return ET.fromstring(log_line_chart(series, list(labels), "NRMSE [%]", 800, 300, **kw))


def _points(root):
    return [
        [tuple(map(float, xy.split(","))) for xy in line.get("points").split()]
        for line in root.iter(f"{SVG}polyline")
    ]


def test_equal_ratios_are_equal_distances_and_larger_values_are_higher():
    """A log axis: 1 -> 10 -> 100 are evenly spaced, upward (SVG y grows downward); the
    coordinates are written to 0.1 px, so a difference of differences is within 0.2 px."""
    (line,) = _points(_chart([("a", [0, 1, 2], [1.0, 10.0, 100.0])]))
    (x0, y0), (x1, y1), (x2, y2) = line
    assert y0 > y1 > y2
    assert y0 - y1 == pytest.approx(y1 - y2, abs=0.2 + 1e-9)
    assert x1 - x0 == pytest.approx(x2 - x1, abs=0.2 + 1e-9)


def test_every_point_lies_inside_the_plotting_area():
    left, right, top, bottom = MARGINS
    root = _chart([("a", [0, 1, 2, 3], [0.3, 0.31, 7.0, 2.0]), ("b", [1, 3], [1.2, 5.5])])
    for line in _points(root):
        for x, y in line:
            assert left <= x <= 800 - right and top <= y <= 300 - bottom


def test_tick_labels_sit_at_the_height_of_their_value():
    """Each y tick's label, read back, is placed where a data point of that value would be."""
    root = _chart([("a", [0, 1, 2, 3], [0.5, 1.0, 20.0, 5.0])])
    (line,) = _points(root)
    y_of = {v: y for (_, y), v in zip(line, [0.5, 1.0, 20.0, 5.0], strict=True)}
    labels = {
        float(t.text): float(t.get("y")) - 4.0
        for t in root.iter(f"{SVG}text")
        if t.get("text-anchor") == "end" and t.get("x") is not None
    }
    for value in (1.0, 5.0, 20.0):
        assert labels[value] == pytest.approx(y_of[value], abs=0.15)


@pytest.mark.parametrize(
    ("low", "high", "expect"),
    [
        (0.8, 60.0, [1.0, 2.0, 5.0, 10.0, 20.0, 50.0]),
        (2.5, 9.5, [3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]),  # one 1-2-5 tick: every digit
        (1.15, 1.85, [1.2, 1.8]),  # no digit inside: the ends, rounded inward
        (1e-4, 1e3, [1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 1000.0]),  # crowded: decades
        (1e-9, 1e9, [1e-9, 1e-7, 1e-5, 1e-3, 0.1, 10.0, 1e3, 1e5, 1e7, 1e9]),
    ],
)
def test_log_ticks(low, high, expect):
    assert log_ticks(low, high) == pytest.approx(expect)


@pytest.mark.parametrize(
    "values", [[1.15, 1.85], [0.115, 0.118], [1e-4, 1e3], [0.3, 0.31], [2.0, 2.0], [0.5, 40.0]]
)
def test_every_tick_label_lies_inside_the_plotting_area(values):
    """Whatever the values' range, the value axis is labelled (at least two ticks) and no
    label falls outside the plotting area (rounded ends once did)."""
    _, _, top, bottom = MARGINS
    root = _chart([("a", list(range(len(values))), values)], labels=["d"] * len(values))
    ys = [
        float(t.get("y")) - 4.0
        for t in root.iter(f"{SVG}text")
        if t.get("text-anchor") == "end" and t.get("x") is not None
    ]
    assert 2 <= len(ys) <= 10
    assert all(top <= y <= 300 - bottom for y in ys)


def test_values_a_log_axis_cannot_show_are_left_out_and_text_is_escaped():
    root = _chart([("<b>", [0, 1, 2, 3], [0.0, -1.0, math.nan, 2.0])], labels=["<x>"] * 4)
    assert len(list(root.iter(f"{SVG}circle"))) == 1 + 1  # the one point, and its legend mark
    text = log_line_chart([("<b>", [3], [2.0])], ["<x>"] * 4, "a & b", 800, 300)
    assert "<b>" not in text and "&lt;b&gt;" in text and "a &amp; b" in text
    assert re.search(r"&lt;x&gt;", text)


def test_one_value_gets_a_decade_around_it():
    (line,) = _points(_chart([("a", [0, 1], [3.0, 3.0])], labels=["d0", "d1"]))
    assert line[0][1] == line[1][1]
    _, _, top, bottom = MARGINS
    assert line[0][1] == pytest.approx(top + (300 - top - bottom) / 2, abs=0.5)
