"""Archive summary like thesis Table 6: per signal, mean and worst NRMSE and the share of
welds whose AR or PD is outside the thesis's limits (5.2.3.2).

Limits: AR outside 1 ± 10 % (``|AR − 1| > 0.10``), PD outside ±10 % of 360° (``|PD| > 36°``).
Means and maxima leave out welds where a measure is NaN; the out-of-limit shares are over
the welds with a finite AR (or PD) for that signal. A figure with no weld behind it is
``None`` so that the summary is valid JSON.
"""

from __future__ import annotations

import math

import polars as pl

from lfwbatch.channels import MODEL_OUTPUTS, OSCILLATION
from lfwbatch.errors import LfwError
from lfwbatch.metrics.thesis import THESIS_TABLE6

AR_LIMIT = 0.10
PD_LIMIT_DEG = 36.0

_NEEDED = (
    "weld_id",
    "signal",
    "phase",
    "nrmse",
    "nrmse_std",
    "amplitude_ratio",
    "phase_difference_deg",
)


def check_table(table: pl.DataFrame, needed: tuple[str, ...] = _NEEDED) -> None:
    """Raise :class:`LfwError` unless ``table`` has the validation columns ``needed``."""
    missing = [c for c in needed if c not in table.columns]
    if missing:
        raise LfwError(
            f"validation table lacks column(s) {missing}; it has {table.columns}. "
            "Build it with lfwbatch.metrics.validation_frame (or `lfwbatch validate`)."
        )


def phase_rows(table: pl.DataFrame, phase: str = OSCILLATION) -> pl.DataFrame:
    """The rows of one phase, NaN turned into null, after checking for duplicate rows."""
    check_table(table)
    rows = table.filter(pl.col("phase") == phase)
    if rows.height == 0:
        present = sorted(table["phase"].unique().to_list())
        raise LfwError(
            f"validation table has no rows for phase {phase!r}; phases present: {present}"
        )
    dup = rows.group_by("weld_id", "signal").len().filter(pl.col("len") > 1)
    if dup.height:
        first = dup.row(0, named=True)
        raise LfwError(
            f"validation table holds {dup.height} duplicated weld × signal pair(s) in phase "
            f"{phase!r}, for example weld {first['weld_id']!r} signal {first['signal']!r}; "
            "each weld must appear once (was one archive validated twice into one table?)"
        )
    floats = ("nrmse", "nrmse_std", "amplitude_ratio", "phase_difference_deg")
    return rows.with_columns(pl.col(c).cast(pl.Float64).fill_nan(None) for c in floats)


def signal_order(signals: list[str]) -> list[str]:
    """Model outputs in contract order, then any other signal sorted."""
    known = [s for s in MODEL_OUTPUTS if s in signals]
    return known + sorted(set(signals) - set(known))


def per_signal(table: pl.DataFrame, phase: str = OSCILLATION) -> pl.DataFrame:
    """One row per signal: welds, nrmse_mean/max, nrmse_std_mean, worst_weld, AR/PD shares."""
    rows = phase_rows(table, phase)
    ar_out = (pl.col("amplitude_ratio") - 1.0).abs() > AR_LIMIT
    pd_out = pl.col("phase_difference_deg").abs() > PD_LIMIT_DEG
    stats = rows.group_by("signal").agg(
        pl.col("weld_id").n_unique().alias("welds"),
        pl.col("nrmse").mean().alias("nrmse_mean"),
        pl.col("nrmse").max().alias("nrmse_max"),
        pl.col("weld_id").sort_by(pl.col("nrmse").fill_null(-math.inf)).last().alias("worst_weld"),
        pl.col("nrmse_std").mean().alias("nrmse_std_mean"),
        (ar_out.sum() / pl.col("amplitude_ratio").count()).alias("ar_out_of_limits"),
        (pd_out.sum() / pl.col("phase_difference_deg").count()).alias("pd_out_of_limits"),
    )
    order = signal_order(stats["signal"].to_list())
    rank = pl.DataFrame({"signal": order, "_rank": list(range(len(order)))})
    return stats.join(rank, on="signal").sort("_rank").drop("_rank").fill_nan(None)


def worst_welds(table: pl.DataFrame, phase: str = OSCILLATION) -> dict[str, str]:
    """Signal → the weld with the highest NRMSE in ``phase`` (signals with any finite NRMSE)."""
    stats = per_signal(table, phase)
    return {
        r["signal"]: r["worst_weld"]
        for r in stats.iter_rows(named=True)
        if r["nrmse_max"] is not None
    }


