"""The fault report of ``lfwbatch diagnose``: content, escaping, failed welds, decimation,
and the page in real headless Chromium.

Diagnoses are real: limits learnt (tests/limits/synthetic.py, no simulator) from 8
fault-free synthetic welds of 15 signals, then a faulty and a healthy weld diagnosed
against them. Recording = model + residual, with a plausible model waveform per signal.
"""

from __future__ import annotations

import base64
import dataclasses
import re
import subprocess
import sys
from urllib.parse import quote

import numpy as np
import pytest
from test_report_validation import Page
from validation_data import SIGNALS

from lfwbatch.errors import LfwError
from lfwbatch.limits import LimitSettings, build_limits, diagnose_residuals, open_limits, summarise
from lfwbatch.limits.detect import required_samples
from lfwbatch.limits.isolate import load_signatures
from lfwbatch.report.browser import inspect_page
from lfwbatch.report.diagnosis import (
    HEALTHY_SIZE,
    QUIET_SIZE,
    SPIKE_PANEL_PX,
    TRIPPED_SIZE,
    WeldView,
    _signal_plot,
    write_diagnosis_report,
)
from lfwbatch.report.pages import page_names, pages_folder
from lfwbatch.report.timeplot import minmax_decimate
from lfwbatch.report.units import display_scale
from tests.limits import synthetic as sy
from tests.report.test_timeplot import decode as decode_path

SHEET, MODEL = "5" * 64, "m" * 64
#: Signals the limits tests' generator lacks → the one whose residual recipe they borrow
#: (from an independent draw of the same weld), so every weld has all 15 signals.
BORROWED = {
    "resonator_load_n": "force_n",
    "resonator_p1_pa": "actuator_p1_pa",
    "resonator_p2_pa": "actuator_p2_pa",
    "resonator_x2_m": "resonator_x1_m",
    "valve_a_spool_m": "stroke_m",
    "valve_b_spool_m": "stroke_m",
}
N_SIGNALS = len(sy.SCALES) + len(BORROWED)
HEALTHY_SIGNALS = ("position_m", "force_n", "actuator_p1_pa", "servo_drive", "supply_pressure_pa")
SUPPLY_PA = 200e5


def weld_15(rng: np.random.Generator, index: int):
    """(time_s, phases, residuals) of one fault-free synthetic weld with 15 signals."""
    t, phases, r = sy.weld(rng, index)
    burn_off = phases["burn_off"][1] - phases["burn_off"][0]
    _, _, other = sy.weld(rng, index, burn_off_s=burn_off)
    r.update({name: other[source] for name, source in BORROWED.items()})
    return t, phases, r


def view(weld_id, t, phases, residuals, diagnosis, component="blisk-a") -> WeldView:
    """The report's view of a weld: a model waveform per signal, recording = model + residual."""
    ramp = np.clip((t - phases["ramp_up"][0]) / 0.3, 0, 1) * (t < phases["ramp_down"][1])
    model, recording = {}, {}
    for signal, r in residuals.items():
        if signal == "supply_pressure_pa":
            model[signal] = np.asarray(SUPPLY_PA)  # the sheet's constant
            recording[signal] = SUPPLY_PA + r
            continue
        mean, amp = SIGNALS[signal]
        model[signal] = mean + amp * ramp * np.sin(2 * np.pi * 50.0 * t)
        recording[signal] = model[signal] + r
    return WeldView(
        weld_id=weld_id,
        component=component,
        source=f"/archive/{weld_id}.parquet",
        time_s=t,
        recording=recording,
        model=model,
        diagnosis=diagnosis,
        phases=dict(phases),
    )


@pytest.fixture(scope="module")
def limits(tmp_path_factory):
    settings = LimitSettings()
    rng = np.random.default_rng(7)
    welds = [sy.weld_residuals(*weld_15(rng, i), i) for i in range(8)]
    path = tmp_path_factory.mktemp("limits") / "db"
    build_limits(
        path,
        [summarise(w, settings) for w in welds],
        component="blisk-a",
        sheet_sha256=SHEET,
        model_sha256=MODEL,
    )
    return open_limits(path).component_limits("blisk-a", sheet_sha256=SHEET, model_sha256=MODEL)


