"""The morning page of a nightly run (``STATE/index.html``): what was welded, what is faulty,
what is drifting, and which files could not be used.

Self-contained and offline like every report. The validation drift plot shows, per signal,
the median over each day's welds of the oscillation-phase NRMSE against the date the welds
were made, on a log scale, so that a slowly worsening fit stands out from weld-to-weld
scatter. Its window (stated in its caption) ends at the newest weld date on or before
the newest calendar date anywhere at the run's time; welds stamped after the run (a
recorder with a wrong clock) are counted on the page. The plot is an SVG written by
:mod:`lfwbatch.report.linechart`, so the page imports no plotting library.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import UTC, date, datetime, timedelta
from pathlib import Path
from typing import Any

import polars as pl

from lfwbatch.predict.machine import status_label
from lfwbatch.report.linechart import log_line_chart
from lfwbatch.report.plot import Plot, data_uri
from lfwbatch.report.render import write_html

#: Signals drawn in the drift plot (the thesis's main validation signals).
DRIFT_SIGNALS = (
    "position_m", "force_n", "actuator_p1_pa", "actuator_p2_pa", "resonator_p1_pa",
    "valve_a_spool_m", "valve_b_spool_m",
)  # fmt: skip
#: The drift plot's size [CSS px].
DRIFT_SIZE_PX = (1056, 346)
BADGES = {"ok": "healthy", "warning": "failed", "out_of_limit": "fault"}


def drift_plot(validation: pl.DataFrame, window: tuple[date, date]) -> Plot | None:
    """Daily median oscillation NRMSE per signal over the welds dated in ``window``
    (first, last day); None without such rows."""
    if validation.is_empty() or "started_at" not in validation.columns:
        return None
    first, last = (d.isoformat() for d in window)
    daily = (
        validation.filter(pl.col("phase") == "oscillation", pl.col("signal").is_in(DRIFT_SIGNALS))
        .with_columns(pl.col("started_at").str.slice(0, 10).alias("day"))
        .filter(pl.col("day").str.len_chars() == 10, pl.col("nrmse").is_finite())
        .filter(pl.col("day").is_between(pl.lit(first), pl.lit(last)))
        .group_by("signal", "day")
        .agg(pl.col("nrmse").median())
        .sort("day")
    )
    if daily.is_empty():
        return None
    days = sorted(set(daily["day"].to_list()))
    index = {d: i for i, d in enumerate(days)}
    series = []
    for signal in DRIFT_SIGNALS:
        rows = daily.filter(pl.col("signal") == signal)
        if not rows.is_empty():
            x = [index[d] for d in rows["day"].to_list()]
            series.append((signal, x, (100 * rows["nrmse"]).to_list()))
    width, height = DRIFT_SIZE_PX
    svg = log_line_chart(
        series, days, "NRMSE, daily median [%]", width, height, every=max(1, len(days) // 12)
    )
    return Plot(
        data_uri(svg.encode(), "image/svg+xml"),
        "validation NRMSE per signal over the days the welds were made",
        width,
        height,
        f"Welds dated {first} to {last}: the {(window[1] - window[0]).days} days up to the "
        "newest weld's date (older welds are in the state folder's results, not plotted).",
    )


#: The page's template (``lfwbatch/report/templates``).
TEMPLATE = "morning.html"
#: How far ahead of UTC a local clock can be (UTC+14, the Line Islands): the newest
#: calendar date a weld made before the run can carry.
LATEST_OFFSET = timedelta(hours=14)
#: A weld stamped later than the run by more than this is "dated in the future": a wrong
#: clock (days or years off), not a recorder a few minutes fast.
CLOCK_SLACK = timedelta(hours=1)


def _instant(stamp: str) -> datetime | None:
    """``started_at`` as a UTC instant (naive: taken as UTC), None when it does not parse."""
    try:
        t = datetime.fromisoformat(stamp)
    except (TypeError, ValueError):
        return None
    return t.replace(tzinfo=UTC) if t.tzinfo is None else t.astimezone(UTC)


def future_welds(
    validation: pl.DataFrame, now: datetime, window: tuple[date, date] | None = None
) -> str | None:
    """What the page says of the welds stamped more than :data:`CLOCK_SLACK` after ``now``
    (the run's time; None without any), by their instant, not their local date; those
    dated after the drift plot's ``window`` are not in it."""
    if validation.is_empty() or "started_at" not in validation.columns:
        return None
    stamps = validation.select("weld_id", "machine_id", "started_at").unique()
    late = [
        r for r in stamps.iter_rows(named=True)
        if (t := _instant(r["started_at"])) is not None and t > now + CLOCK_SLACK
    ]  # fmt: skip
    if not late:
        return None
    n = len({r["weld_id"] for r in late})
    machines = ", ".join(sorted({r["machine_id"] for r in late if r["machine_id"] is not None}))
    on = f" on {machines}" if machines else ""
    latest = max(late, key=lambda r: _instant(r["started_at"]))["started_at"][:10]
    plotted = window is not None and any(
        r["started_at"][:10] <= window[1].isoformat() for r in late
    )
    where = "some of them in the plot" if plotted else "left out of the plot"
    return (
        f"{n} weld{'s' if n > 1 else ''}{on} dated in the future (latest "
        f"{latest}) {where}: check the recorder's clock."
    )


def write_morning_page(
    path: str | Path,
    run: Mapping[str, Any],
    counts: Mapping[str, int],
    faults: Sequence[Mapping[str, Any]],
    problems: Sequence[Mapping[str, Any]],
    validation: pl.DataFrame,
    diagnosed: bool,
    now: datetime,
    window: tuple[date, date] | None,
    prediction: Sequence[Mapping[str, Any]] = (),
    welds: int | None = None,
) -> Path:
    """Write the page; ``counts`` are files per state and ``welds`` the distinct welds
    processed (copies are files, not welds); ``faults`` are diagnosis rows (``href``: the link to the weld's
    report), ``problems`` ledger entries, ``validation`` the validation rows of the drift
    plot's ``window`` (first, last day, None without rows) and later ones, ``now`` the
    run's time [UTC]."""
    return write_html(
        TEMPLATE,
        path,
        title="lfwbatch nightly: the morning page",
        run=run,
        counts=counts,
        welds=welds,
        faults=faults,
        problems=problems,
        drift=drift_plot(validation, window) if window else None,
        window=window,
        future=future_welds(validation, now, window),
        diagnosed=diagnosed,
        prediction=[  # grey, not green, while there is no measured change
            {
                **m,
                "badge": BADGES.get(m["status"], "failed")
                if m.get("latest") is not None
                else "failed",
                "label": status_label(m),
            }
            for m in prediction
        ],
    )
