"""The discovery's HTML page: where the mismatch sits, what explains it, before and after.

Made with the report machinery (:mod:`lfwbatch.report.render`, figures embedded as PNG
``data:`` URIs, strings escaped): a heat map of the located residual energy (signal x
phase, the share of all residual energy, significant cells marked), the findings table,
then per finding the recording, the old model and the new model overlaid on a held-out weld
over a few periods of the finding's phase, and its held-out NRMSE before and after.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfwbatch.channels import MODEL_OUTPUTS, PHASES
from lfwbatch.discover.run import DiscoveryResult, Finding
from lfwbatch.report.figures import (
    before_after,
    embed,
    mpl_text,
    new_figure,
    periods_window,
)
from lfwbatch.report.render import write_html
from lfwbatch.report.units import signal_label

OVERLAY_PERIODS = 4


def _heat_map(result: DiscoveryResult):
    signals = [s for s in MODEL_OUTPUTS if any(c.signal == s for c in result.cells)]
    if not signals:
        return None
    share = np.zeros((len(signals), len(PHASES)))
    sig = np.zeros_like(share, dtype=bool)
    for c in result.cells:
        i, j = signals.index(c.signal), PHASES.index(c.phase)
        share[i, j] += c.share
        sig[i, j] |= c.significant
    fig, axes = new_figure(8.0, 0.32 * len(signals) + 1.6)
    ax = axes[0, 0]
    ax.grid(False)
    im = ax.imshow(100 * share, cmap="Reds", aspect="auto", vmin=0.0)
    ax.set_xticks(range(len(PHASES)), PHASES, fontsize=7, rotation=30, ha="right")
    ax.set_yticks(range(len(signals)), [mpl_text(signal_label(s), 30) for s in signals], fontsize=7)
    for i in range(len(signals)):
        for j in range(len(PHASES)):
            if share[i, j] >= 0.005:
                mark = "*" if sig[i, j] else ""
                ax.text(
                    j, i, f"{100 * share[i, j]:.0f}{mark}", ha="center", va="center", fontsize=6
                )
    fig.colorbar(im, ax=ax, shrink=0.8, label="share of residual energy [%]")
    return embed(
        fig,
        "heat map of the residual energy share by signal and phase",
        caption="Share of all residual energy of the training welds (calibrated sheet), by "
        "signal and phase, all kinds together; * marks a mismatch beyond noise and "
        "weld-to-weld spread.",
    )


def _overlay(f: Finding):
    if f.example is None:
        return None
    prep, before, after = f.example
    weld, phases = prep.weld, prep.phases
    window = periods_window(phases.span(f.phase), phases.frequency_hz, OVERLAY_PERIODS)
    signals = [f.signal] + [s for s in ("force_n", "actuator_p1_pa") if s != f.signal]
    return before_after(
        weld, window, signals, before.channels,
        None if f.effect == "unexplained" else after.channels, ("old model", "new model"),
        f"{f.effect}: recording, old and new model on held-out weld {weld.weld_id}",
        f"held-out weld {weld.weld_id}, {OVERLAY_PERIODS} periods in {f.phase}",
    )  # fmt: skip


def _row(f: Finding) -> dict:
    signals = [s for s in MODEL_OUTPUTS if s in f.nrmse_before]
    return {
        "effect": f.effect, "uncertain": f.uncertain, "signal": f.signal, "phase": f.phase,
        "kind": f.kind, "where": f.where, "share": f.share, "explained": f.share_explained,
        "explanation": f.explanation, "stability": f.stability,
        "parameters": [
            {"name": k, "value": v["value"], "ci95": v["ci95"], "unit": v["unit"]}
            for k, v in f.parameters.items()
        ],
        "nrmse": [
            {"signal": s, "label": signal_label(s), "before": f.nrmse_before[s],
             "after": f.nrmse_after.get(s),
             "spectrum_before": f.nrmse_by_spectrum_before.get(s),
             "spectrum_after": f.nrmse_by_spectrum_after.get(s)}
            for s in signals
        ],
        "plot": _overlay(f),
    }  # fmt: skip


def write_report(result: DiscoveryResult, path: str | Path) -> Path:
    """Write the page to ``path`` (atomically); returns the path."""
    findings = [_row(f) for f in [*result.findings, *result.uncertain]]
    return write_html(
        "discover.html",
        path,
        title="Missing-physics discovery",
        heat=_heat_map(result),
        findings=findings,
        cells=[c for c in result.cells if c.significant][:20],
        welds_fit=result.welds_fit,
        welds_held_out=result.welds_held_out,
        sheet=str(result.sheet),
        calibrated=result.calibrated,
        notes=result.notes,
        rounds=[
            {"accepted": r.accepted.candidate.effect_for(r.accepted.x[0]) if r.accepted else None,
             "tried": [{"effect": f.candidate.effect, "reason": v.reason, "gain": v.gain}
                       for f, v in r.fits],
             "ranked": sorted(((s.candidate.effect, s.reduction()[0]) for s in r.scans),
                              key=lambda x: -x[1])}
            for r in result.rounds
        ],
        runs=result.runs,
    )  # fmt: skip