@pytest.fixture(scope="module")
def views(limits):
    """[fc2 fault on 15 signals, healthy on HEALTHY_SIGNALS only, failed]."""
    rng = np.random.default_rng(8)
    t, phases, r = weld_15(rng, 100)
    sy.fc2(t, phases, r)
    fault = view("W-fc2", t, phases, r, diagnose_residuals(r, t, phases, limits))
    t, phases, r = weld_15(rng, 101)
    r = {s: r[s] for s in HEALTHY_SIGNALS}  # the others are reported as unmonitored
    healthy = view("W-ok", t, phases, r, diagnose_residuals(r, t, phases, limits))
    failed = WeldView(
        weld_id="W-bad",
        component="blisk-a",
        source="/archive/W-bad.csv",
        time_s=np.array([]),
        recording={},
        model={},
        diagnosis=None,
        phases={},
        error="W-bad.csv: column 'force_n' is missing; map it with --channels",
    )
    assert fault.diagnosis.fault_case == "fc2" and healthy.diagnosis.status == "healthy"
    return [fault, healthy, failed]


@pytest.fixture(scope="module")
def report(tmp_path_factory, views):
    return write_diagnosis_report(views, tmp_path_factory.mktemp("diagnosis") / "faults.html")


def weld_pages(summary, views):
    """The per-weld pages of the report at ``summary``, in the order of ``views``."""
    folder = summary.with_suffix("")
    return [folder / f"{v.weld_id}.html" for v in views]


def test_a_summary_page_links_one_page_per_weld(report, views):
    html = report.read_text(encoding="utf-8")
    page = Page(html)
    assert page.rows == {"contents-table": 3} and page.imgs == []  # no plots on the summary
    assert sorted(p.name for p in report.parent.iterdir()) == ["faults", "faults.html"]
    fault, healthy, failed = views
    contents = html[html.index('id="contents-table"') : html.index("</table>")]
    rows = contents.split("<tr")[2:]  # after the heading row
    expected = [
        ("W-fc2", "fault", "Fault found"),
        ("W-ok", "healthy", "Healthy"),
        ("W-bad", "failed", "Not diagnosed"),
    ]
    for row, (weld_id, status, headline), path in zip(
        rows, expected, weld_pages(report, views), strict=True
    ):
        assert f'<a href="faults/{weld_id}.html">{weld_id}</a>' in row and path.exists()
        assert f'<span class="badge {status}">{headline}</span>' in row
    assert _escaped(fault.diagnosis.diagnosis) in html
    assert "W-bad.csv: column &#39;force_n&#39; is missing; map it with --channels" in html


def test_each_weld_page_has_its_verdict_trip_table_and_plots(report, views):
    fault, healthy, failed = views
    counts = (N_SIGNALS, len(HEALTHY_SIGNALS), 0)
    for path, view, n in zip(weld_pages(report, views), views, counts, strict=True):
        html = path.read_text(encoding="utf-8")
        page = Page(html)
        assert page.rows == ({"trips": n} if n else {})
        assert len(page.imgs) == n
        assert all(i["src"].startswith("data:image/svg+xml;base64,") for i in page.imgs)
        assert html.count(f'class="verdict {view.status}"') == 1
        assert '<a href="../faults.html" id="back">' in html
        assert all(u.startswith(("data:", "#", "../faults.html")) for u in page.urls)
    html = weld_pages(report, views)[0].read_text(encoding="utf-8")
    for text in (fault.diagnosis.diagnosis, fault.diagnosis.action):
        assert _escaped(text) in html
    assert _escaped(healthy.diagnosis.action) in weld_pages(report, views)[1].read_text()
    assert (
        "W-bad.csv: column &#39;force_n&#39; is missing" in weld_pages(report, views)[2].read_text()
    )