def summarize(table: pl.DataFrame, phase: str = OSCILLATION) -> dict:
    """The ``--json`` summary of a validation table in ``phase``.

    ``{"welds": N, "signals": {NAME: {"nrmse_mean", "nrmse_max", "nrmse_std_mean",
    "ar_out_of_limits", "pd_out_of_limits", "thesis_nrmse", ...}}}``: NRMSE as fractions,
    out-of-limit figures as shares of welds, ``thesis_nrmse`` the thesis's mean NRMSE for
    the real LF60 (Table 6) or None where the thesis has none, and the verdicts of
    :func:`signal_verdict` (``nrmse_within_thesis``, ``ar_within_thesis``,
    ``pd_within_thesis``, ``fit_for_limits``).
    """
    stats = per_signal(table, phase)
    welds = phase_rows(table, phase)["weld_id"].n_unique()
    signals = {}
    for r in stats.iter_rows(named=True):
        thesis = THESIS_TABLE6.get(r["signal"])
        signals[r["signal"]] = {
            "nrmse_mean": _num(r["nrmse_mean"]),
            "nrmse_max": _num(r["nrmse_max"]),
            "nrmse_std_mean": _num(r["nrmse_std_mean"]),
            "ar_out_of_limits": _num(r["ar_out_of_limits"]),
            "pd_out_of_limits": _num(r["pd_out_of_limits"]),
            "thesis_nrmse": thesis.nrmse_mean if thesis else None,
            **signal_verdict(r["signal"], r),
        }
    return {"welds": int(welds), "signals": signals}


def _num(value) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def within_bands(amplitude_ratio: float | None, phase_difference_deg: float | None) -> dict:
    """The thesis's bands (5.2.3.2) for one weld × signal: ``ar_within`` (|AR − 1| ≤ 10 %),
    ``pd_within`` (|PD| ≤ 36°) and ``passed`` (both); None where the measure is undefined
    (outside the oscillating phases, or a signal the model holds constant)."""
    ar, pd = _num(amplitude_ratio), _num(phase_difference_deg)
    ar_ok = None if ar is None else abs(ar - 1.0) <= AR_LIMIT
    pd_ok = None if pd is None else abs(pd) <= PD_LIMIT_DEG
    known = [v for v in (ar_ok, pd_ok) if v is not None]
    return {"ar_within": ar_ok, "pd_within": pd_ok, "passed": all(known) if known else None}


def weld_rows(table: pl.DataFrame) -> list[dict]:
    """One JSON-able row per weld × signal × phase: the measures, the thesis's figure for
    the signal and the verdicts against the thesis's bands.

    Keys: ``weld_id``, ``component``, ``signal``, ``phase``, ``nrmse``, ``nrmse_std``,
    ``amplitude_ratio``, ``phase_difference_deg`` (NaN as None), ``thesis_nrmse`` (the mean
    NRMSE the thesis reports for the signal on the real LF60, Table 6; None where it has
    none), ``nrmse_within_thesis`` (``nrmse`` ≤ ``thesis_nrmse``), and ``ar_within``,
    ``pd_within``, ``passed`` from :func:`within_bands`.
    """
    check_table(table)
    out = []
    for r in table.iter_rows(named=True):
        thesis = THESIS_TABLE6.get(r["signal"])
        nrmse = _num(r["nrmse"])
        limit = thesis.nrmse_mean if thesis else None
        out.append(
            {
                "weld_id": r["weld_id"],
                "component": r.get("component"),
                "signal": r["signal"],
                "phase": r["phase"],
                "nrmse": nrmse,
                "nrmse_std": _num(r["nrmse_std"]),
                "amplitude_ratio": _num(r["amplitude_ratio"]),
                "phase_difference_deg": _num(r["phase_difference_deg"]),
                "thesis_nrmse": limit,
                "nrmse_within_thesis": None if nrmse is None or limit is None else nrmse <= limit,
                **within_bands(r["amplitude_ratio"], r["phase_difference_deg"]),
            }
        )
    return out


def signal_verdict(signal: str, stats: dict) -> dict:
    """How one signal of an archive compares with the thesis's real-LF60 figures (Table 6).

    ``stats`` is a :func:`per_signal` row (or a :func:`summarize` entry). Returns
    ``nrmse_within_thesis`` (mean NRMSE ≤ the thesis's mean), ``ar_within_thesis`` and
    ``pd_within_thesis`` (share of welds outside the AR / PD band ≤ the thesis's share),
    and ``fit_for_limits``: all three hold, i.e. the model follows this signal at least as
    well as the thesis's model followed the real LF60, whose residual limits detected the
    thesis's fault cases. Each is None where the thesis or the archive has no figure.

    This is an engineering reading of thesis 5.3 ("suitable for fault detection"): the
    thesis gives no pass mark, so its own figures are the mark.
    """
    thesis = THESIS_TABLE6.get(signal)
    if thesis is None:
        none = {"nrmse_within_thesis": None, "ar_within_thesis": None, "pd_within_thesis": None}
        return {**none, "fit_for_limits": None}

    def at_most(ours: float | None, theirs: float | None) -> bool | None:
        ours = _num(ours)
        return None if ours is None or theirs is None else ours <= theirs + 1e-12

    verdict = {
        "nrmse_within_thesis": at_most(stats.get("nrmse_mean"), thesis.nrmse_mean),
        "ar_within_thesis": at_most(stats.get("ar_out_of_limits"), thesis.ar_out_of_limits),
        "pd_within_thesis": at_most(stats.get("pd_out_of_limits"), thesis.pd_out_of_limits),
    }
    known = [v for v in verdict.values() if v is not None]
    fit = None if verdict["nrmse_within_thesis"] is None else all(known)
    return {**verdict, "fit_for_limits": fit}
