"""The validation report's HTML: content, self-containment, escaping, atomic writing."""

from __future__ import annotations

import base64
import hashlib
import re
from html.parser import HTMLParser

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from validation_data import SMALL_SIGNALS, synthetic_validation

from lfwbatch.errors import LfwError
from lfwbatch.report import SignalExample, write_validation_report, zoom_window
from lfwbatch.report.figures import mpl_text
from lfwbatch.report.units import signal_label


class Page(HTMLParser):
    """The parts of a report the tests look at."""

    def __init__(self, html: str):
        super().__init__()
        self.rows: dict[str, int] = {}
        self.imgs: list[dict] = []
        self.urls: list[str] = []
        self.csp = ""
        self.inline: dict[str, str] = {}
        self._table: list[str | None] = []
        self._in_tbody = False
        self._capture: str | None = None
        self.feed(html)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href", "action", "data", "poster"):
            if key in a:
                self.urls.append(a[key])
        if tag == "table":
            self._table.append(a.get("id"))
        elif tag == "tbody":
            self._in_tbody = True
        elif tag == "tr" and self._in_tbody and self._table[-1]:
            self.rows[self._table[-1]] = self.rows.get(self._table[-1], 0) + 1
        elif tag == "img":
            self.imgs.append(a)
        elif tag == "meta" and a.get("http-equiv") == "Content-Security-Policy":
            self.csp = a["content"]
        elif tag in ("style", "script"):
            self._capture = tag
            self.inline[tag] = ""

    def handle_endtag(self, tag):
        if tag == "table":
            self._table.pop()
        elif tag == "tbody":
            self._in_tbody = False
        elif tag in ("style", "script"):
            self._capture = None

    def handle_data(self, data):
        if self._capture:
            self.inline[self._capture] += data


@pytest.fixture(scope="module")
def report(validation_report):
    return validation_report, Page(validation_report.read_text(encoding="utf-8"))


def test_summary_has_one_row_per_signal_and_every_plot(report):
    path, page = report
    assert page.rows["summary-table"] == len(SMALL_SIGNALS)
    assert page.rows["weld-table"] == 6
    # Per signal: NRMSE bars and AR/PD; plus recording vs model for each worst weld.
    assert len(page.imgs) == 3 * len(SMALL_SIGNALS)
    assert all(i["src"].startswith("data:image/png;base64,") and "alt" in i for i in page.imgs)
    png = base64.b64decode(page.imgs[0]["src"].split(",", 1)[1])
    assert png.startswith(b"\x89PNG\r\n\x1a\n")


def test_thesis_figures_are_beside_ours_and_labelled(report):
    html = report[0].read_text(encoding="utf-8")
    assert "thesis (real LF60)" in html
    summary = html[html.index('id="summary-table"') : html.index("</table>")]
    assert "7.0 %" in summary and "21.0 %" in summary  # position_m, actuator_p1_pa thesis means
    supply = summary[summary.index("supply_pressure_pa") :]
    assert supply.count('<td class="num thesis" data-sort="">–</td>') == 3  # no thesis figure


def test_report_is_self_contained(report):
    _, page = report
    assert all(u.startswith(("data:", "#")) for u in page.urls), page.urls
    assert "default-src 'none'" in page.csp and "img-src data:" in page.csp
    for tag, directive in (("style", "style-src"), ("script", "script-src")):
        digest = base64.b64encode(hashlib.sha256(page.inline[tag].encode()).digest()).decode()
        assert f"{directive} 'sha256-{digest}'" in page.csp


def test_recording_strings_are_escaped(tmp_path):
    hostile = ['<script>alert("id")</script>', '"><img src=x onerror=alert(1)>', "cost $5 or $6"]
    table, examples = synthetic_validation(signals=["position_m"], weld_ids=hostile)
    table = table.with_columns(component=table["component"] + "<b>c</b>")
    path = write_validation_report(
        table,
        examples,
        tmp_path / "x.html",
        title="<i>t</i>",
        machine_note="<script>note()</script>",
    )
    html = path.read_text(encoding="utf-8")
    for raw in (*hostile[:2], "<b>c</b>", "<i>t</i>", "<script>note()</script>"):
        assert raw not in html
    assert "&lt;script&gt;alert(&#34;id&#34;)&lt;/script&gt;" in html
    assert html.count("<script>") == 1  # only the report's own
    assert len(Page(html).imgs) == 3
    assert mpl_text("cost $5 or $6") == r"cost \$5 or \$6"