def test_tripped_signals_come_first_leading_ones_marked(report, views):
    first = weld_pages(report, views)[0].read_text(encoding="utf-8")
    d = views[0].diagnosis
    table = first[first.index('id="trips"') : first.index("</table>")]
    channels = re.findall(r"<td><code>([a-z0-9_]+)</code></td>", table)
    assert channels[: len(d.tripped)] == list(d.tripped)
    assert set(channels) == set(d.signals) and len(channels) == N_SIGNALS
    force = table[table.index("force_n") :].split("</tr>")[0]
    assert f"{d.first_trip_s['force_n']:.3f}" in force and "forging" in force
    # leads or follows, by the fc2 signature's own leading signals (signatures.toml)
    leading = set(load_signatures().get("fc2").leading)
    for signal in d.tripped:
        row = table[table.index(f"<code>{signal}</code>") :].split("</tr>")[0]
        role = "leads" if signal in leading else "follows"
        assert f'<span class="over">yes</span>, {role} (' in row, signal
    assert '<span class="over">yes</span>, leads (level)' in force
    # the per-signal sections follow the table's order; tripped ones drawn taller
    sections = re.findall(r'<section class="signal( tripped)?" id="(sig-\d+)">', first)
    assert [a for _, a in sections] == re.findall(r'href="#(sig-\d+)"', table)
    n = len(d.tripped)
    assert [bool(s) for s, _ in sections] == [True] * n + [False] * (N_SIGNALS - n)
    imgs = Page(first).imgs
    heights = [int(i["height"]) for i in imgs]
    assert min(heights[:n]) > max(heights[n:])
    assert {int(i["width"]) for i in imgs} == {1152}  # [px] 12 in at 96 dpi: the page's width


def test_unmonitored_signals_are_named_and_the_pages_stay_small(report, views):
    healthy = weld_pages(report, views)[1].read_text(encoding="utf-8")
    note = healthy[healthy.index("Not monitored") :].split("</p>")[0]
    unmonitored = sorted(set(views[0].diagnosis.signals) - set(HEALTHY_SIGNALS))
    assert re.findall(r"<code>([a-z0-9_]+)</code>", note) == unmonitored
    sizes = (N_SIGNALS, len(HEALTHY_SIGNALS), 0)
    for path, n in zip(weld_pages(report, views), sizes, strict=True):
        assert path.stat().st_size < 100_000 * max(n, 1)  # bytes: thinned, whole-pixel paths
    assert report.stat().st_size < 50_000


def _bumped(limits, index: int, signal: str):
    """(time_s, phases, residuals on HEALTHY_SIGNALS, rate [Hz]) of a fault-free weld whose
    ``signal`` residual gets a smooth 22 ms bump of 0.9 times its limit in conditioning
    (slow, so the spike detector stays quiet), which lifts its noise over the limit."""
    t, phases, r = weld_15(np.random.default_rng(9), index)
    r = {s: r[s] for s in HEALTHY_SIGNALS}
    quiet = diagnose_residuals(r, t, phases, limits).signals[signal]
    fs = (t.size - 1) / (t[-1] - t[0])
    k = int(np.searchsorted(t, phases["conditioning"][0] + 0.2))
    width = int(0.022 * fs)
    bump = 0.9 * quiet.limit[k : k + width] * np.sin(np.pi * (np.arange(width) + 0.5) / width)
    r[signal] = r[signal].copy()
    r[signal][k : k + width] += bump
    return t, phases, r, fs


