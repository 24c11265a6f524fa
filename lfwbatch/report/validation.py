"""The HTML validation report (issue 5 item 4): thesis Table 6 and figures 25–27 and 40
for a whole archive, in one self-contained file.

Content: first the verdict: per signal whether the archive is within the thesis's figures
for the real LF60 (:func:`lfwbatch.metrics.summary.signal_verdict`) and, in one sentence,
on which signals the model is fit to learn residual limits; when the archive comes from
``lfwbatch synth`` the verdict says first that its figures are the model checked against
a plant built from the model's own subsystems, not comparable with the thesis's. Then the
summary table per signal with the thesis's figures beside ours; per signal the NRMSE of
every weld as bars on a log scale (figure 25 style; a 0.2 % bar stays visible beside the
thesis's 7 %), AR and PD of every weld with the ±10 % and ±36° limit bands (figure 40
style), and for the signal's worst weld the recording and the model over the whole weld
and zoomed into one second of oscillation (figures 26–27). Weld ids are never shortened
on the axes, and legends stand beside the plot area, never over the data.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from lfwbatch.channels import OSCILLATION
from lfwbatch.errors import LfwError
from lfwbatch.metrics.summary import (
    AR_LIMIT,
    PD_LIMIT_DEG,
    per_signal,
    phase_rows,
    signal_order,
    signal_verdict,
)
from lfwbatch.metrics.thesis import THESIS_LABEL, THESIS_SOURCE, THESIS_TABLE6
from lfwbatch.report import figures as fg
from lfwbatch.report.render import write_html
from lfwbatch.report.units import signal_label

#: Above this many welds the bar charts number the welds instead of naming them.
_NAMED_TICKS = 30


@dataclass(frozen=True, eq=False)
class SignalExample:
    """One signal of one weld to show as recording vs model.

    ``time_s`` [s], ``actual`` and ``model`` in SI units on that time base; the zoomed
    panel shows ``zoom_start_s``…``zoom_end_s`` [s] (one second of oscillation, see
    :func:`zoom_window`).
    """

    signal: str
    weld_id: str
    time_s: np.ndarray
    actual: np.ndarray
    model: np.ndarray
    zoom_start_s: float
    zoom_end_s: float


def zoom_window(time_s: np.ndarray, mask: np.ndarray, length_s: float = 1.0) -> tuple[float, float]:
    """A ``length_s`` [s] window centred in the longest run of ``mask`` (e.g. conditioning).

    The window is shortened to the run when the run is shorter.
    """
    t = np.asarray(time_s, dtype=float)
    m = np.asarray(mask, dtype=bool)
    if t.shape != m.shape or not m.any():
        raise LfwError("zoom_window needs a non-empty boolean mask on the time base")
    edges = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    k = int(np.argmax(t[ends] - t[starts]))
    lo, hi = t[starts[k]], t[ends[k]]
    half = min(length_s, hi - lo) / 2.0
    mid = (lo + hi) / 2.0
    return float(mid - half), float(mid + half)


def write_validation_report(
    table: pl.DataFrame,
    examples: list[SignalExample],
    path: str | Path,
    title: str = "lfwbatch model validation",
    machine_note: str = "",
    phase: str = OSCILLATION,
    synthetic_welds: int = 0,
) -> Path:
    """Write the validation report of ``table`` (rows of :func:`lfwbatch.metrics.validation_rows`)
    to ``path`` atomically; ``examples`` are the worst welds' signals to plot;
    ``synthetic_welds`` how many welds came from ``lfwbatch synth``. Returns the path.
    """
    context = validation_context(table, examples, title, machine_note, phase, synthetic_welds)
    return write_html("validation.html", path, **context)


def validation_context(
    table: pl.DataFrame,
    examples: list[SignalExample],
    title: str,
    machine_note: str,
    phase: str,
    synthetic_welds: int = 0,
) -> dict:
    """The template context of the validation report (plots rendered)."""
    rows = phase_rows(table, phase)
    stats = per_signal(table, phase)
    by_signal = {e.signal: _checked(e) for e in examples}
    unknown = sorted(set(by_signal) - set(stats["signal"].to_list()))
    if unknown:
        raise LfwError(
            f"report examples name signal(s) {unknown} that the validation table does not hold"
        )
    weld_order = rows["weld_id"].unique(maintain_order=True).to_list()
    summary, sections = [], []
    for s in stats.iter_rows(named=True):
        signal = s["signal"]
        thesis = THESIS_TABLE6.get(signal)
        summary.append(
            {
                **s,
                "label": signal_label(signal),
                "thesis": thesis,
                "worse": _worse(s, thesis),
                "verdict": signal_verdict(signal, s),
            }
        )
        sig_rows = _aligned(rows.filter(pl.col("signal") == signal), weld_order)
        plots = [_nrmse_plot(signal, sig_rows, s, thesis), _ar_pd_plot(signal, sig_rows)]
        if signal in by_signal:
            plots.append(_example_plot(by_signal[signal], rows))
        sections.append({"signal": signal, "label": signal_label(signal), "plots": plots})
    return {
        "title": title,
        "verdict": limits_sentence(summary),
        "synthetic_welds": synthetic_welds,
        "machine_note": machine_note,
        "phase": phase,
        "n_welds": len(weld_order),
        "components": _counts(rows, "component"),
        "kinds": _counts(rows, "weld_kind"),
        "summary": summary,
        "sections": sections,
        "weld_table": _weld_table(rows, stats["signal"].to_list()),
        "ar_limit": AR_LIMIT,
        "pd_limit": PD_LIMIT_DEG,
        "thesis_label": THESIS_LABEL,
        "thesis_source": THESIS_SOURCE,
    }


def limits_sentence(summary: list[dict]) -> str:
    """The verdict in one sentence: on which signals the model is fit to learn residual
    limits (``verdict["fit_for_limits"]`` of each summary row)."""
    judged = [s for s in summary if s["verdict"]["fit_for_limits"] is not None]
    fit = [s for s in judged if s["verdict"]["fit_for_limits"]]
    unfit = [s["label"] for s in judged if not s["verdict"]["fit_for_limits"]]
    if not judged:
        return "No signal of this archive has a thesis figure to judge the model by."
    head = (
        f"The model is fit to learn residual limits on {len(fit)} of the {len(judged)} "
        "signals the thesis gives figures for: on those it follows the recordings at least "
        "as well as the thesis's model followed the real LF60 (mean NRMSE, and shares of "
        "welds outside the AR and PD bands)"
    )
    if not unfit:
        return head + "."
    return head + (
        f"; not on {_and(unfit)}, where limits would be wider and detect less. If the "
        "machine sheet was not calibrated to this machine, its assumed values may be what "
        "is off: `lfwbatch calibrate` fits them to fault-free welds, and `lfwbatch validate "
        "--machine CALIBRATED.toml` shows what is left."
    )


def _and(names: list[str]) -> str:
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


def _checked(e: SignalExample) -> SignalExample:
    n = np.shape(e.time_s)
    if len(n) != 1 or np.shape(e.actual) != n or np.shape(e.model) != n:
        raise LfwError(
            f"report example {e.signal!r} of weld {e.weld_id!r}: time_s, actual and model must be "
            f"1-D arrays of one length, got {np.shape(e.time_s)}, {np.shape(e.actual)}, {np.shape(e.model)}"
        )
    if not e.zoom_end_s > e.zoom_start_s:
        raise LfwError(
            f"report example {e.signal!r} of weld {e.weld_id!r}: zoom window "
            f"{e.zoom_start_s}…{e.zoom_end_s} s is empty; use zoom_window()"
        )
    return e


def _worse(s: dict, thesis) -> bool:
    return (
        thesis is not None and s["nrmse_mean"] is not None and s["nrmse_mean"] > thesis.nrmse_mean
    )


def _counts(rows: pl.DataFrame, column: str) -> list[tuple[str, int]]:
    if column not in rows.columns:
        return []
    per = (
        rows.group_by(column)
        .agg(pl.col("weld_id").n_unique().alias("n"))
        .sort(column, nulls_last=True)
    )
    return [("unknown" if v is None else str(v), int(n)) for v, n in per.iter_rows()]


def _aligned(sig_rows: pl.DataFrame, weld_order: list[str]) -> pl.DataFrame:
    order = pl.DataFrame({"weld_id": weld_order, "_i": list(range(len(weld_order)))})
    return order.join(sig_rows, on="weld_id", how="inner").sort("_i")


def _values(frame: pl.DataFrame, column: str) -> np.ndarray:
    return frame[column].cast(pl.Float64).fill_null(np.nan).to_numpy()


def _weld_axis(ax, weld_ids: list[str]) -> np.ndarray:
    x = np.arange(1, len(weld_ids) + 1)
    if len(weld_ids) <= _NAMED_TICKS:
        ax.set_xticks(
            x, [fg.mpl_text(w, 200) for w in weld_ids], rotation=60, ha="right", fontsize=7
        )
        ax.set_xlabel("weld", fontsize=9)
    else:
        ax.set_xlabel("weld (archive order)", fontsize=9)
    ax.set_xlim(0.3, len(weld_ids) + 0.7)
    return x


def _nrmse_plot(signal: str, sig_rows: pl.DataFrame, s: dict, thesis) -> fg.Plot:
    """NRMSE per weld as bars on a log scale [%], with the archive's mean and the thesis's.

    Log scale: the synthetic archive's 0.2 % and the thesis's 7 % differ 35-fold, which a
    linear axis shows as no bar at all. The axis spans a decade below the smallest value.
    """
    fig, axes = fg.new_figure(12.0, 3.6)
    ax = axes[0, 0]
    weld_ids = sig_rows["weld_id"].to_list()
    x = _weld_axis(ax, weld_ids)
    nrmse, over_std = 100.0 * _values(sig_rows, "nrmse"), 100.0 * _values(sig_rows, "nrmse_std")
    shown = [v for v in (*nrmse, *over_std) if np.isfinite(v) and v > 0]
    if thesis is not None:
        shown.append(100.0 * thesis.nrmse_mean)
    low = 10.0 ** np.floor(np.log10(min(shown))) if shown else 0.01
    ax.set_yscale("log")
    ax.bar(x, np.where(nrmse > 0, nrmse, np.nan), bottom=low, color=fg.RECORDING, width=0.7,
           label="NRMSE")  # fmt: skip
    ax.plot(x, over_std, "o", color="#222222", markersize=3, label="NRMSE over std")
    if s["nrmse_mean"] is not None and s["nrmse_mean"] > 0:
        ax.axhline(
            100.0 * s["nrmse_mean"],
            color=fg.MODEL,
            linewidth=1.2,
            label=f"mean {_pct_text(s['nrmse_mean'])}",
        )
    if thesis is not None:
        ax.axhline(
            100.0 * thesis.nrmse_mean,
            color=fg.ALARM,
            linewidth=1.2,
            linestyle="--",
            label=f"{THESIS_LABEL} mean {100.0 * thesis.nrmse_mean:.0f} %",
        )
    ax.set_ylabel("NRMSE [%], log scale", fontsize=9)
    ax.set_ylim(bottom=low, top=max(shown) * 3.0 if shown else 100.0)
    ax.yaxis.set_major_formatter(_plain_tick)
    ax.yaxis.set_minor_formatter("")
    ax.set_title(fg.mpl_text(f"{signal_label(signal)}: NRMSE per weld"), fontsize=10, loc="left")
    fg.legend_outside(ax)
    alt = f"Bar chart: NRMSE of {signal_label(signal)} ({signal}) for each of {len(weld_ids)} welds"
    return fg.embed(fig, alt)


def _pct_text(fraction: float) -> str:
    """A fraction as a percentage with two significant digits (0.0021 → "0.21 %")."""
    return f"{100.0 * fraction:.2g} %"


def _plain_tick(value: float, _pos: int | None = None) -> str:
    """A log axis's tick label as a plain number (0.1, 1, 10), not a power of ten."""
    return f"{value:g}"


