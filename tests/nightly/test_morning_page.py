"""The morning page: links that open for any weld id, a drift plot of the run's own window."""

from __future__ import annotations

import html
import json
import re
from dataclasses import asdict
from datetime import UTC, date, datetime, timedelta
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import polars as pl

from lfwbatch.io.store import partition_dir, safe_name
from lfwbatch.nightly.run import LAST_RUN_FILE, RunSummary, write_morning_page
from lfwbatch.nightly.weld import DIAGNOSIS_SCHEMA
from lfwbatch.report.diagnosis import WeldView, write_diagnosis_report

#: Weld ids a browser would misread in an unencoded link: space, '#', '?', '%', non-ASCII.
ODD_IDS = ("LF60-1 #7 Schweißung", "LF60-1 ?50% Naht")
RUN = datetime(2024, 5, 6, 22, 0, tzinfo=UTC)  # after the day's welds (08:00+02:00)


def _page(state: Path, **kwargs) -> Path:
    """:func:`write_morning_page` after a run at :data:`RUN`."""
    run = RunSummary(started_at=RUN.isoformat(), finished_at=RUN.isoformat(), archive="archive")
    (state / LAST_RUN_FILE).write_text(json.dumps(asdict(run)))
    return write_morning_page(state, **{"now": RUN, **kwargs})


def _path(state: Path, table: str, weld_id: str, day: str, suffix: str = ".parquet") -> Path:
    """Where the nightly puts a weld's file of ``table`` (``results/TABLE/.../WELD-SHA``)."""
    folder = partition_dir(state / "results" / table, component="blisk-a", date=day)
    folder.mkdir(parents=True, exist_ok=True)
    return folder / f"{safe_name(weld_id)}-0123456789ab{suffix}"


def _fault(state: Path, weld_id: str) -> None:
    """A fault's diagnosis row and its one-weld fault report, where the nightly puts them."""
    row = {k: None for k in DIAGNOSIS_SCHEMA}
    row.update(weld_id=weld_id, component="blisk-a", started_at="2024-05-05T08:00:00+02:00",
               status="fault", fault_detected=True)  # fmt: skip
    report = _path(state, "reports", weld_id, "2024-05-05", ".html").resolve()
    row["report"] = str(report)
    pl.DataFrame([row], DIAGNOSIS_SCHEMA).write_parquet(
        _path(state, "diagnosis", weld_id, "2024-05-05")
    )
    view = WeldView(weld_id, "blisk-a", "archive/x.parquet", np.zeros(1), {}, {}, None, {}, "e")
    write_diagnosis_report([view], report)


def _linked(page: Path) -> list[Path]:
    """The files the page's links name (data URIs aside), as a browser decodes them."""
    hrefs = re.findall(r'href="([^"]*)"', page.read_text())
    return [page.parent / unquote(h) for h in hrefs if not h.startswith("data:")]


def test_every_link_of_the_morning_page_opens_the_weld_page_for_any_weld_id(tmp_path):
    for weld_id in ODD_IDS:
        _fault(tmp_path, weld_id)
    linked = _linked(_page(tmp_path))
    assert len(linked) == len(ODD_IDS)
    titles = set()
    for path in linked:
        assert path.is_file(), path
        titles.add(html.unescape(re.search(r"<title>(.*?)</title>", path.read_text()).group(1)))
    assert titles == {f"Weld {w}" for w in ODD_IDS}  # each weld's own page, not the summary


def _validation(state: Path, weld_id: str, day: str, nrmse: float, machine: str = "LF60-1"):
    rows = pl.DataFrame({
        "weld_id": weld_id, "machine_id": machine, "signal": ["position_m", "force_n"],
        "phase": "oscillation", "nrmse": nrmse, "started_at": f"{day}T08:00:00+02:00",
    })  # fmt: skip
    rows.write_parquet(_path(state, "validation", weld_id, day))


def _history(state: Path, last: date, days: int = 30) -> None:
    for k in range(days):
        day = (last - timedelta(days=k)).isoformat()
        _validation(state, f"W{k}", day, 0.02 + 0.001 * k)


def _drift(page: Path) -> tuple[str, str]:
    """(image, text) of the page's drift section."""
    section = page.read_text().split('id="drift"')[1].split("</section>")[0]
    image = re.search(r'<img src="([^"]*)"', section)
    return (image.group(1) if image else ""), html.unescape(re.sub(r"<[^>]+>|\s+", " ", section))