def test_a_healthy_weld_that_crossed_a_limit_says_why(tmp_path, limits):
    """A crossing shorter than the 3 ms persistence is no fault: the verdict says how long
    it lasted, counted here from the samples above the limit. The residual gets a smooth
    bump (slow, so the spike detector stays quiet) that lifts its noise over the limit."""
    t, phases, r, fs = _bumped(limits, 102, "force_n")
    d = diagnose_residuals(r, t, phases, limits)
    above = np.abs(r["force_n"]) > d.signals["force_n"].limit
    edges = np.flatnonzero(np.diff(np.r_[0, above.astype(int), 0]))
    longest = int(np.max(edges[1::2] - edges[::2]))  # samples in the longest crossing
    assert 0 < longest < required_samples(LimitSettings().persistence_s, fs)
    assert d.status == "healthy" and d.signals["force_n"].peak_ratio > 1
    assert "crossed a limit for less than the persistence time (force_n" in d.diagnosis
    path = write_diagnosis_report([view("W-cross", t, phases, r, d)], tmp_path / "c.html")
    page = (tmp_path / "c" / "W-cross.html").read_text(encoding="utf-8")
    why = page[page.index('id="crossings"') :].split("</p>")[0]
    assert "Healthy although a limit was crossed" in why
    ms = 1e3 * longest / fs
    assert re.search(
        rf"In-plane force crossed its limit \(peak 1\.\d\d × the limit\) for {ms:.1f} ms, "
        r"shorter than the 3 ms persistence, so it is no fault\.",
        why,
    ), why
    assert "In-plane force crossed its limit" in path.read_text(encoding="utf-8")


def test_hostile_strings_are_escaped(tmp_path, views):
    hostile = '<script>alert("id")</script> $5 $6'
    d = views[0].diagnosis
    one = {s: d.signals[s] for s in ("force_n", "position_m")}
    small = dataclasses.replace(
        views[0],
        weld_id=hostile,
        component="<b>c</b>",
        source='"><img src=x onerror=alert(1)>',
        diagnosis=dataclasses.replace(d, signals=one),
    )
    failed = dataclasses.replace(views[2], weld_id="<i>w</i>", error="<script>bad()</script>")
    summary = write_diagnosis_report([small, failed], tmp_path / "x.html", title="<u>t</u>")
    pages = sorted((tmp_path / "x").iterdir())
    assert len(pages) == 2 and all(re.fullmatch(r"[A-Za-z0-9%._~-]+\.html", p.name) for p in pages)
    html = summary.read_text(encoding="utf-8") + "".join(p.read_text() for p in pages)
    for raw in ("<script>alert", "<b>c</b>", "<img src=x", "<i>w</i>", "<script>bad", "<u>t</u>"):
        assert raw not in html
    assert "&lt;script&gt;alert(&#34;id&#34;)&lt;/script&gt; $5 $6" in html
    assert "&lt;script&gt;bad()&lt;/script&gt;" in html
    assert html.count("<script>") == 3  # only the pages' own
    page = Page(summary.read_text(encoding="utf-8"))
    hrefs = [u for u in page.urls if not u.startswith(("data:", "#"))]
    assert sorted(hrefs) == sorted(f"x/{quote(p.name)}" for p in pages)  # links to the pages
    assert len(Page(pages[1].read_text()).imgs + Page(pages[0].read_text()).imgs) == 2
    ids = re.findall(r'\sid="([^"]*)"', html)
    assert ids and all(re.fullmatch(r"[a-z0-9-]+", i) for i in ids)  # never from weld ids


def test_bad_views_are_refused_and_nothing_written(tmp_path, views):
    fault = views[0]
    short = dataclasses.replace(fault, time_s=fault.time_s[:-1])
    with pytest.raises(LfwError, match=r"weld 'W-fc2'.*time_s .* must be 1-D arrays of one length"):
        write_diagnosis_report([short], tmp_path / "a.html")
    rec = {**fault.recording, "force_n": fault.recording["force_n"][:-3]}
    with pytest.raises(LfwError, match=r"recording of force_n has shape \(\d+,\), expected"):
        write_diagnosis_report(
            [views[2], dataclasses.replace(fault, recording=rec)], tmp_path / "b.html"
        )
    with pytest.raises(LfwError, match="needs the error that stopped it"):
        write_diagnosis_report([dataclasses.replace(views[2], error=None)], tmp_path / "c.html")
    with pytest.raises(LfwError, match="at least one weld"):
        write_diagnosis_report([], tmp_path / "d.html")
    assert not list(tmp_path.iterdir())


def test_a_rerun_overwrites_its_pages_and_removes_stale_ones(tmp_path, views):
    target = tmp_path / "r.html"
    target.write_text("old")
    write_diagnosis_report([views[2], views[1]], target)
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["W-bad.html", "W-ok.html"]
    write_diagnosis_report([views[2]], target)
    assert target.read_text(encoding="utf-8").rstrip().endswith("</html>")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r", "r.html"]
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["W-bad.html"]