def _ar_pd_plot(signal: str, sig_rows: pl.DataFrame) -> fg.Plot:
    fig, axes = fg.new_figure(12.0, 3.6, ncols=2)
    weld_ids = sig_rows["weld_id"].to_list()
    ar, pd_deg = _values(sig_rows, "amplitude_ratio"), _values(sig_rows, "phase_difference_deg")
    for ax, values, lim, centre, unit, name in (
        (axes[0, 0], ar, AR_LIMIT, 1.0, "–", "AR, model / recording"),
        (axes[0, 1], pd_deg, PD_LIMIT_DEG, 0.0, "deg", "PD, model − recording"),
    ):
        x = _weld_axis(ax, weld_ids)
        fg.band(ax, centre - lim, centre + lim, "limits" if unit == "deg" else "limits ±10 %")
        out = np.abs(values - centre) > lim
        inside = np.isfinite(values) & ~out
        ax.plot(
            x[inside], values[inside], "o", color=fg.RECORDING, markersize=4, label="within limits"
        )
        ax.plot(x[out], values[out], "s", color=fg.ALARM, markersize=4, label="outside limits")
        if not np.isfinite(values).any():
            ax.text(0.5, 0.5, "no oscillation to compare", transform=ax.transAxes, ha="center")
        finite = values[np.isfinite(values)]
        span = max(2.0 * lim, float(np.max(np.abs(finite - centre))) * 1.15 if finite.size else 0.0)
        ax.set_ylim(centre - span, centre + span)
        ax.set_ylabel(f"{name} [{unit}]", fontsize=9)
    handles, labels = axes[0, 1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", fontsize=8, frameon=False)
    axes[0, 0].set_title(
        fg.mpl_text(f"{signal_label(signal)}: AR and PD per weld"), fontsize=10, loc="left"
    )
    alt = f"AR and PD of {signal_label(signal)} ({signal}) for each weld, with limit bands"
    return fg.embed(fig, alt)


def _example_plot(e: SignalExample, rows: pl.DataFrame) -> fg.Plot:
    fig, axes = fg.new_figure(12.0, 5.6, nrows=2)
    fg.overlay(axes[0, 0], e.time_s, e.actual, e.model, e.signal)
    axes[0, 0].axvspan(
        e.zoom_start_s, e.zoom_end_s, color="#8a8f98", alpha=0.25, linewidth=0, label="zoomed below"
    )
    fg.legend_outside(axes[0, 0])
    fg.overlay(
        axes[1, 0], e.time_s, e.actual, e.model, e.signal, window=(e.zoom_start_s, e.zoom_end_s)
    )
    hit = rows.filter((pl.col("signal") == e.signal) & (pl.col("weld_id") == e.weld_id))
    score = hit["nrmse"][0] if hit.height and hit["nrmse"][0] is not None else None
    head = f"{signal_label(e.signal)}: weld {e.weld_id}"
    if score is not None:
        head += f" (NRMSE {_pct_text(score)})"
    axes[0, 0].set_title(fg.mpl_text(head + ", whole weld", 110), fontsize=10, loc="left")
    axes[1, 0].set_title(
        f"zoomed: {e.zoom_start_s:.2f}–{e.zoom_end_s:.2f} s of oscillation", fontsize=10, loc="left"
    )
    alt = f"Recording and model of {signal_label(e.signal)} ({e.signal}) for weld {e.weld_id}, whole weld and zoomed"
    return fg.embed(fig, alt, caption=f"Worst weld for this signal: {e.weld_id}")


def _weld_table(rows: pl.DataFrame, signals: list[str]) -> dict:
    index = [c for c in ("weld_id", "component", "weld_kind") if c in rows.columns]
    wide = rows.pivot(on="signal", index=index, values="nrmse", aggregate_function="first")
    signals = signal_order([s for s in signals if s in wide.columns])
    records = []
    for r in wide.iter_rows(named=True):
        records.append(
            {
                "weld_id": r["weld_id"],
                "component": r.get("component"),
                "weld_kind": r.get("weld_kind"),
                "nrmse": [r[s] for s in signals],
            }
        )
    return {"signals": signals, "labels": [signal_label(s) for s in signals], "rows": records}
