"""One machine's prediction: its welds in time order, trend, limit, forecast and status.

Statuses (the ``--json`` ``status``):

- ``out_of_limit``: the robust trend of the latest weld is at or above the limit; the
  thesis's out-of-limit notification (Table 9: notify the mechanical engineer to confirm
  the fault; maintenance and engineer mitigate the high probability of a fault);
- ``warning``: a confident forecast (:mod:`lfwbatch.predict.forecast`, and the trend at
  least :data:`MIN_PROGRESS` of the way to the limit) puts the crossing
  within the horizon: a fraction of the machine's history (default 20 %) in welds, or a
  number of days (default 30), whichever comes later (a warning is never given for less
  than either); or the limit would be learnt but the baseline itself trends (below);
- ``ok``: neither, including machines with too short a history to forecast (until the
  baseline is whole ``latest`` is None: there is no healthy reference to measure from).

The limit (:class:`LimitSpec`): given by the site (``--limit`` or the machine sheet's
``[prediction] flow_difference_limit``) in l/min of the trended quantity (``trend_l_min``,
the flow difference's change from the baseline beyond its noise floor, see
:mod:`lfwbatch.predict.trend`), or learnt from the machine's healthy history:
:data:`LIMIT_SIGMA` robust standard deviations of the baseline welds' scatter, i.e. the
flow difference has clearly left the band the machine showed when healthy. A learnt limit
is a departure limit, not the flow difference at which a valve goes unstable (that is known
from experience, not from statistics): set the site's value once it is known.

A limit is learnt only from a flat baseline: when the baseline's own drift
(:func:`lfwbatch.predict.trend.baseline_drift`) is at least :data:`DRIFT_LIMIT` robust
scatters, the valve was already wearing during those welds, their scatter holds the wear
(on a synthetic wear trend the learnt limit came out 4 x the change at the instability), so
no limit is learnt and the status is ``warning``: a site limit or a service-log entry after
a valve change is needed. With a site limit the prediction goes on, with a note that the
change is measured from a worn baseline and reads low.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from typing import Any

import numpy as np

from lfwbatch.errors import LfwError
from lfwbatch.predict.forecast import Forecast, ForecastSettings, forecast
from lfwbatch.predict.service import Service, parse_time
from lfwbatch.predict.trend import (
    Alarm,
    Baseline,
    TrendSettings,
    baseline,
    baseline_drift,
    cusum,
    departure,
    trailing_median,
)

#: The learnt limit: this many baseline standard deviations above the baseline [1].
LIMIT_SIGMA = 10.0
#: Usable welds needed after the baseline before a forecast is made.
MIN_FORECAST_WELDS = 12
#: A forecast is confident only once the trend has covered this fraction of the way from
#: the baseline to the limit [1]: extrapolating the observed change more than fourfold is
#: speculation whatever the bootstrap says (it knows the noise, not the model's error).
MIN_PROGRESS = 0.25
#: A baseline that moved this many robust scatters over its welds trends [1]: one of 48
#: independent welds moves about 0.6 (a standard deviation of 0.5 per component); measured
#: on 16 wear-free synthetic machines 0.26-2.3, on 5 synthetic wear trends 33-100
#: (docs/predict.md, section 4).
DRIFT_LIMIT = 6.0
STATUSES = ("ok", "warning", "out_of_limit")
#: The per-weld components whose change from the baseline is trended.
COMPONENTS = ("flow_diff_inphase_l_min", "flow_diff_quadrature_l_min")


@dataclass(frozen=True)
class Horizon:
    """Warn when the crossing lies within ``fraction`` of the history [welds] or ``days``
    [days] or ``welds`` [welds] of the latest weld (the largest of those given)."""

    fraction: float | None = 0.2
    days: float | None = 30.0
    welds: float | None = None

    @classmethod
    def parse(cls, text: str) -> Horizon:
        """``"20%,30d"`` (the default), ``"50"`` welds, ``"14d"``, ``"10%"``, combined with
        commas."""
        values: dict[str, float | None] = {"fraction": None, "days": None, "welds": None}
        for part in (p.strip() for p in text.split(",")):
            m = re.fullmatch(r"(\d+(?:\.\d+)?)\s*(%|d)?", part)
            if not m or float(m.group(1)) <= 0:
                raise LfwError(
                    f"--horizon {text!r}: each part must be a positive number of welds (50), "
                    "a percentage of the history (20%) or days (30d)"
                )
            number, unit = float(m.group(1)), m.group(2)
            key = {"%": "fraction", "d": "days", None: "welds"}[unit]
            values[key] = number / 100.0 if unit == "%" else number
        return cls(**values)

    def describe(self) -> str:
        parts = []
        if self.fraction is not None:
            parts.append(f"{100 * self.fraction:g} % of the history")
        if self.days is not None:
            parts.append(f"{self.days:g} days")
        if self.welds is not None:
            parts.append(f"{self.welds:g} welds")
        return " or ".join(parts)


@dataclass(frozen=True)
class LimitSpec:
    """The site's limit [l/min of ``trend_l_min``] and where it came from (``"--limit"``,
    ``"machine sheet"``), or None: learn it from the healthy history."""

    value: float | None = None
    source: str = "healthy history"

    def __post_init__(self) -> None:
        if self.value is not None and not (math.isfinite(self.value) and self.value > 0):
            raise LfwError(
                f"the flow-difference limit from {self.source} must be a positive number of "
                f"l/min (of trend_l_min, the change from the machine's baseline), got {self.value!r}"
            )


@dataclass(frozen=True)
class PredictSettings:
    """Everything a prediction depends on besides the welds (see the modules)."""

    trend: TrendSettings = field(default_factory=TrendSettings)
    forecast: ForecastSettings = field(default_factory=ForecastSettings)
    horizon: Horizon = field(default_factory=Horizon)
    limit: LimitSpec = field(default_factory=LimitSpec)


#: What a person reads for a status: ``ok`` without a measured change (the healthy
#: baseline not yet whole) is no verdict, so it does not read "ok" beside worn valves.
NO_FORECAST = "no forecast yet"


def status_label(machine: Mapping[str, Any]) -> str:
    """The words shown for a machine's ``--json`` object: its ``status`` with ``_`` as a
    space, or :data:`NO_FORECAST` for ``ok`` while ``latest`` is null."""
    if machine["status"] == "ok" and machine.get("latest") is None:
        return NO_FORECAST
    return str(machine["status"]).replace("_", " ")


@dataclass(frozen=True)
class MachinePrediction:
    """The prediction of one machine (``welds``: its rows in time order, with
    ``weld_index``, ``segment`` and ``trend_l_min`` added)."""

    machine_id: str
    status: str
    limit: float | None
    limit_source: str
    latest: float | None
    forecast_weld: int | None
    forecast_interval: tuple[int | None, int | None]
    forecast_date: str | None
    message: str
    welds: list[dict[str, Any]]
    baseline: Baseline | None
    forecast: Forecast | None
    steps: tuple[int, ...]
    segment_start: int
    baseline_drift: float | None
    baseline_trending: bool

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` object of this machine (the issue's fields, then whether the
        baseline trends and its drift [robust scatters], null until the baseline is whole)."""
        return {
            "machine_id": self.machine_id,
            "status": self.status,
            "limit": self.limit,
            "latest": self.latest,
            "forecast_weld": self.forecast_weld,
            "forecast_interval": list(self.forecast_interval),
            "forecast_date": self.forecast_date,
            "message": self.message,
            "baseline_trending": self.baseline_trending,
            "baseline_drift": self.baseline_drift,
        }


