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
lower. The plots are SVG the report writes itself (:mod:`lfwbatch.report.timeplot`), at
the page's width: a weld of 15 signals draws in 0.09-0.17 s of CPU, where matplotlib took
2.6-2.9 s.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import numpy as np

from lfwbatch.channels import PHASES
from lfwbatch.errors import LfwError
from lfwbatch.limits.detect import SignalDetection
from lfwbatch.limits.diagnose import Diagnosis, label
from lfwbatch.metrics.summary import signal_order
from lfwbatch.report.pages import page_names, pages_folder
from lfwbatch.report.plot import ALARM, INK, LIMIT, MODEL, RECORDING, Plot, data_uri
from lfwbatch.report.render import write_html
from lfwbatch.report.timeplot import Band, Line, Panel, minmax_decimate, time_panels
from lfwbatch.report.units import display_scale

#: Points kept per plotted trace (min/max decimation).
MAX_POINTS = 2000
#: Plot sizes [px]: a tripped signal's panels, a healthy signal's (lower), a quiet
#: signal's (never above a limit: no trip panels, whose lines would stay at 0); 1152 px is
#: the page's content width (the stylesheet's 1240 px less the margins).
TRIPPED_SIZE = (1152, 614)
HEALTHY_SIZE = (1152, 422)
QUIET_SIZE = (1152, 317)
#: Extra height [px] of the spike detector's panel.
SPIKE_PANEL_PX = 125
#: Longest plot title [characters] (the plot's width at its title's size).
TITLE_CHARS = 150
SPIKE = "#7b3294"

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
    for k, (v, name) in enumerate(zip(checked, names, strict=True), start=1):
        weld = _weld_context(k, v)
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
def _weld_context(k: int, v: WeldView) -> dict:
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
                "plot": _signal_plot(v, det),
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
def _signal_plot(v: WeldView, det: SignalDetection) -> Plot:
    """The panels of one signal on one time axis: recording vs model, the residual in its
    limits, then the level and the spike detector's trips and faults (left out for a quiet
    signal, one never above a limit: lines at 0 tell nothing), and the spike detector's
    own signal where it found a fault."""
    spike = det.spike_detected
    steps = bool(det.trip.any() or det.spike_trip.any())
    signal = det.signal
    n = np.asarray(v.time_s).size
    series = [det.residual, det.limit, det.trip, det.fault, det.spike_trip, det.spike_fault]
    series += [det.spike_value, det.spike_limit] if spike else []
    overlay = signal in v.recording and signal in v.model
    if overlay:
        series += [np.broadcast_to(v.recording[signal], n), np.broadcast_to(v.model[signal], n)]
    t, thin = minmax_decimate(v.time_s, series, MAX_POINTS)
    marked = det.first_trip_s is not None
    panels = [
        _signal_panel(thin[-2:] if overlay else None, signal),
        _residual_panel(thin[0], thin[1], signal, marked),
    ]
    ratios = [3.0, 3.0]
    if steps:
        panels += [
            _step(thin[2], thin[4], spike, "limit trip"),
            _step(thin[3], thin[5], spike, "fault"),
        ]
        ratios += [1.2, 1.2]
    if spike:
        panels.append(_spike_panel(thin[6], thin[7], signal))
        ratios.append(2.2)
    width, height = TRIPPED_SIZE if det.tripped else HEALTHY_SIZE if steps else QUIET_SIZE
    height += SPIKE_PANEL_PX if spike else 0
    state = "FAULT" if det.tripped else "within limits"
    title = f"{_initial(label(signal))} ({signal}): {state}, weld {v.weld_id}"
    if len(title) > TITLE_CHARS:  # a long weld id, which the page's heading gives whole
        title = title[: TITLE_CHARS - 1] + "…"
    svg = time_panels(
        t, panels, ratios, (width, height), title,
        ALARM if det.tripped else INK, _phase_spans(v.phases), det.first_trip_s,
    )  # fmt: skip
    alt = (
        f"{_initial(label(signal))} ({signal}) of weld {v.weld_id}, {state}: recording vs model, "
        + (
            "residual with its limit, limit trips and fault detection"
            if steps
            else "residual with its limit, never above it"
        )
        + (", and the spike detector" if spike else "")
    )
    return Plot(data_uri(svg.encode("utf-8"), "image/svg+xml"), alt, width, height)


def _signal_panel(pair: list[np.ndarray] | None, signal: str) -> Panel:
    """Panel 1: recording vs model [display unit]."""
    scale, unit = display_scale(signal)
    if pair is None:
        return Panel([], f"signal [{unit}]", note="recording or model not available")
    return Panel(
        [
            Line(pair[0] * scale, RECORDING, 0.9, "recording"),
            Line(pair[1] * scale, MODEL, 0.9, "model", dash="4 2"),
        ],
        f"signal [{unit}]",
    )


def _residual_panel(residual: np.ndarray, limit: np.ndarray, signal: str, marked: bool) -> Panel:
    """Panel 2: the residual within ± its limit [display unit]; ``marked``: the legend
    names the first fault's dotted line."""
    scale, unit = display_scale(signal)
    items: list[Line | Band] = [
        Band(-limit * scale, limit * scale, LIMIT, 0.18, "± limit"),
        Line(limit * scale, LIMIT, 0.7),
        Line(-limit * scale, LIMIT, 0.7),
        Line(residual * scale, "#222222", 0.6, "residual"),
    ]
    if marked:
        items.append(Line(np.full(residual.shape, np.nan), ALARM, 1.0, "first fault", "1.5 2.5"))
    return Panel(items, f"residual [{unit}]")


def _spike_panel(value: np.ndarray, limit: np.ndarray, signal: str) -> Panel:
    """Panel 5: the spike detector's signal under its own limit [display unit / s]."""
    scale, unit = display_scale(signal)
    per_s = f"{unit}/s" if unit not in ("–", "") else "1/s"
    return Panel(
        [
            Band(np.zeros_like(limit), limit * scale, SPIKE, 0.15, "spike limit"),
            Line(value * scale, SPIKE, 0.6, "spike detector"),
        ],
        f"spike detector [{per_s}]",
        bottom=0.0,
    )


def _step(level: np.ndarray, spike: np.ndarray, show_spike: bool, name: str) -> Panel:
    """A 0/1 panel: the level detector filled, the spike detector as a line."""
    items: list[Line | Band] = [
        Band(np.zeros_like(level), level, ALARM, 0.55, f"{name} (level)"),
        Line(level, ALARM, 0.6),
    ]
    if show_spike or spike.any():
        items.append(Line(spike, SPIKE, 0.8, f"{name} (spike)"))
    return Panel(items, name, y_range=(-0.1, 1.25), y_ticks=(0.0, 1.0))


def _initial(words: str) -> str:
    """``words`` with a capital first letter, the rest as written ("actuator C1 pressure"
    → "Actuator C1 pressure"; str.capitalize would lower the C)."""
    return words[:1].upper() + words[1:]


def _phase_spans(phases: dict[str, tuple[float, float]]) -> list[tuple[str, float, float]]:
    return [(p, float(phases[p][0]), float(phases[p][1])) for p in PHASES if p in phases]
