"""The HTML fault report of ``lfwbatch diagnose`` (issue 6 item 6, thesis section 6.3).

A batch report is a summary page (the ``--report`` path: every weld with its status,
diagnosis and tripped signals) linking one page per weld, written in the folder beside it
named after it (``faults.html`` → ``faults/``, page names from the weld ids). Every page
is self-contained and opens offline; a nightly archive of 165 welds is 165 small pages,
not one page of 165 inline plots. Pages of welds no longer in the batch are removed.

Per weld: the diagnosis and its action at the top, in the operator's words (healthy in
green, fault in red, a weld that could not be diagnosed in grey with its error; a signal
whose residual crossed its limit without becoming a fault says why: the longest crossing
against the persistence); the trip table like thesis Table 10, a tripped signal marked as
leading the diagnosed fault or following it; then for every monitored signal, tripped ones first, the
thesis's four panels on one time axis (figures 61-72): recording vs model, the residual
within ± its limit, the limit trips and the fault detection after persistence, with the
weld phases shaded. A signal whose spike detector (thesis 6.3.4) fired gets a fifth panel
with the detector's signal and its own limit; panels 3 and 4 show both detectors.

Traces are thinned by min/max decimation (no spike is lost) and healthy signals are drawn
lower, so a weld of 15 signals renders in a few seconds and the file stays small. Plots
are drawn at the page's width.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory

from lfwbatch.channels import PHASES
from lfwbatch.errors import LfwError
from lfwbatch.limits.detect import SignalDetection
from lfwbatch.limits.diagnose import Diagnosis, label
from lfwbatch.metrics.summary import signal_order
from lfwbatch.report import figures as fg
from lfwbatch.report.pages import page_names, pages_folder
from lfwbatch.report.render import write_html
from lfwbatch.report.units import display_scale

#: Points kept per plotted trace (min/max decimation).
MAX_POINTS = 2000
#: Figure sizes [in]: a tripped signal's panels, a healthy signal's (lower), a quiet
#: signal's (never above a limit: no trip panels, whose lines would stay at 0); 12 in at
#: 96 dpi is the page's content width (the stylesheet's 1240 px less the margins).
TRIPPED_SIZE = (12.0, 6.4)
HEALTHY_SIZE = (12.0, 4.4)
QUIET_SIZE = (12.0, 3.3)
#: Extra height [in] of the spike detector's panel.
SPIKE_PANEL_IN = 1.3
#: Fixed margins [in]: left (tick labels, y label), right (legends), top (title, phase
#: names), bottom (time axis). Fixed rather than constrained layout: twice as fast.
MARGINS_IN = (0.85, 1.55, 0.55, 0.5)
SPIKE = "#7b3294"
PHASE_SHADE = "#eceff4"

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
    """Write the fault report of ``views``: the summary page at ``path`` and one page per
    weld in :func:`pages_folder` (each atomically); returns the summary's path."""
    path = Path(path)
    if not views:
        raise LfwError("the fault report needs at least one weld")
    checked = [_checked(v) for v in views]
    folder = pages_folder(path)
    names = page_names([v.weld_id for v in checked])
    welds = []
    figures = _Figures()
    for k, (v, name) in enumerate(zip(checked, names, strict=True), start=1):
        weld = _weld_context(k, v, figures)
        weld["href"] = f"{quote(folder.name)}/{quote(name)}"
        back = f"../{quote(path.name)}"
        write_html("diagnosis_weld.html", folder / name, title=f"Weld {v.weld_id}", weld=weld,
                   back=back, summary_title=title)  # fmt: skip
        welds.append({key: value for key, value in weld.items() if key != "signals"})
    for old in folder.glob("*.html"):
        if old.name not in names:
            old.unlink()
    counts = {s: sum(w["status"] == s for w in welds) for s in HEADLINES}
    return write_html(
        "diagnosis.html", path, title=title, welds=welds, counts=counts, headlines=HEADLINES,
        pages=folder.name,
    )  # fmt: skip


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
            f"{np.shape(v.diagnosis.time_s)} must be 1-D arrays of one length"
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
def _weld_context(k: int, v: WeldView, figures: _Figures) -> dict:
    base = {
        "anchor": f"weld-{k}",
        "weld_id": v.weld_id,
        "component": v.component,
        "source": v.source,
        "status": v.status,
        "headline": HEADLINES[v.status],
        "facts": _facts(v),
        "error": v.error,
        "tripped": [],
        "tripped_summary": "–",
        "crossings": [],
        "rows": [],
        "signals": [],
    }
    d = v.diagnosis
    if d is None:
        return base
    order = _signal_order(d)
    rows, signals = [], []
    for i, signal in enumerate(order, start=1):
        det = d.signals[signal]
        anchor = f"sig-{i}"
        rows.append(_row(det, anchor, trip_role(d, signal)))
        signals.append(
            {
                "anchor": anchor,
                "signal": signal,
                "label": _initial(label(signal)),
                "tripped": det.tripped,
                "peak_ratio": det.peak_ratio,
                "spike_peak_ratio": det.spike_peak_ratio,
                "spike": det.spike_detected,
                "plot": _signal_plot(v, det, figures),
            }
        )
    return {
        **base,
        "error": None,
        "diagnosis": d.diagnosis,
        "action": d.action,
        "fault_case": d.fault_case,
        "tripped": [label(s) for s in d.tripped],
        "tripped_summary": tripped_summary(d),
        "crossings": crossings(d, v.time_s),
        "candidates": list(d.candidates),
        "unmonitored": list(d.unmonitored),
        "rows": rows,
        "signals": signals,
    }


