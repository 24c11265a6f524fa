"""The calibration's HTML page: prior → value per parameter, correlations, NRMSE, overlay.

Made with the report machinery (:mod:`lfwbatch.report.render`, figures embedded as PNG
``data:`` URIs, so the page opens offline): a table and a plot of each parameter's prior
and calibrated value with its 95 % interval and bounds (as a share of the prior), the
correlation matrix of the fitted parameters as a heat map, the held-out NRMSE per signal
at the prior and calibrated, and one held-out weld overlaid (recording, prior model,
calibrated model) over a few periods of its conditioning phase.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfwbatch.calibrate.parameters import scale_of
from lfwbatch.calibrate.run import CalibrationResult, ParameterResult
from lfwbatch.report.figures import (
    MODEL,
    RECORDING,
    REFITTED,
    before_after,
    embed,
    mpl_text,
    new_figure,
    periods_window,
)
from lfwbatch.report.render import write_html
from lfwbatch.report.units import signal_label

#: Signals of the overlay and the periods shown.
OVERLAY_SIGNALS = ("force_n", "actuator_p1_pa", "resonator_p1_pa", "valve_a_spool_m")
OVERLAY_PERIODS = 4


def _relative(p: ParameterResult, v: float) -> float:
    """``v`` [SI] on the plot's axis: value / prior, or 1 + value / bound for a zero prior."""
    return v / p.prior if p.prior != 0 else 1.0 + v / scale_of(p.prior, p.lower, p.upper)


def _values_plot(result: CalibrationResult):
    ps = result.parameters
    fig, axes = new_figure(8.5, 0.35 * len(ps) + 1.0)
    ax = axes[0, 0]
    y = np.arange(len(ps))[::-1]
    for yi, p in zip(y, ps, strict=True):
        ax.plot([_relative(p, p.lower), _relative(p, p.upper)], [yi, yi], color="#c9ced6",
                linewidth=4)  # fmt: skip
        ax.plot(1.0, yi, "o", color=RECORDING, markersize=4)
        if p.fitted and p.ci95 is not None:
            v = _relative(p, p.value)
            lo, hi = sorted(_relative(p, c) for c in p.ci95)
            ax.errorbar(v, yi, xerr=[[v - lo], [hi - v]], fmt="s", color=REFITTED, markersize=5,
                        capsize=3)  # fmt: skip
    ax.set_yticks(y, [mpl_text(p.name, 48) for p in ps], fontsize=7)
    ax.set_xlabel("value / prior, 1 + value / bound for a zero prior (grey: bounds, blue: "
                  "prior, green: calibrated ± 95 %)", fontsize=8)  # fmt: skip
    return embed(fig, "calibrated value relative to the prior for each parameter")


def _correlation_plot(result: CalibrationResult):
    a = result.assessment
    if a is None or len(a.correlation_names) < 2:
        return None
    n = len(a.correlation_names)
    fig, axes = new_figure(0.42 * n + 3.5, 0.42 * n + 1.5)
    ax = axes[0, 0]
    ax.grid(False)
    im = ax.imshow(a.correlation, cmap="RdBu_r", vmin=-1.0, vmax=1.0)
    labels = [mpl_text(name.split(".", 1)[1], 34) for name in a.correlation_names]
    ax.set_xticks(range(n), labels, rotation=70, ha="right", fontsize=7)
    ax.set_yticks(range(n), labels, fontsize=7)
    for i in range(n):
        for j in range(n):
            ax.text(j, i, f"{a.correlation[i, j]:.2f}", ha="center", va="center", fontsize=6)
    fig.colorbar(im, ax=ax, shrink=0.8, label="correlation")
    return embed(fig, "correlation matrix of the fitted parameters at the solution")


def _nrmse_plot(result: CalibrationResult):
    signals = list(result.before.nrmse)
    fig, axes = new_figure(9.0, 3.2)
    ax = axes[0, 0]
    x = np.arange(len(signals))
    ax.bar(x - 0.2, [100 * result.before.nrmse[s] for s in signals], 0.4, color=MODEL,
           label="prior sheet")  # fmt: skip
    ax.bar(x + 0.2, [100 * result.after.nrmse[s] for s in signals], 0.4, color=REFITTED,
           label="calibrated")  # fmt: skip
    ax.set_yscale("log")
    ax.set_xticks(x, [mpl_text(signal_label(s), 28) for s in signals], rotation=40, ha="right",
                  fontsize=7)  # fmt: skip
    ax.set_ylabel("held-out NRMSE [%]", fontsize=9)
    ax.legend(fontsize=8)
    return embed(fig, "held-out NRMSE per signal, prior and calibrated")


def _overlay_plot(result: CalibrationResult):
    ex = result.example
    if ex is None:
        return None
    weld = ex.weld.weld
    phases = ex.weld.phases
    window = periods_window(phases.span("conditioning"), phases.frequency_hz, OVERLAY_PERIODS)
    return before_after(
        weld, window, [s for s in OVERLAY_SIGNALS if weld.has(s)], ex.prior.channels,
        ex.calibrated.channels, ("prior model", "calibrated model"),
        f"held-out weld {weld.weld_id}: recording, prior and calibrated model",
        f"held-out weld {weld.weld_id} ({weld.component}), {OVERLAY_PERIODS} periods "
        "in conditioning",
    )  # fmt: skip


def write_report(result: CalibrationResult, path: str | Path) -> Path:
    """Write the page to ``path`` (atomically); returns the path."""
    rows = []
    for p in result.parameters:
        rows.append(
            {
                "name": p.name, "label": p.label, "unit": p.unit, "prior": p.prior,
                "value": p.value, "ci95": p.ci95, "identifiable": p.identifiable,
                "reason": p.reason, "stands_in_for": p.stands_in_for,
                "trades_with": p.trades_with,
                "change": p.value / p.prior - 1.0 if p.prior != 0 else None,
            }
        )  # fmt: skip
    signals = [
        {"signal": s, "label": signal_label(s), "before": b, "after": result.after.nrmse[s]}
        for s, b in result.before.nrmse.items()
    ]
    a = result.assessment
    plots = [
        _values_plot(result),
        _correlation_plot(result),
        _nrmse_plot(result),
        _overlay_plot(result),
    ]
    return write_html(
        "calibration.html",
        path,
        title="Calibration of the machine sheet",
        parameters=rows,
        signals=signals,
        plots=[p for p in plots if p is not None],
        welds_fit=result.welds_fit,
        welds_held_out=result.welds_held_out,
        dropped=result.dropped,
        written=result.written,
        out=str(result.out),
        notes=result.notes,
        condition=None if a is None else a.condition,
        rank=None if a is None else a.rank,
        n_fitted=0 if a is None else len(a.names),
        runs=result.runs,
        objective_before=result.before.objective,
        objective_after=result.after.objective,
    )