def test_a_weld_dated_in_the_future_is_left_out_of_the_drift_plot_and_named(tmp_path):
    _history(tmp_path / "a", RUN.date())
    _history(tmp_path / "b", RUN.date())
    _validation(tmp_path / "b", "W-clock", "2031-01-05", 0.9, machine="LF60-9")
    _validation(tmp_path / "b", "W-clock2", "2030-07-01", 0.9, machine="LF60-9")
    plain, text = _drift(_page(tmp_path / "a"))
    image, future = _drift(_page(tmp_path / "b"))
    assert plain and image == plain  # the real history, as if the two welds were not there
    assert "Welds dated 2024-03-25 to 2024-05-06: the 42 days" in text and "future" not in text
    assert (
        "2 welds on LF60-9 dated in the future (latest 2031-01-05) left out of the plot: "
        "check the recorder's clock." in future
    )


def test_the_drift_window_ends_at_the_newest_weld_of_an_archive_replayed_late(tmp_path):
    _history(tmp_path, RUN.date())
    _validation(tmp_path, "W-clock", "2031-01-05", 0.9)
    _, text = _drift(_page(tmp_path, now=datetime(2024, 9, 1, tzinfo=UTC)))
    assert "Welds dated 2024-03-25 to 2024-05-06: the 42 days" in text  # not today's empty days
    assert "1 weld on LF60-1 dated in the future (latest 2031-01-05)" in text
    _, text = _drift(_page(tmp_path, drift_days=3))
    assert "Welds dated 2024-05-03 to 2024-05-06: the 3 days" in text


def test_a_weld_just_after_local_midnight_east_of_utc_is_not_in_the_future(tmp_path):
    """A run at 23:15 UTC (01:15 in Central Europe in summer) files a weld of 00:30+02:00
    under the next day, which UTC has not reached: it is in the plot and not "future";
    a recorder a year ahead still is."""
    run = datetime(2024, 5, 6, 23, 15, tzinfo=UTC)
    _history(tmp_path, RUN.date())
    rows = pl.DataFrame({
        "weld_id": "W-night", "machine_id": "LF60-1", "signal": ["position_m", "force_n"],
        "phase": "oscillation", "nrmse": 0.02, "started_at": "2024-05-07T00:30:00+02:00",
    })  # fmt: skip
    rows.write_parquet(_path(tmp_path, "validation", "W-night", "2024-05-07"))
    _, text = _drift(_page(tmp_path, now=run))
    assert "future" not in text
    assert "Welds dated 2024-03-26 to 2024-05-07: the 42 days" in text  # the night's weld in
    _validation(tmp_path, "W-clock", "2025-05-07", 0.9)
    _, text = _drift(_page(tmp_path, now=run))
    assert "1 weld on LF60-1 dated in the future (latest 2025-05-07) left out of the plot" in text


def test_the_drift_plot_draws_each_signal_over_its_days(tmp_path):
    """The plot (an SVG of the page's own) has one line per signal with a point per day,
    the days as labels, and a higher line for the signal with the higher NRMSE."""
    import base64
    import xml.etree.ElementTree as ET

    for k, day in enumerate(("2024-05-03", "2024-05-04", "2024-05-05")):
        rows = pl.DataFrame({
            "weld_id": f"W{k}", "machine_id": "LF60-1", "signal": ["position_m", "force_n"],
            "phase": "oscillation", "nrmse": [0.01 * (k + 1), 0.3], "started_at": f"{day}T08:00Z",
        })  # fmt: skip
        rows.write_parquet(_path(tmp_path, "validation", f"W{k}", day))
    image, _ = _drift(_page(tmp_path))
    assert image.startswith("data:image/svg+xml;base64,")
    svg = ET.fromstring(base64.b64decode(image.split(",", 1)[1]))
    ns = "{http://www.w3.org/2000/svg}"
    lines = [
        [tuple(map(float, xy.split(","))) for xy in p.get("points").split()]
        for p in svg.iter(f"{ns}polyline")
    ]
    assert [len(line) for line in lines] == [3, 3]  # position_m, force_n (DRIFT_SIGNALS order)
    position, force = lines
    assert all(f[1] < p[1] for p, f in zip(position, force, strict=True))  # force higher up
    assert position[0][1] > position[1][1] > position[2][1]  # position's NRMSE grows
    texts = {t.text for t in svg.iter(f"{ns}text")}
    assert {"2024-05-03", "2024-05-04", "2024-05-05", "position_m", "force_n"} <= texts