def _signal_order(d: Diagnosis) -> list[str]:
    """Tripped signals in order of their first trip, then the others in contract order."""
    first = [s for s in d.tripped if s in d.signals]
    return first + [s for s in signal_order(list(d.signals)) if s not in first]


def trip_role(d: Diagnosis, signal: str) -> str | None:
    """How a tripped signal stands in the fault: ``leads`` (a leading signal of the
    diagnosed fault's signature) or ``follows`` (tripped as the fault spread); for an
    unknown pattern ``first`` (the first to trip) or ``later``. None: it did not trip."""
    if signal not in d.tripped:
        return None
    if d.fault_case is not None:
        return "leads" if signal in d.leading else "follows"
    return "first" if signal == d.tripped[0] else "later"


def tripped_summary(d: Diagnosis) -> str:
    """The tripped signals in a few words: the leading ones by name, the others counted."""
    if not d.tripped:
        return "–"
    lead = [s for s in d.tripped if trip_role(d, s) in ("leads", "first")]
    rest = len(d.tripped) - len(lead)
    word = "leading" if d.fault_case is not None else "first"
    text = f"{', '.join(label(s) for s in lead)} ({word})" if lead else ""
    if rest:
        more = f"{rest} following" if d.fault_case is not None else f"{rest} later"
        text = f"{text}; {more}" if text else more
    return text


def crossings(d: Diagnosis, time_s: np.ndarray) -> list[str]:
    """Why each signal whose residual crossed a limit is no fault: its longest crossing
    [ms] is shorter than the persistence a fault needs (thesis 6.3.1)."""
    t = np.asarray(time_s, dtype=np.float64)
    if d.settings is None or t.size < 2 or not t[-1] > t[0]:
        return []
    rate_hz = (t.size - 1) / (t[-1] - t[0])
    out = []
    for signal in signal_order(list(d.signals)):
        det = d.signals[signal]
        for kind, ratio, faulted, persistence_s, what in (
            ("level", det.peak_ratio, det.level_fault, d.settings.persistence_s, "its limit"),
            ("spike", det.spike_peak_ratio, det.spike_detected,
             d.settings.spike_persistence_s, "its spike limit"),
        ):  # fmt: skip
            if ratio > 1.0 and not faulted:
                longest_ms = 1e3 * det.longest_trip_s(rate_hz, kind)
                out.append(
                    f"{_initial(label(signal))} crossed {what} (peak {ratio:.2f} × the "
                    f"limit) for {longest_ms:.1f} ms, shorter than the "
                    f"{1e3 * persistence_s:g} ms persistence, so it is no fault."
                )
    return out