def _moment(row: dict[str, Any]) -> datetime | None:
    try:
        return parse_time(str(row["started_at"])) if row.get("started_at") else None
    except ValueError:
        return None


def _ceil(x: float | None) -> int | None:
    return None if x is None else int(math.ceil(x - 1e-9))


def _welds_per_day(moments: Sequence[datetime]) -> float | None:
    if len(moments) < 2:
        return None
    days = (moments[-1] - moments[0]).total_seconds() / 86400.0
    return (len(moments) - 1) / days if days > 0 else None


def _message(status: str, p: dict[str, Any]) -> str:
    """The notification of an ``out_of_limit`` or a ``warning`` machine (``"trending"``:
    the warning of a baseline that trends, with no site limit)."""
    if status == "trending":
        return (
            f"No healthy limit can be learnt: the machine's first welds already drift (the valve "
            f"A/B flow difference moved {p['drift']:.3g} robust scatters over the {p['welds']} "
            f"baseline welds since {p['since']}; a baseline trends from {DRIFT_LIMIT:g}), so "
            f"the valve may already be wearing (it is {p['latest']:.3g} l/min from that baseline "
            "now); set the site's limit (--limit, or the machine sheet's [prediction] "
            "flow_difference_limit) or, after a valve change, enter it in the service log "
            "(--service-log) so the baseline restarts from the new valves"
        )
    if status == "out_of_limit":
        return (
            f"Out of limit: valve A/B flow difference has moved {p['latest']:.3g} l/min from its "
            f"healthy baseline, over its limit of {p['limit']:.3g} l/min: a high probability of a valve "
            "instability; notify the mechanical engineer to confirm the fault and work with "
            "maintenance to mitigate it (plan a valve service)"
        )
    if p["ahead"] <= 0:  # the fit is at the limit at the latest weld; the median lags
        return (
            f"Valve A/B flow difference is at its limit by the fitted trend, though its median "
            f"over the last welds ({p['latest']:.3g} l/min from the healthy baseline) is still "
            f"under the limit of {p['limit']:.3g} l/min: plan a valve service now"
        )
    high = "later" if p["high"] is None else f"{p['high']}"
    return (
        f"Valve A/B flow difference will reach its limit in about {p['ahead']} welds "
        f"(between {p['low']} and {high}), around {p['date'] or 'an unknown date'}; "
        "plan a valve service"
    )


