"""The prediction report (``predict.html``): per machine, the thesis's figure 48 and the forecast.

For each machine: the notification in words, the facts (limit and where it came from,
baseline, model, steps, services), a figure of the flow difference per weld (its change from the
baseline, the robust trend, the fitted growth model, the limit and the forecast band: the
80 % bootstrap interval of the crossing) and one of the per-blisk means (figure 48, with the
limit); then every weld that could not be used, with its reason.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
from matplotlib.ticker import MaxNLocator

from lfwbatch.predict.machine import (
    DRIFT_LIMIT,
    MachinePrediction,
    PredictSettings,
    status_label,
)
from lfwbatch.report import figures as fg
from lfwbatch.report.render import write_html

CSS_STATUS = {"ok": "healthy", "warning": "warning", "out_of_limit": "fault"}
FORECAST = "#7b3294"


def _weld_plot(m: MachinePrediction) -> fg.Plot:
    fig, axes = fg.new_figure(11.0, 3.4)
    ax = axes[0, 0]
    ok = [r for r in m.welds if r["status"] == "ok" and r["segment"] == m.welds[-1]["segment"]]
    older = [r for r in m.welds if r["status"] == "ok" and r not in ok]
    base = m.baseline.level if m.baseline is not None else 0.0
    if older:
        ax.plot([r["weld_index"] for r in older], [r["change_l_min"] for r in older],
                ".", color="#9aa3ae", markersize=3, label="before the last service")  # fmt: skip
    t = np.array([r["weld_index"] for r in ok], dtype=float)
    y = np.array([r["change_l_min"] for r in ok], dtype=float) - base
    ax.plot(t, y, ".", color=fg.RECORDING, markersize=3, label="per weld (change from baseline)")
    trend = [(r["weld_index"], r["trend_l_min"]) for r in ok if r["trend_l_min"] is not None]
    if trend:
        ax.plot(*zip(*trend, strict=True), color=fg.MODEL, linewidth=1.2, label="robust trend")
    end = t.max() if t.size else 0.0
    if m.forecast is not None and t.size:
        fc = m.forecast
        stop = max([end * 1.05, *(v for v in (fc.weld, fc.high) if v is not None)]) + 5
        grid = np.linspace(t.min(), stop, 400)
        ax.plot(grid, fc.fit.predict(grid), color=FORECAST, linewidth=1.0, linestyle="--",
                label=f"growth fit: {fc.fit.name}")  # fmt: skip
        if fc.low is not None:
            ax.axvspan(fc.low, fc.high if fc.high is not None else stop, color=FORECAST,
                       alpha=0.12, linewidth=0, label="forecast crossing, 80 % interval")  # fmt: skip
        if fc.weld is not None:
            ax.axvline(fc.weld, color=FORECAST, linewidth=0.9)
        for s in fc.fit.steps:
            ax.axvline(s, color="#5f6672", linewidth=0.8, linestyle=":")
    if m.limit is not None:
        ax.axhline(m.limit, color=fg.ALARM, linewidth=1.0, linestyle="--",
                   label=f"limit {m.limit:.3g} l/min")  # fmt: skip
    ax.set_xlabel("weld index (time order)", fontsize=9)
    ax.set_ylabel("change of Q1B − Q1A [l/min]", fontsize=9)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    alt = f"flow difference per weld of machine {m.machine_id} with limit and forecast"
    return fg.embed(fig, fg.mpl_text(alt, 200))


def _blisk_plot(m: MachinePrediction, blisks: pl.DataFrame) -> fg.Plot | None:
    rows = blisks.filter(pl.col("machine_id") == m.machine_id)
    rows = rows.filter(pl.col("trend_l_min").is_not_null())
    if rows.height == 0:
        return None
    fig, axes = fg.new_figure(11.0, 2.8)
    ax = axes[0, 0]
    x = np.arange(1, rows.height + 1)
    ax.bar(x, rows["trend_l_min"].to_numpy(), color=fg.RECORDING, width=0.7,
           label="blisk median above baseline")  # fmt: skip
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if m.limit is not None:
        ax.axhline(m.limit, color=fg.ALARM, linewidth=1.0, linestyle="--", label="limit")
    ax.set_xlabel("blisk (time order)", fontsize=9)
    ax.set_ylabel("flow difference [l/min]", fontsize=9)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    alt = f"flow difference per blisk of machine {m.machine_id} (thesis figure 48)"
    return fg.embed(fig, fg.mpl_text(alt, 200))


def _facts(m: MachinePrediction, settings: PredictSettings) -> list[tuple[str, str]]:
    facts = [("welds", str(len(m.welds)))]
    facts.append(("usable", str(sum(r["status"] == "ok" for r in m.welds))))
    if m.limit is not None:
        facts.append(("limit", f"{m.limit:.3g} l/min ({m.limit_source})"))
    elif m.baseline_trending:
        facts.append(("limit", "none: the baseline trends, so none is learnt; set the site's"))
    if m.baseline is not None and m.baseline.welds:
        facts.append(("baseline", f"noise floor {m.baseline.level:.2g} l/min, scatter "
                                  f"{m.baseline.sigma:.2g} l/min, {m.baseline.welds} welds"))  # fmt: skip
    if m.baseline_drift is not None:
        flat = "trending" if m.baseline_trending else "flat"
        facts.append(("baseline drift", f"{m.baseline_drift:.2g} robust scatters ({flat}; "
                                        f"trending from {DRIFT_LIMIT:g})"))  # fmt: skip
    if m.latest is not None:
        facts.append(("latest trend", f"{m.latest:.3g} l/min"))
    if m.forecast is not None:
        facts.append(("growth model", m.forecast.fit.name))
        if m.forecast.fit.steps:
            facts.append(("steps at welds", ", ".join(str(s) for s in m.forecast.fit.steps)))
    facts.append(("horizon", settings.horizon.describe()))
    if m.segment_start:
        facts.append(("baseline restarted at weld", str(m.segment_start)))
    return facts


def write_predict_report(
    machines: list[MachinePrediction],
    welds: pl.DataFrame,
    blisks: pl.DataFrame,
    path: str | Path,
    settings: PredictSettings,
    title: str = "Valve A/B flow difference: fault prediction",
) -> Path:
    """Write the prediction report to ``path``; returns the path."""
    views: list[dict[str, Any]] = []
    for k, m in enumerate(machines):
        views.append(
            {
                "anchor": f"machine-{k + 1}",
                "machine_id": m.machine_id,
                "status": CSS_STATUS[m.status],
                "headline": status_label(m.to_json()),
                "message": m.message,
                "facts": _facts(m, settings),
                "weld_plot": _weld_plot(m) if m.welds else None,
                "blisk_plot": _blisk_plot(m, blisks),
            }
        )
    unusable = welds.filter(pl.col("status") != "ok").sort("source").to_dicts()
    labels = [status_label(m.to_json()) for m in machines]
    counts = {label: labels.count(label) for label in dict.fromkeys(labels)}
    return write_html(
        "predict.html", path, title=title, machines=views, unusable=unusable, counts=counts,
        welds=welds.height,
    )  # fmt: skip