def _row(det: SignalDetection, anchor: str, role: str | None) -> dict:
    how = [name for name, on in (("level", det.level_fault), ("spike", det.spike_detected)) if on]
    return {
        "anchor": anchor,
        "signal": det.signal,
        "label": _initial(label(det.signal)),
        "tripped": det.tripped,
        "role": role,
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
    if t.ndim == 1 and t.size >= 2 and t[-1] > t[0]:
        facts.append(("duration", f"{t[-1] - t[0]:.2f} s"))
        facts.append(("samples", f"{t.size} at {(t.size - 1) / (t[-1] - t[0]):.0f} Hz"))
    return facts


# -------------------------------------------------------------------------------- plots
class _Figures:
    """The signal figures of one report, one per layout (tripped or not, with the trip
    panels or not, with the spike panel or not), made on first use and cleared for the
    next signal of that layout (:func:`~lfwbatch.report.figures.clear_data`): the pixels
    are those of a new figure (``tests/report/test_report_diagnosis.py``), a figure's
    set-up and its ticks are made once instead of per signal."""

    def __init__(self) -> None:
        self._made: dict[tuple[bool, bool, bool], tuple[Figure, np.ndarray]] = {}

    def panels(self, tripped: bool, steps: bool, spike: bool) -> tuple[Figure, np.ndarray]:
        """The figure and its column of axes for this layout, empty."""
        key = (tripped, steps, spike)
        if key in self._made:
            fg.clear_data(self._made[key][0])
        else:
            self._made[key] = _new_panels(tripped, steps, spike)
        return self._made[key]


def _new_panels(tripped: bool, steps: bool, spike: bool) -> tuple[Figure, np.ndarray]:
    width, height = TRIPPED_SIZE if tripped else HEALTHY_SIZE if steps else QUIET_SIZE
    ratios = [3.0, 3.0] + ([1.2, 1.2] if steps else []) + ([2.2] if spike else [])
    height += SPIKE_PANEL_IN if spike else 0.0
    fig, axes = fg.new_figure(
        width, height, nrows=len(ratios), sharex=True, height_ratios=ratios, layout=None
    )
    left, right, top, bottom = MARGINS_IN
    fig.subplots_adjust(
        left=left / width,
        right=1.0 - right / width,
        top=1.0 - top / height,
        bottom=bottom / height,
        hspace=0.2,
    )
    return fig, axes[:, 0]


def _signal_plot(v: WeldView, det: SignalDetection, figures: _Figures) -> fg.Plot:
    """The panels of one signal on one time axis: recording vs model, the residual in its
    limits, then the level and the spike detector's trips and faults (left out for a quiet
    signal, one never above a limit: lines at 0 tell nothing), and the spike detector's
    own signal where it found a fault."""
    spike = det.spike_detected
    steps = bool(det.trip.any() or det.spike_trip.any())
    signal = det.signal
    fig, ax = figures.panels(det.tripped, steps, spike)
    n = np.asarray(v.time_s).size
    series = [det.residual, det.limit, det.trip, det.fault, det.spike_trip, det.spike_fault]
    series += [det.spike_value, det.spike_limit] if spike else []
    overlay = signal in v.recording and signal in v.model
    if overlay:
        series += [np.broadcast_to(v.recording[signal], n), np.broadcast_to(v.model[signal], n)]
    t, thin = fg.minmax_decimate(v.time_s, series, MAX_POINTS)

    _signal_panel(ax[0], t, thin[-2:] if overlay else None, signal)
    _residual_panel(ax[1], t, thin[0], thin[1], signal)
    if steps:
        _step(ax[2], t, thin[2], thin[4], spike, "limit trip")
        _step(ax[3], t, thin[3], thin[5], spike, "fault")
    if spike:
        _spike_panel(ax[-1], t, thin[6], thin[7], signal)
    for a in ax:
        _shade_phases(a, v.phases)
        if det.first_trip_s is not None:
            a.axvline(det.first_trip_s, color=fg.ALARM, linewidth=1.0, linestyle=":")
    _label_phases(ax[0], v.phases)
    if det.first_trip_s is not None:
        ax[1].plot([], [], color=fg.ALARM, linewidth=1.0, linestyle=":", label="first fault")
    for a in ax[:2].tolist() + ([ax[-1]] if spike else []):
        a.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    ax[-1].set_xlabel("time [s]", fontsize=9)
    if t.size >= 2 and t[-1] > t[0]:
        ax[-1].set_xlim(float(t[0]), float(t[-1]))
    state = "FAULT" if det.tripped else "within limits"
    fig.suptitle(
        fg.mpl_text(f"{_initial(label(signal))} ({signal}): {state}, weld {v.weld_id}", 110),
        fontsize=10,
        x=0.01,
        ha="left",
        color=fg.ALARM if det.tripped else "#1d232b",
    )
    alt = (
        f"{_initial(label(signal))} ({signal}) of weld {v.weld_id}, {state}: recording vs model, "
        + (
            "residual with its limit, limit trips and fault detection"
            if steps
            else "residual with its limit, never above it"
        )
        + (", and the spike detector" if spike else "")
    )
    return fg.embed(fig, alt)


def _signal_panel(ax: Axes, t: np.ndarray, pair: list[np.ndarray] | None, signal: str) -> None:
    """Panel 1: recording vs model [display unit]."""
    if pair is not None:
        fg.overlay(ax, t, pair[0], pair[1], signal)
        ax.set_xlabel("")
    else:
        ax.text(
            0.5,
            0.5,
            "recording or model not available",
            transform=ax.transAxes,
            ha="center",
            va="center",
            fontsize=9,
        )
    ax.set_ylabel(f"signal [{display_scale(signal)[1]}]", fontsize=8)


def _residual_panel(
    ax: Axes, t: np.ndarray, residual: np.ndarray, limit: np.ndarray, signal: str
) -> None:
    """Panel 2: the residual within ± its limit [display unit]."""
    scale, unit = display_scale(signal)
    ax.fill_between(
        t, -limit * scale, limit * scale, color=fg.LIMIT, alpha=0.18, linewidth=0, label="± limit"
    )
    ax.plot(t, limit * scale, color=fg.LIMIT, linewidth=0.7)
    ax.plot(t, -limit * scale, color=fg.LIMIT, linewidth=0.7)
    ax.plot(t, residual * scale, color="#222222", linewidth=0.6, label="residual")
    ax.set_ylabel(f"residual [{unit}]", fontsize=8)


def _spike_panel(
    ax: Axes, t: np.ndarray, value: np.ndarray, limit: np.ndarray, signal: str
) -> None:
    """Panel 5: the spike detector's signal under its own limit [display unit / s]."""
    scale, unit = display_scale(signal)
    ax.fill_between(t, 0, limit * scale, color=SPIKE, alpha=0.15, linewidth=0, label="spike limit")
    ax.plot(t, value * scale, color=SPIKE, linewidth=0.6, label="spike detector")
    per_s = f"{unit}/s" if unit not in ("–", "") else "1/s"
    ax.set_ylabel(f"spike detector [{per_s}]", fontsize=8)
    ax.set_ylim(bottom=0.0)


def _step(
    ax: Axes, t: np.ndarray, level: np.ndarray, spike: np.ndarray, show_spike: bool, name: str
) -> None:
    """A 0/1 panel: the level detector filled, the spike detector as a line."""
    ax.fill_between(t, 0, level, color=fg.ALARM, alpha=0.55, linewidth=0, label=f"{name} (level)")
    ax.plot(t, level, color=fg.ALARM, linewidth=0.6)
    if show_spike or spike.any():
        ax.plot(t, spike, color=SPIKE, linewidth=0.8, label=f"{name} (spike)")
    ax.set_ylim(-0.1, 1.25)
    ax.set_yticks([0, 1])
    ax.set_ylabel(name, fontsize=8)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)