def _svg(plot) -> str:
    """The SVG text of a plot's data URI."""
    return base64.b64decode(plot.src.split(",", 1)[1]).decode("utf-8")


def test_every_layout_draws_its_panels(limits, views):
    """A quiet signal (never above a limit) gets two panels, no trip panels (their lines
    would stay at 0); one that crossed a limit, even without a fault, four; a spike fault
    a fifth. Every plot is the page's width, and a tripped one is taller."""
    rng = np.random.default_rng(9)
    t, phases, r = weld_15(rng, 102)
    sy.fc4(t, phases, r)
    spiky = view("W-fc4", t, phases, r, diagnose_residuals(r, t, phases, limits))
    seen = set()
    for v in (views[0], views[1], spiky):
        for det in v.diagnosis.signals.values():
            plot = _signal_plot(v, det)
            svg = _svg(plot)
            steps = bool(det.trip.any() or det.spike_trip.any())
            panels = 2 + 2 * steps + det.spike_detected
            assert svg.count('<g class="panel"') == panels, det.signal
            assert ("never above it" in plot.alt) == (not steps)
            assert ("spike detector</text>" in svg) == det.spike_detected
            tall = TRIPPED_SIZE if det.tripped else HEALTHY_SIZE if steps else QUIET_SIZE
            assert (plot.width_px, plot.height_px) == (
                tall[0],
                tall[1] + SPIKE_PANEL_PX * det.spike_detected,
            )
            assert f'height="{plot.height_px}"' in svg
            assert ("FAULT" in svg.split("</text>")[0]) == det.tripped  # the title
            seen.add((det.tripped, steps, det.spike_detected))
    assert {(True, True, False), (False, True, False), (False, False, False)} <= seen
    assert any(spike for *_, spike in seen)


def test_a_plot_puts_each_value_at_its_tick(views):
    """The residual panel's ±limit band and its y ticks share one scale: the band's outline
    reaches +max(limit) at its top and -max(limit) at its bottom, each within a pixel of
    where the tick lines put those values."""
    fault = views[0]
    det = fault.diagnosis.signals["force_n"]
    svg = _svg(_signal_plot(fault, det))
    panel = svg.split('<g class="panel" data-panel="1">')[1].split("</g>")[0]
    pattern = r'<text x="\d+" y="([\d.]+)" text-anchor="end"[^>]*>([-\d.e+]+)<'
    ticks = sorted((float(v), float(y) - 3.5) for y, v in re.findall(pattern, panel))  # lines
    assert len(ticks) >= 3
    (v0, y0), (v1, y1) = ticks[0], ticks[-1]
    per_unit = (y0 - y1) / (v1 - v0)  # px per display unit, y growing downwards
    assert per_unit > 0
    d = re.search(r'<path d="(M[^"]+)" fill="#2a9d3a"', panel).group(1)
    ys = [y for points in decode_path(d) for _, y in points]
    peak = det.limit.max() * display_scale("force_n")[0]
    assert abs(min(ys) - (y0 - (peak - v0) * per_unit)) <= 1.0  # top: + max(limit)
    assert abs(max(ys) - (y0 - (-peak - v0) * per_unit)) <= 1.0  # bottom: - max(limit)


def test_plots_escape_their_text_and_leave_gaps_for_lost_samples(views):
    fault = views[0]
    det = fault.diagnosis.signals["force_n"]
    residual = det.residual.copy()
    residual[1000:1200] = np.nan
    hostile = dataclasses.replace(fault, weld_id='<b>"x"</b>&')
    svg = _svg(_signal_plot(hostile, dataclasses.replace(det, residual=residual)))
    assert "<b>" not in svg and "&lt;b&gt;&quot;x&quot;&lt;/b&gt;&amp;" in svg
    panel = svg.split('<g class="panel" data-panel="1">')[1].split("</g>")[0]
    line = re.search(r'<path d="([^"]+)" fill="none" stroke="#222222"', panel).group(1)
    assert line.count("M") == 2  # the residual broken at the lost samples