def test_written_atomically_over_an_old_report(tmp_path, small_validation):
    table, examples = small_validation
    target = tmp_path / "report.html"
    target.write_text("old")
    write_validation_report(table[: len(table) // 2], examples[:0], target)
    assert target.read_text(encoding="utf-8").rstrip().endswith("</html>")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]


def test_bad_input_is_refused_with_a_message(tmp_path, small_validation):
    table, examples = small_validation
    with pytest.raises(LfwError, match=r"lacks column\(s\) \['nrmse'\]"):
        write_validation_report(table.drop("nrmse"), examples, tmp_path / "a.html")
    e = examples[0]
    stray = SignalExample("force_n", e.weld_id, e.time_s, e.actual, e.model, 1.0, 2.0)
    with pytest.raises(LfwError, match=r"signal\(s\) \['force_n'\] that the validation table"):
        write_validation_report(table, [stray], tmp_path / "b.html")
    short = SignalExample(e.signal, e.weld_id, e.time_s, e.actual[:-1], e.model, 1.0, 2.0)
    with pytest.raises(LfwError, match="1-D arrays of one length"):
        write_validation_report(table, [short], tmp_path / "c.html")
    assert not list(tmp_path.iterdir())


def test_zoom_window_is_centred_in_the_longest_run():
    t = np.arange(0.0, 10.0, 0.01)
    mask = ((t >= 1.0) & (t < 1.5)) | ((t >= 3.0) & (t < 7.0))
    start, end = zoom_window(t, mask, 1.0)
    assert (start, end) == pytest.approx((4.495, 5.495), abs=1e-9)
    assert zoom_window(t, (t >= 1.0) & (t < 1.5), 1.0) == pytest.approx((1.0, 1.49), abs=1e-9)
    with pytest.raises(LfwError, match="non-empty boolean mask"):
        zoom_window(t, np.zeros(t.size, bool))


def test_percent_cells_sort_by_their_number(report):
    html = report[0].read_text(encoding="utf-8")
    keys = re.findall(r'data-sort="([^"]*)">([^<]*) %</td>', html)
    assert keys and all(f"{100 * float(k):.1f}" == v for k, v in keys)


def test_the_report_opens_with_its_verdict_per_signal(report, small_validation):
    """The verdict comes before the tables and says, per signal, what the archive's own
    figures say against the thesis's (recomputed here from the table's rows)."""
    import polars as pl

    from lfwbatch.metrics import THESIS_TABLE6

    html = report[0].read_text(encoding="utf-8")
    assert html.index('id="verdict"') < html.index('id="summary"')
    assert 'id="synthetic-note"' not in html  # this archive is not marked synthetic
    table, _ = small_validation
    osc = table.filter(pl.col("phase") == "oscillation")
    verdicts = html[html.index('id="signal-verdicts"') : html.index("</ul>")]
    judged = 0
    for signal in SMALL_SIGNALS:
        rows = osc.filter(pl.col("signal") == signal)
        thesis = THESIS_TABLE6.get(signal)
        item = verdicts[verdicts.index(signal_label(signal)) :].split("</li>")[0]
        if thesis is None:
            assert "no thesis figure" in item
            continue
        ar_out = float(((rows["amplitude_ratio"] - 1).abs() > 0.10).mean())
        pd_out = float((rows["phase_difference_deg"].abs() > 36.0).mean())
        fit = (
            rows["nrmse"].mean() <= thesis.nrmse_mean
            and ar_out <= thesis.ar_out_of_limits
            and pd_out <= thesis.pd_out_of_limits
        )
        assert item.split("</strong>:")[1].strip().startswith("within" if fit else "not within")
        judged += fit
    sentence = html[html.index('id="limits-verdict">') :].split("</p>")[0]
    assert f"fit to learn residual limits on {judged} of the 2 signals" in sentence
    # where the model is not fit, the page says what a new machine most often needs
    assert ("lfwbatch calibrate" in sentence) == (judged < 2)


def test_a_synthetic_archive_says_its_figures_are_not_the_thesis_s(tmp_path, small_validation):
    table, examples = small_validation
    path = write_validation_report(table, examples, tmp_path / "v.html", synthetic_welds=6)
    html = path.read_text(encoding="utf-8")
    note = html[html.index('id="synthetic-note"') :].split("</p>")[0]
    assert "6 of the 6 welds come from <code>lfwbatch synth</code>" in note
    assert "synthetic plant built from the model's own subsystems" in note
    assert "not comparable with the thesis's figures for the real LF60" in note
    assert html.index('id="synthetic-note"') < html.index('id="summary"')


def test_nrmse_bars_on_a_log_scale_and_legends_off_the_data(monkeypatch, small_validation):
    """A 0.2 % bar and the thesis's 7 % line both inside the axis; the legend right of the
    plot area; weld ids whole on the axis."""
    import polars as pl

    from lfwbatch.metrics.thesis import THESIS_TABLE6
    from lfwbatch.report import validation as rv

    figures = []
    monkeypatch.setattr(rv.fg, "embed", lambda fig, alt, caption="": figures.append(fig))
    long_id = "LF60-1-20240112-12345678-long-weld-id"
    rows = pl.DataFrame(
        {"weld_id": ["W1", long_id], "nrmse": [0.002, 0.004], "nrmse_std": [0.01, 0.02],
         "amplitude_ratio": [1.0, 1.02], "phase_difference_deg": [3.0, -5.0]}
    )  # fmt: skip
    stats = {"nrmse_mean": 0.003}
    rv._nrmse_plot("position_m", rows, stats, THESIS_TABLE6["position_m"])
    rv._ar_pd_plot("position_m", rows)
    nrmse_fig, ar_pd_fig = figures
    ax = nrmse_fig.axes[0]
    assert ax.get_yscale() == "log"
    low, high = ax.get_ylim()
    assert low <= 0.2 / 2 and high > 7.0  # [%]: the 0.2 % bar is a visible bar, 7 % in view
    assert [t.get_text() for t in ax.get_xticklabels()] == ["W1", long_id]
    for fig in figures:
        FigureCanvasAgg(fig).draw()
        legends = [a.get_legend() for a in fig.axes if a.get_legend()] + fig.legends
        assert legends
        plot_right = max(a.get_window_extent().x1 for a in fig.axes)
        for legend in legends:
            assert legend.get_window_extent().x0 >= plot_right - 1  # [px]


def test_the_verdict_points_to_calibrate_where_the_model_is_not_fit():
    """A new machine's first validation is mostly the sheet's assumed values: the page says
    what to run (a field review's new user did not find it; calibrated, the same welds went
    from 11.7 % to 0.3 % on the valve spools)."""
    from lfwbatch.report.validation import limits_sentence

    fit = {"verdict": {"fit_for_limits": True}, "label": "In-plane force"}
    unfit = {"verdict": {"fit_for_limits": False}, "label": "In-plane valve displacement"}
    assert "lfwbatch calibrate" in limits_sentence([fit, unfit])
    assert "calibrate" not in limits_sentence([fit])