def _initial(words: str) -> str:
    """``words`` with a capital first letter, the rest as written ("actuator C1 pressure"
    → "Actuator C1 pressure"; str.capitalize would lower the C)."""
    return words[:1].upper() + words[1:]


def _phase_spans(phases: dict[str, tuple[float, float]]) -> list[tuple[str, float, float]]:
    return [(p, float(phases[p][0]), float(phases[p][1])) for p in PHASES if p in phases]


def _shade_phases(ax: Axes, phases: dict[str, tuple[float, float]]) -> None:
    """Every other phase shaded and each boundary drawn, as two artists (fast to draw)."""
    spans = _phase_spans(phases)
    if not spans:
        return
    where = blended_transform_factory(ax.transData, ax.transAxes)
    shaded = [[(lo, 0), (hi, 0), (hi, 1), (lo, 1)] for _, lo, hi in spans[1::2]]
    ax.add_collection(
        PolyCollection(
            shaded, facecolors=PHASE_SHADE, edgecolors="none", transform=where, zorder=0
        ),
        autolim=False,
    )
    edges = [lo for _, lo, _ in spans[1:]]
    ax.vlines(edges, 0, 1, colors="#aab2bd", linewidth=0.5, transform=where, zorder=0.5)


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
        ax.text(
            (lo + hi) / 2,
            1.02,
            text,
            transform=where,
            ha="center",
            va="bottom",
            fontsize=7,
            color="#5b6573",
        )