def test_page_names_are_distinct_and_safe():
    assert page_names(["a", "b/c", "a", "a"]) == ["a.html", "b%2Fc.html", "a~2.html", "a~3.html"]
    assert pages_folder("x/faults.html").as_posix() == "x/faults"
    assert pages_folder("x/faults").as_posix() == "x/faults_welds"


def test_decimation_keeps_every_spike_and_extreme():
    t = np.arange(100_000) / 2048.0
    rng = np.random.default_rng(1)
    y = rng.normal(0.0, 1.0, t.size)
    y[54_321] = 50.0  # a one-sample spike
    y[77_777] = -40.0
    step = np.zeros(t.size)
    step[12_345] = 1.0  # a one-sample trip
    gap = y.copy()
    gap[1000:3000] = np.nan
    tt, (yy, ss, gg) = minmax_decimate(t, [y, step, gap], max_points=2000)
    assert tt.size == yy.size <= 2000 and np.all(np.diff(tt) >= 0)
    assert yy.max() == 50.0 and yy.min() == -40.0  # exact: samples are kept, not averaged
    assert ss.max() == 1.0 and ss.sum() == 1.0
    assert np.isnan(gg).any() and np.nanmax(gg) == 50.0
    near = tt[np.argmax(yy)]
    assert abs(near - t[54_321]) <= (t.size / 1000) / 2048.0  # within one bucket [s]
    short_t, (short,) = minmax_decimate(t[:500], [y[:500]], max_points=2000)
    np.testing.assert_array_equal(short, y[:500])  # short traces unchanged


@pytest.mark.browser
def test_summary_and_weld_pages_render_in_chromium(chromium, report, views):
    page = inspect_page(report, width=1400, height=1200, chromium=chromium)
    assert page.problems(tables={"contents-table": 3}, images=0, min_foreground=0.05) == []
    assert page.title == "lfwbatch fault diagnosis"
    fault, healthy, failed = weld_pages(report, views)
    page = inspect_page(fault, width=1400, height=3000, chromium=chromium)
    assert page.problems(tables={"trips": N_SIGNALS}, images=N_SIGNALS) == []
    assert page.body_attributes["data-plots-decoded"] == str(N_SIGNALS)  # the page's own count
    assert page.title == "Weld W-fc2"
    page = inspect_page(healthy, width=1400, height=3000, chromium=chromium)
    assert page.problems(tables={"trips": len(HEALTHY_SIGNALS)}, images=len(HEALTHY_SIGNALS)) == []
    page = inspect_page(failed, width=1400, height=800, chromium=chromium)
    assert page.problems(images=0, min_foreground=0.05) == []


def _escaped(text: str) -> str:
    from markupsafe import escape

    return str(escape(text))


def test_the_report_names_signals_as_the_diagnosis_text_does(tmp_path, limits):
    """One name per signal across the text, the trip table and the plot titles (a field
    review found "actuator C1 pressure", "Actuator c1 pressure" and "In-plane C1 pressure"
    for one signal): the diagnosis's words, with a capital first letter only."""
    t, phases, r, _ = _bumped(limits, 103, "actuator_p1_pa")
    d = diagnose_residuals(r, t, phases, limits)
    write_diagnosis_report([view("W-names", t, phases, r, d)], tmp_path / "n.html")
    page = (tmp_path / "n" / "W-names.html").read_text(encoding="utf-8")
    assert d.status == "fault" and "actuator C1 pressure out of limits" in d.diagnosis
    assert page.count("Actuator C1 pressure") >= 2  # the trip table and the plot's text
    assert "Actuator c1" not in page and "In-plane C1 pressure" not in page


def test_the_fault_report_does_not_import_matplotlib():
    """Its plots are SVG it writes itself: a nightly worker that finds a fault does not pay
    matplotlib's import (0.4 s) or its drawing (2.6-2.9 s for 15 signals)."""
    probe = "import sys, lfwbatch.report.diagnosis; print('matplotlib' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"