def predict_machine(
    machine_id: str,
    rows: Sequence[dict[str, Any]],
    services: Sequence[Service] = (),
    settings: PredictSettings | None = None,
    sheet_limit: float | None = None,
) -> MachinePrediction:
    """Predict one machine from its weld rows (any order; each with ``started_at``,
    ``status`` ("ok" for a usable weld) and the :data:`COMPONENTS`)."""
    settings = settings or PredictSettings()
    ts = settings.trend
    ordered = sorted(
        (dict(r) for r in rows),
        key=lambda r: (_moment(r) is None, _moment(r) or datetime.min, str(r.get("weld_id"))),
    )
    mine = [s.at for s in services if s.machine_id == machine_id]
    for i, r in enumerate(ordered):
        r["weld_index"] = i
        m = _moment(r)
        r["segment"] = sum(1 for at in mine if m is not None and m >= at)
        r["trend_l_min"] = None
    last_segment = ordered[-1]["segment"] if ordered else 0
    seg = [r for r in ordered if r["segment"] == last_segment]
    base: Baseline | None = None
    drift: float | None = None
    for k in sorted({r["segment"] for r in ordered}):
        part = [r for r in ordered if r["segment"] == k]
        c1, c2 = (
            np.array([r[key] if r.get("status") == "ok" else np.nan for r in part], dtype=float)
            for key in COMPONENTS
        )
        change = departure(c1, c2, ts)
        base = baseline(change, ts)
        drift = baseline_drift(np.array([r["weld_index"] for r in part]), c1, c2, ts)
        trend = trailing_median(change, ts.trend_window) - base.level
        for r, c, v in zip(part, change, trend, strict=True):
            r["change_l_min"] = float(c) if np.isfinite(c) else None
            r["trend_l_min"] = float(v) if np.isfinite(v) else None
            r["baseline_l_min"] = base.level if np.isfinite(base.level) else None
    usable = [r for r in seg if r.get("status") == "ok"]
    values = np.array([r["change_l_min"] for r in usable], dtype=float)
    base = base if usable else None  # the last segment's
    drift = drift if usable else None
    trending = drift is not None and drift >= DRIFT_LIMIT
    limit, source = _limit(settings.limit, sheet_limit, base, ts.baseline_welds)
    learnt = settings.limit.value is None and sheet_limit is None
    if trending and learnt:
        limit = None  # learnt from worn welds: wear, not health
    whole = base is not None and base.welds >= ts.baseline_welds
    trends = (r["trend_l_min"] for r in reversed(seg) if r["trend_l_min"] is not None)
    latest = next(trends, None) if whole else None
    since = "its last service" if last_segment else "its first weld"
    note = ""
    if trending and not learnt:
        note = (f"; note: its first welds already drift ({drift:.3g} robust scatters over the "
                "baseline), so the change is measured from a worn baseline and reads low")  # fmt: skip
    common = dict(machine_id=machine_id, limit=limit, limit_source=source, latest=latest,
                  welds=ordered, baseline=base, baseline_drift=drift, baseline_trending=trending,
                  segment_start=seg[0]["weld_index"] if seg else 0)  # fmt: skip
    unforecast = dict(forecast_weld=None, forecast_interval=(None, None), forecast_date=None,
                      forecast=None, steps=())  # fmt: skip
    needed = ts.baseline_welds + MIN_FORECAST_WELDS
    if latest is not None and limit is not None and latest >= limit:
        status = "out_of_limit"
        msg = _message(status, {"latest": latest, "limit": limit}) + note
        return MachinePrediction(status=status, message=msg, **unforecast, **common)
    if trending and learnt:
        msg = _message("trending", {"drift": drift, "welds": base.welds, "since": since,
                                    "latest": latest})  # fmt: skip
        return MachinePrediction(status="warning", message=msg, **unforecast, **common)
    if len(usable) < needed or limit is None:
        msg = (
            f"{len(usable)} usable weld(s) since {since}; a forecast needs at least {needed} "
            f"({ts.baseline_welds} for the healthy baseline)"
        )
        if not whole:
            msg = "healthy baseline not complete yet, no change measured: " + msg
        return MachinePrediction(status="ok", message=msg + note, **unforecast, **common)
    t = np.array([r["weld_index"] for r in usable], dtype=float)
    y = values - base.level
    z = y / base.sigma
    alarms = cusum(z, ts.cusum_k, ts.cusum_h, start=min(ts.baseline_welds, z.size))
    alarms_t = [Alarm(int(t[a.change]), int(t[a.alarm]), a.direction) for a in alarms]
    fc = forecast(t, y, limit, alarms_t, settings.forecast)
    last = int(t[-1])
    moments = [m for m in (_moment(r) for r in seg) if m is not None]
    rate = _welds_per_day(moments)

    def date_of(index: float | None) -> str | None:
        if index is None or rate is None or not moments:
            return None
        return (moments[-1] + timedelta(days=(index - last) / rate)).date().isoformat()

    weld = _ceil(fc.weld)
    interval = (_ceil(fc.low), _ceil(fc.high))
    horizon = settings.horizon
    reach = [0.0]
    if horizon.fraction is not None:
        reach.append(horizon.fraction * len(ordered))
    if horizon.welds is not None:
        reach.append(horizon.welds)
    if horizon.days is not None and rate is not None:
        reach.append(horizon.days * rate)
    within = weld is not None and weld - last <= max(reach)
    confident = fc.confident and latest is not None and latest >= MIN_PROGRESS * limit
    status = "warning" if confident and within else "ok"
    if status == "warning":
        msg = _message(status, {"ahead": weld - last, "low": max((interval[0] or last) - last, 0),
                                "high": None if interval[1] is None else interval[1] - last,
                                "date": date_of(weld), "latest": latest, "limit": limit})  # fmt: skip
    elif weld is None:
        msg = (
            f"flow difference moved {latest:.3g} l/min from its baseline (limit {limit:.3g} l/min); "
            "its trend does not reach the limit"
        )
    else:
        head = f"flow difference moved {latest:.3g} l/min from its baseline (limit {limit:.3g} l/min); "
        if confident:
            tail = (f"the forecast reaches the limit in about {weld - last} welds, beyond the "
                    f"horizon of {horizon.describe()}")  # fmt: skip
        elif fc.confident:
            tail = (f"too little growth yet (under {100 * MIN_PROGRESS:.0f} % of the way) for a "
                    f"confident forecast; the fit reaches the limit in about {weld - last} welds")  # fmt: skip
        else:
            tail = (
                f"no clear growth; an uncertain fit reaches the limit in about {weld - last} welds"
            )
        msg = head + tail
    return MachinePrediction(
        status=status,
        message=msg + note,
        forecast_weld=weld,
        forecast_interval=interval,
        forecast_date=date_of(weld),
        forecast=fc,
        steps=fc.fit.steps,
        **common,
    )


def _limit(
    spec: LimitSpec, sheet_limit: float | None, base: Baseline | None, baseline_welds: int
) -> tuple[float | None, str]:
    """(limit [l/min], where it comes from): given, the sheet's, or :data:`LIMIT_SIGMA` times
    the healthy baseline's scatter once the baseline is whole (``baseline_welds``; from fewer
    welds the scatter is no measure: from one weld it is the 1e-9 floor)."""
    if spec.value is not None:
        return spec.value, spec.source
    if sheet_limit is not None:
        return LimitSpec(sheet_limit, "machine sheet").value, "machine sheet"
    if base is None or base.welds < baseline_welds:
        return None, "healthy history"
    return LIMIT_SIGMA * base.sigma, "healthy history"
