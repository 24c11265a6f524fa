"""The HTML fault report of ``lfwbatch diagnose`` (issue 6 item 6, thesis section 6.3).

Per weld: the diagnosis and its action at the top, in the operator's words (healthy in
green, fault in red, a weld that could not be diagnosed in grey with its error); the trip
table like thesis Table 10; then for every monitored signal, tripped ones first, the
thesis's four panels on one time axis (figures 61-72): recording vs model, the residual
within ± its limit, the limit trips and the fault detection after persistence, with the
weld phases shaded. A signal whose spike detector (thesis 6.3.4) fired gets a fifth panel
with the detector's signal and its own limit; panels 3 and 4 show both detectors.

Traces are thinned by min/max decimation (no spike is lost) and healthy signals are drawn
smaller, so a weld of 15 signals renders in a few seconds and the file stays small.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.transforms import blended_transform_factory

from lfwbatch.channels import PHASES
from lfwbatch.errors import LfwError
from lfwbatch.limits.detect import SignalDetection
from lfwbatch.limits.diagnose import Diagnosis
from lfwbatch.metrics.summary import signal_order
from lfwbatch.report import figures as fg
from lfwbatch.report.render import write_html
from lfwbatch.report.units import display_scale, signal_label

#: Points kept per plotted trace (min/max decimation).
MAX_POINTS = 2000
#: Figure sizes [in]: a tripped signal's panels, a healthy signal's (smaller).
TRIPPED_SIZE = (11.0, 6.4)
HEALTHY_SIZE = (8.0, 4.4)
#: Extra height [in] of the spike detector's panel.
SPIKE_PANEL_IN = 1.3
SPIKE = "#7b3294"
_PHASE_SHADE = ("#eef1f6", "#ffffff")

#: How each status is put to the operator.
HEADLINES = {
    "healthy": "Healthy",
    "fault": "Fault found",
    "failed": "Not diagnosed",
}


@dataclass(frozen=True, eq=False)
class WeldView:
    """What the fault report shows of one weld.

    ``time_s`` [s]; ``recording`` and ``model`` map signals to SI values on that time base
    (the model of ``supply_pressure_pa`` is the machine sheet's constant, a scalar or an
    array); ``phases`` maps each phase to (start_s, end_s) [s]. ``diagnosis`` is None when
    the weld failed, and ``error`` then says why.
    """

    weld_id: str
    component: str
    source: str
    time_s: np.ndarray
    recording: dict[str, np.ndarray]
    model: dict[str, np.ndarray]
    diagnosis: Diagnosis | None
    phases: dict[str, tuple[float, float]]
    error: str | None = None

    @property
    def status(self) -> str:
        """``healthy``, ``fault`` or ``failed``."""
        return "failed" if self.diagnosis is None else self.diagnosis.status


def write_diagnosis_report(
    views: list[WeldView], path: str | Path, title: str = "lfwbatch fault diagnosis"
) -> Path:
    """Write the fault report of ``views`` (one section per weld) to ``path`` atomically;
    returns the path."""
    return write_html("diagnosis.html", path, **diagnosis_context(views, title))


def diagnosis_context(views: list[WeldView], title: str) -> dict:
    """The template context of the fault report (plots rendered)."""
    if not views:
        raise LfwError("the fault report needs at least one weld")
    welds = [_weld_context(k, _checked(v)) for k, v in enumerate(views, start=1)]
    counts = {s: sum(w["status"] == s for w in welds) for s in HEADLINES}
    return {"title": title, "welds": welds, "counts": counts, "headlines": HEADLINES}


# ------------------------------------------------------------------------------- checks
def _checked(v: WeldView) -> WeldView:
    where = f"fault report, weld {v.weld_id!r}"
    if v.diagnosis is None:
        if not v.error:
            raise LfwError(f"{where}: a weld without a diagnosis needs the error that stopped it")
        return v
    n = np.shape(v.time_s)
    if len(n) != 1 or np.shape(v.diagnosis.time_s) != n:
        raise LfwError(
            f"{where}: time_s {np.shape(v.time_s)} and the diagnosis's time base "
            f"{np.shape(v.diagnosis.time_s)} must be one 1-D array length"
        )
    for name, arrays in (("recording", v.recording), ("model", v.model)):
        for signal, values in arrays.items():
            shape = np.shape(values)
            if shape not in ((), n):
                raise LfwError(
                    f"{where}: {name} of {signal} has shape {shape}, expected {n} like time_s"
                )
    return v


# ------------------------------------------------------------------------------ context
def _weld_context(k: int, v: WeldView) -> dict:
    base = {
        "anchor": f"weld-{k}",
        "weld_id": v.weld_id,
        "component": v.component,
        "source": v.source,
        "status": v.status,
        "headline": HEADLINES[v.status],
    }
    d = v.diagnosis
    if d is None:
        return {**base, "error": v.error, "rows": [], "signals": [], "facts": _facts(v)}
    order = _signal_order(d)
    rows, signals = [], []
    for i, signal in enumerate(order, start=1):
        det = d.signals[signal]
        anchor = f"weld-{k}-sig-{i}"
        rows.append(_row(det, anchor))
        signals.append(
            {
                "anchor": anchor,
                "signal": signal,
                "label": signal_label(signal),
                "tripped": det.tripped,
                "peak_ratio": det.peak_ratio,
                "spike_peak_ratio": det.spike_peak_ratio,
                "spike": det.spike_detected,
                "plot": _signal_plot(v, det),
            }
        )
    return {
        **base,
        "error": None,
        "diagnosis": d.diagnosis,
        "action": d.action,
        "fault_case": d.fault_case,
        "tripped": [signal_label(s) for s in d.tripped],
        "candidates": list(d.candidates),
        "unmonitored": list(d.unmonitored),
        "rows": rows,
        "signals": signals,
        "facts": _facts(v),
    }


def _signal_order(d: Diagnosis) -> list[str]:
    """Tripped signals in order of their first trip, then the others in contract order."""
    first = [s for s in d.tripped if s in d.signals]
    first += [s for s, det in d.signals.items() if det.tripped and s not in first]
    return first + [s for s in signal_order(list(d.signals)) if s not in first]


def _row(det: SignalDetection, anchor: str) -> dict:
    how = [name for name, on in (("level", det.level_fault), ("spike", det.spike_detected)) if on]
    return {
        "anchor": anchor,
        "signal": det.signal,
        "label": signal_label(det.signal),
        "tripped": det.tripped,
        "detectors": " + ".join(how),
        "first_trip_s": det.first_trip_s,
        "phase": None if det.first_trip_phase is None else det.first_trip_phase.replace("_", " "),
        "peak_ratio": det.peak_ratio,
        "spike": det.spike_detected,
        "spike_peak_ratio": det.spike_peak_ratio,
    }


def _facts(v: WeldView) -> list[tuple[str, str]]:
    facts = [("component", v.component), ("source", v.source)]
    t = np.asarray(v.time_s, dtype=np.float64)
    if t.ndim == 1 and t.size >= 2:
        facts.append(("duration", f"{t[-1] - t[0]:.2f} s"))
        facts.append(("samples", f"{t.size} at {(t.size - 1) / (t[-1] - t[0]):.0f} Hz"))
    return facts


# -------------------------------------------------------------------------------- plots
def _signal_plot(v: WeldView, det: SignalDetection) -> fg.Plot:
    """The four panels (five with the spike detector) of one signal, on one time axis."""
    spike = det.spike_detected
    width, height = TRIPPED_SIZE if det.tripped else HEALTHY_SIZE
    ratios = [3.0, 3.0, 1.2, 1.2] + ([2.2] if spike else [])
    fig, axes = fg.new_figure(
        width,
        height + (SPIKE_PANEL_IN if spike else 0.0),
        nrows=len(ratios),
        sharex=True,
        height_ratios=ratios,
    )
    ax = axes[:, 0]
    signal = det.signal
    scale, unit = display_scale(signal)
    n = np.asarray(v.time_s).size
    recorded = v.recording.get(signal)
    modelled = v.model.get(signal)
    series = [det.residual, det.limit, det.trip, det.fault, det.spike_trip, det.spike_fault]
    if spike:
        series += [det.spike_value, det.spike_limit]
    have_overlay = recorded is not None and modelled is not None
    if have_overlay:
        series += [np.broadcast_to(recorded, n), np.broadcast_to(modelled, n)]
    t, thin = fg.minmax_decimate(v.time_s, series, MAX_POINTS)
    residual, limit, trip, fault, s_trip, s_fault = thin[:6]

    if have_overlay:
        rec, mod = thin[-2:]
        ax[0].plot(t, rec * scale, color=fg.RECORDING, linewidth=0.8, label="recording")
        ax[0].plot(t, mod * scale, color=fg.MODEL, linewidth=0.8, linestyle="--", label="model")
    else:
        ax[0].text(0.5, 0.5, "recording or model not available", transform=ax[0].transAxes,
                   ha="center", va="center", fontsize=9)
    ax[0].set_ylabel(f"signal [{unit}]", fontsize=8)

    ax[1].fill_between(t, -limit * scale, limit * scale, color=fg.LIMIT, alpha=0.18,
                       linewidth=0, label="± limit")
    ax[1].plot(t, limit * scale, color=fg.LIMIT, linewidth=0.7)
    ax[1].plot(t, -limit * scale, color=fg.LIMIT, linewidth=0.7)
    ax[1].plot(t, residual * scale, color="#222222", linewidth=0.6, label="residual")
    ax[1].set_ylabel(f"residual [{unit}]", fontsize=8)

    _step(ax[2], t, trip, s_trip, spike, "limit trip")
    _step(ax[3], t, fault, s_fault, spike, "fault")

    if spike:
        value, s_limit = thin[6:8]
        ax[4].fill_between(t, 0, s_limit * scale, color=SPIKE, alpha=0.15, linewidth=0,
                           label="spike limit")
        ax[4].plot(t, value * scale, color=SPIKE, linewidth=0.6, label="spike detector")
        ax[4].set_ylabel(f"[{unit}/s]" if unit not in ("–", "") else "[1/s]", fontsize=8)
        ax[4].set_ylim(bottom=0.0)

    for a in ax:
        _shade_phases(a, v.phases)
        if det.first_trip_s is not None:
            a.axvline(det.first_trip_s, color=fg.ALARM, linewidth=1.0, linestyle=":")
    _label_phases(ax[0], v.phases)
    if det.first_trip_s is not None:
        ax[1].plot([], [], color=fg.ALARM, linewidth=1.0, linestyle=":", label="first fault")
    for a in ax[:2].tolist() + ([ax[4]] if spike else []):
        a.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    ax[-1].set_xlabel("time [s]", fontsize=9)
    ax[-1].set_xlim(float(t[0]), float(t[-1]))
    state = "FAULT" if det.tripped else "within limits"
    fig.suptitle(
        fg.mpl_text(f"{signal_label(signal)} ({signal}): {state}, weld {v.weld_id}", 110),
        fontsize=10,
        x=0.01,
        ha="left",
        color=fg.ALARM if det.tripped else "#1d232b",
    )
    alt = (
        f"{signal_label(signal)} ({signal}) of weld {v.weld_id}, {state}: recording vs model, "
        f"residual with its limit, limit trips and fault detection"
        + (", and the spike detector" if spike else "")
    )
    return fg.embed(fig, alt)


def _step(ax: Axes, t: np.ndarray, level: np.ndarray, spike: np.ndarray, show_spike: bool,
          name: str) -> None:
    """A 0/1 panel: the level detector filled, the spike detector as a line."""
    ax.fill_between(t, 0, level, color=fg.ALARM, alpha=0.55, linewidth=0, label=f"{name} (level)")
    ax.plot(t, level, color=fg.ALARM, linewidth=0.6)
    if show_spike or spike.any():
        ax.plot(t, spike, color=SPIKE, linewidth=0.8, label=f"{name} (spike)")
    ax.set_ylim(-0.1, 1.25)
    ax.set_yticks([0, 1])
    ax.set_ylabel(name, fontsize=8)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)


def _phase_spans(phases: dict[str, tuple[float, float]]) -> list[tuple[str, float, float]]:
    return [(p, float(phases[p][0]), float(phases[p][1])) for p in PHASES if p in phases]


def _shade_phases(ax: Axes, phases: dict[str, tuple[float, float]]) -> None:
    for i, (_, lo, hi) in enumerate(_phase_spans(phases)):
        ax.axvspan(lo, hi, color=_PHASE_SHADE[i % 2], linewidth=0, zorder=0)
        ax.axvline(lo, color="#aab2bd", linewidth=0.5, zorder=0.5)


def _label_phases(ax: Axes, phases: dict[str, tuple[float, float]]) -> None:
    """Phase names above the top panel; a name too long for its phase is left out."""
    spans = _phase_spans(phases)
    if not spans:
        return
    t0, t1 = spans[0][1], spans[-1][2]
    width_px = ax.figure.get_figwidth() * ax.figure.dpi * 0.8
    where = blended_transform_factory(ax.transData, ax.transAxes)
    for name, lo, hi in spans:
        text = name.replace("_", " ")
        if (hi - lo) / max(t1 - t0, 1e-12) * width_px < 5.5 * len(text):
            continue
        ax.text((lo + hi) / 2, 1.02, text, transform=where, ha="center", va="bottom",
                fontsize=7, color="#5b6573")
