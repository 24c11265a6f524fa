"""The morning page of a nightly run (``STATE/index.html``): what was welded, what is faulty,
what is drifting, and which files could not be used.

Self-contained and offline like every report. The validation drift plot shows, per signal,
the median over each day's welds of the oscillation-phase NRMSE against the date the welds
were made, on a log scale, so that a slowly worsening fit stands out from weld-to-weld
scatter. Its window (stated in its caption) ends at the newest weld date on or before
the newest calendar date anywhere at the run's time; welds stamped after the run (a
recorder with a wrong clock) are counted on the page. On a night that changed no weld the
plot is taken from its cache (:func:`cached_drift_plot`), so the page costs no plotting.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from datetime import UTC, date, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl

from lfwbatch.io.store import write_json
from lfwbatch.predict.machine import status_label
from lfwbatch.report.plot import Plot
from lfwbatch.report.render import write_html

#: Signals drawn in the drift plot (the thesis's main validation signals).
DRIFT_SIGNALS = (
    "position_m", "force_n", "actuator_p1_pa", "actuator_p2_pa", "resonator_p1_pa",
    "valve_a_spool_m", "valve_b_spool_m",
)  # fmt: skip
BADGES = {"ok": "healthy", "warning": "failed", "out_of_limit": "fault"}


def drift_plot(validation: pl.DataFrame, window: tuple[date, date]) -> Plot | None:
    """Daily median oscillation NRMSE per signal over the welds dated in ``window``
    (first, last day); None without such rows."""
    if validation.is_empty() or "started_at" not in validation.columns:
        return None
    from matplotlib.ticker import FuncFormatter  # on use: a quiet night takes its cache

    from lfwbatch.report import figures as fg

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
    fig, axes = fg.new_figure(11.0, 3.6)
    ax = axes[0, 0]
    days = sorted(set(daily["day"].to_list()))
    index = {d: i for i, d in enumerate(days)}
    for signal in DRIFT_SIGNALS:
        rows = daily.filter(pl.col("signal") == signal)
        if rows.is_empty():
            continue
        x = np.array([index[d] for d in rows["day"].to_list()])
        ax.plot(x, 100 * rows["nrmse"].to_numpy(), marker="o", markersize=3, label=signal)
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _pos: ""))
    ax.set_ylabel("NRMSE, daily median [%]")
    step = max(1, len(days) // 12)
    ax.set_xticks(range(0, len(days), step), days[::step], rotation=30, ha="right")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return fg.embed(
        fig,
        "validation NRMSE per signal over the days the welds were made",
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


def cached_drift_plot(
    validation: pl.DataFrame, window: tuple[date, date], cache_dir: Path
) -> Plot | None:
    """:func:`drift_plot`, from ``cache_dir/drift-KEY.json`` when it was drawn from these
    very rows and window (KEY: their hash), so a night that added no weld draws nothing
    and imports no plotting; the file is derived state, replaced when stale."""
    rows = validation.hash_rows(seed=0).to_numpy().tobytes() if not validation.is_empty() else b""
    key = hashlib.sha256(f"{window}|{validation.columns}|".encode() + rows).hexdigest()[:24]
    cache = Path(cache_dir) / f"drift-{key}.json"
    try:
        doc = json.loads(cache.read_text())
        return None if doc is None else Plot(**doc)
    except (OSError, ValueError, TypeError):
        pass
    plot = drift_plot(validation, window)
    for old in Path(cache_dir).glob("drift-*.json"):
        old.unlink(missing_ok=True)
    write_json(None if plot is None else asdict(plot), cache)
    return plot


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
    cache_dir: Path | None = None,
) -> Path:
    """Write the page; ``counts`` are files per state and ``welds`` the distinct welds
    processed (copies are files, not welds); ``faults`` are diagnosis rows (``href``: the link to the weld's
    report), ``problems`` ledger entries, ``validation`` the validation rows of the drift
    plot's ``window`` (first, last day, None without rows) and later ones, ``now`` the
    run's time [UTC]; with ``cache_dir`` the drift plot is :func:`cached_drift_plot`'s."""
    return write_html(
        TEMPLATE,
        path,
        title="lfwbatch nightly: the morning page",
        run=run,
        counts=counts,
        welds=welds,
        faults=faults,
        problems=problems,
        drift=(
            None
            if not window
            else drift_plot(validation, window)
            if cache_dir is None
            else cached_drift_plot(validation, window, cache_dir)
        ),  # fmt: skip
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
