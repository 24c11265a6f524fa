"""The report in real headless Chromium: no console errors, no requests, every plot
decoded, one summary row per signal, a screenshot that is not mostly background; and
the checker itself catching each of those faults."""

from __future__ import annotations

import pytest
from validation_data import SMALL_SIGNALS

from lfwbatch.report.browser import inspect_page

pytestmark = pytest.mark.browser

# Click "NRMSE mean" twice; return that column's sort keys after each click.
SORT = """(() => {
  const table = document.getElementById('summary-table');
  const head = table.tHead.rows[1].cells[3];
  const column = () => Array.from(table.tBodies[0].rows, r => Number(r.cells[3].dataset.sort));
  head.click(); const up = column();
  head.click(); const down = column();
  return {up, down, aria: head.getAttribute('aria-sort')};
})()"""


def test_validation_report_renders_in_chromium(chromium, validation_report):
    page = inspect_page(
        validation_report, width=1400, height=3000, chromium=chromium, evaluate=SORT
    )
    plots = 3 * len(SMALL_SIGNALS)
    assert page.problems(tables={"summary-table": len(SMALL_SIGNALS)}, images=plots) == []
    assert page.images_decoded == plots
    assert page.body_attributes["data-plots-decoded"] == str(plots)  # the report's own count
    assert page.evaluated["up"] == sorted(page.evaluated["up"])
    assert page.evaluated["down"] == sorted(page.evaluated["down"], reverse=True)
    assert page.evaluated["aria"] == "descending"


def test_the_checker_catches_each_fault(tmp_path, chromium):
    bad = tmp_path / "bad.html"
    bad.write_text(
        "<!doctype html><html><head><title>bad</title></head><body>"
        '<table id="summary-table"><tbody><tr><td>one</td></tr></tbody></table>'
        '<img src="http://example.invalid/plot.png">'
        '<img src="missing.png">'
        "<script>console.error('broken'); undefinedFunction();</script>"
        "</body></html>",
        encoding="utf-8",
    )
    page = inspect_page(bad, width=800, height=600, chromium=chromium)
    problems = "\n".join(page.problems(tables={"summary-table": 3}, images=2))
    assert "console error: broken" in problems
    assert "undefinedFunction" in problems
    assert "request made (a report must fetch nothing): http://example.invalid/plot.png" in problems
    assert "request failed:" in problems and "missing.png" in problems
    assert "only 0 of 2 images decoded" in problems
    assert "table #summary-table has 1 rows, expected 3" in problems
    assert "screenshot is mostly background" in problems
