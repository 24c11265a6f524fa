"""Contract checks on a recording's samples: time base, rate, NaN runs, physical range.

Each check adds every problem it finds to a :class:`~lfwbatch.io.problems.Problems` (it does
not stop at the first) and is vectorised, since it runs on every weld that is read.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from lfwbatch.channels import MODEL_INPUTS, PRESSURE_CHANNELS, REQUIRED_CHANNELS
from lfwbatch.io.channel_map import ChannelMap, describe_column
from lfwbatch.io.options import MIN_SAMPLE_RATE_HZ
from lfwbatch.io.problems import Problems
from lfwbatch.io.repair import max_run_samples, runs
from lfwbatch.machine.sheet import Machine, load_machine

#: Allowed deviation of one sample interval from the median interval [1].
UNIFORM_TOLERANCE = 0.01
#: Allowed disagreement of metadata sample_rate_hz with time_s [1].
RATE_TOLERANCE = 0.01
#: Pressures above this multiple of the sheet's supply pressure are out of range [1].
SUPPLY_FACTOR = 1.5
#: A pressure channel whose largest value stays below this share of the supply pressure
#: cannot come from an axis at work (its chambers sit near half supply, the resonator at
#: its pre-charge): such a column is in bar or MPa labelled Pa [1].
PRESSURE_FLOOR_SHARE = 0.01
#: Channels limited by the actuator's stroke.
STROKE_CHANNELS: tuple[str, ...] = ("command_position_m", "position_m", "stroke_m")
#: A force channel whose largest value stays below this share of the actuator's force at
#: supply pressure cannot come from a weld (friction and the resonator load reach a tenth of
#: it and more: 86 kN at the least on the synthetic plant, against 8.4 kN): such a column is
#: in kN labelled N [1].
FORCE_FLOOR_SHARE = 0.01
#: In-plane forces held to that floor.
FORCE_CHANNELS: tuple[str, ...] = ("force_n", "resonator_load_n")
#: A spool beyond this multiple of its half stroke is past its end stop [1].
SPOOL_TRAVEL_FACTOR = 1.5
#: A nitrogen piston beyond this multiple of the travel that the main piston's whole
#: stroke displaces (its volume over the nitrogen piston's area) is off its scale: its
#: pre-charge offset and the cylinder's length are not in the sheet, hence the margin [1].
NITROGEN_TRAVEL_FACTOR = 10.0
#: No burn-off (upset) of a blade onto a disc reaches this [m] (a few mm are usual).
UPSET_MAX_M = 0.05


@lru_cache(maxsize=1)
def default_machine() -> Machine:
    """The packaged LF60 sheet (loaded once; it is immutable)."""
    return load_machine()


@dataclass(frozen=True)
class PhysicalLimits:
    """Physical range of the recorded channels [SI], from a machine sheet."""

    pressure_min_pa: float
    pressure_max_pa: float
    stroke_limit_m: float
    pressure_peak_min_pa: float = 0.0
    force_peak_min_n: float = 0.0
    #: {channel: (largest |value| [m], what bounds it)} of the other position channels.
    travel_m: Mapping[str, tuple[float, str]] = field(default_factory=dict)

    @classmethod
    def from_machine(cls, machine: Machine | None = None) -> PhysicalLimits:
        """Pressure between absolute zero and 1.5 × supply; |position| within the actuator's
        working stroke / 2 + buffer length; the spools, nitrogen pistons and upset within
        their travel; the in-plane forces above their floor (the module's constants)."""
        m = machine if machine is not None else default_machine()
        stroke = m.actuator.working_stroke / 2 + m.actuator.buffer_length
        spool = SPOOL_TRAVEL_FACTOR * m.fourth_stage.half_stroke
        nitrogen = (
            NITROGEN_TRAVEL_FACTOR
            * stroke
            * m.resonator.piston_area
            / (m.resonator.nitrogen_piston_area)
        )
        travel = {
            "valve_a_spool_m": (spool, f"the 4th-stage spool's end stops ({SPOOL_TRAVEL_FACTOR:g} x its half stroke)"),
            "valve_b_spool_m": (spool, f"the 4th-stage spool's end stops ({SPOOL_TRAVEL_FACTOR:g} x its half stroke)"),
            "resonator_x1_m": (nitrogen, f"{NITROGEN_TRAVEL_FACTOR:g} x the nitrogen piston's travel for the whole stroke"),
            "resonator_x2_m": (nitrogen, f"{NITROGEN_TRAVEL_FACTOR:g} x the nitrogen piston's travel for the whole stroke"),
            "upset_m": (UPSET_MAX_M, "any burn-off"),
        }  # fmt: skip
        return cls(
            pressure_min_pa=-m.fluid.atmospheric_pressure,
            pressure_max_pa=SUPPLY_FACTOR * m.supply.supply_pressure,
            stroke_limit_m=stroke,
            pressure_peak_min_pa=PRESSURE_FLOOR_SHARE * m.supply.supply_pressure,
            force_peak_min_n=FORCE_FLOOR_SHARE * m.supply.supply_pressure * m.actuator.piston_area,
            travel_m=travel,
        )


def _first(mask: np.ndarray) -> int:
    return int(np.argmax(mask))


def check_time(
    t: np.ndarray, problems: Problems, resampling: bool = False
) -> tuple[np.ndarray | None, float | None]:
    """Check the time base [s]; returns the time shifted to start at 0 (None when unusable)
    and the measured sample rate [Hz] (None when it cannot be measured)."""
    where = "column time_s"
    if len(t) < 2:
        problems.add(
            "too_few_samples",
            f"the recording has {len(t)} sample(s)",
            "export the whole weld cycle (at least two samples)",
            where="samples",
        )
        return None, None
    bad = ~np.isfinite(t)
    if bad.any():
        i = _first(bad)
        problems.add(
            "time_not_increasing",
            f"{int(bad.sum())} time stamp(s) are missing or not finite",
            "every sample needs a time stamp; re-export the time column",
            where=where,
            row=i,
        )
        return None, None
    dt = np.diff(t)
    positive = dt > 0
    if not positive.any():
        problems.add(
            "time_not_increasing",
            "time_s never increases",
            "time_s must increase strictly from sample to sample",
            where=where,
        )
        return None, None
    usable = True
    for mask, what in ((dt == 0, "duplicated time stamp(s)"), (dt < 0, "time stamp(s) going back")):
        if mask.any():
            i = _first(mask) + 1
            problems.add(
                "time_not_increasing",
                f"{int(mask.sum())} {what}, the first {t[i]:.9g} s after {t[i - 1]:.9g} s",
                "time_s must increase strictly: remove duplicated rows or sort by time",
                where=where,
                row=i,
                time_s=t[i],
            )
            usable = False
    median = float(np.median(dt[positive]))
    rate = 1.0 / median
    if rate < MIN_SAMPLE_RATE_HZ:
        problems.add(
            "low_sample_rate",
            f"the sample rate {rate:.6g} Hz is below the contract's minimum {MIN_SAMPLE_RATE_HZ:g} Hz",
            "re-export at 500 Hz or more (archives use 2048 Hz); resampling adds no information",
            where=where,
        )
    off = positive & (np.abs(dt - median) > UNIFORM_TOLERANCE * median)
    if off.any() and not resampling:
        i = _first(off) + 1
        problems.add(
            "non_uniform_sampling",
            f"{int(off.sum())} of {len(dt)} sample intervals differ from the median "
            f"{median * 1e3:.6g} ms by more than {UNIFORM_TOLERANCE:.0%}, the first "
            f"{dt[i - 1] * 1e3:.6g} ms",
            "resample on read with --resample HZ, or re-export with uniform sampling",
            where=where,
            row=i,
            time_s=t[i],
        )
    if not usable:
        return None, rate
    if t[0] != 0.0:
        problems.warn(
            "time_offset",
            f"time_s starts at {t[0]:.9g} s, not 0; it is shifted to start at 0",
            "export time since the weld cycle started",
            where=where,
            row=0,
        )
    return t - t[0], rate


def check_values(
    channels: Mapping[str, np.ndarray],
    problems: Problems,
    limits: PhysicalLimits,
    time_s: np.ndarray | None = None,
    cmap: ChannelMap | None = None,
) -> None:
    """Infinite values, control_mode outside {0, 1}, pressures outside absolute zero ..
    1.5 × supply (or too small to be Pa), positions beyond the actuator's stroke and the
    other positions beyond their travel (forces: :func:`check_force_units`)."""

    def add(
        name: str, mask: np.ndarray, message: str, fix: str, kind: str = "out_of_range"
    ) -> None:
        i = _first(mask)
        problems.add(
            kind,
            f"{int(mask.sum())} sample(s) {message}",
            fix,
            where=describe_column(name, cmap),
            row=i,
            time_s=None if time_s is None else time_s[i],
        )

    for name, x in channels.items():
        inf = np.isinf(x)
        if inf.any():
            add(
                name, inf, "are infinite", "write lost samples as NaN or an empty cell", "bad_value"
            )
        finite = np.isfinite(x)
        if name == "control_mode":
            bad = finite & (x != 0.0) & (x != 1.0)
            if bad.any():
                add(
                    name,
                    bad,
                    f"are not 0 or 1 (e.g. {x[_first(bad)]:g})",
                    "write 0 for position control and 1 for load control",
                    "bad_value",
                )
        if name in PRESSURE_CHANNELS:
            low = finite & (x < limits.pressure_min_pa)
            if low.any():
                add(
                    name,
                    low,
                    f"are below absolute zero ({limits.pressure_min_pa:.6g} Pa gauge), min "
                    f"{x[finite].min():.6g} Pa",
                    "pressures are gauge Pa: check the column's unit in the channel map "
                    "(absolute units such as bar(a) or psia convert to gauge)",
                )
            if finite.any() and np.abs(x[finite]).max() < limits.pressure_peak_min_pa:
                problems.add(
                    "unit_suspect",
                    f"the largest value is {np.abs(x[finite]).max():.6g} Pa, below "
                    f"{limits.pressure_peak_min_pa:.6g} Pa ({PRESSURE_FLOOR_SHARE:.0%} of the "
                    "supply pressure), which no working axis shows: the column looks like bar "
                    "or MPa, not Pa",
                    "set the column's unit in the channel map (--channels, unit = 'bar' or "
                    "'MPa'), or export it in Pa",
                    where=describe_column(name, cmap),
                )
            high = finite & (x > limits.pressure_max_pa)
            if high.any():
                add(
                    name,
                    high,
                    f"are above {SUPPLY_FACTOR:g} x the supply pressure "
                    f"({limits.pressure_max_pa:.6g} Pa), max {x[finite].max():.6g} Pa",
                    "check the column's unit in the channel map (Pa expected) and the supply "
                    "pressure of the machine sheet (--machine)",
                )
        if name in STROKE_CHANNELS:
            beyond = finite & (np.abs(x) > limits.stroke_limit_m)
            if beyond.any():
                add(
                    name,
                    beyond,
                    f"lie beyond the actuator's stroke +-{limits.stroke_limit_m:.6g} m "
                    f"(working stroke / 2 + buffer), max |x| {np.abs(x[finite]).max():.6g} m",
                    "positions are in m: check the column's unit in the channel map (mm → 'mm')",
                )
        if name in limits.travel_m:
            bound, what = limits.travel_m[name]
            beyond = finite & (np.abs(x) > bound)
            if beyond.any():
                add(
                    name,
                    beyond,
                    f"lie beyond {what}, +-{bound:.6g} m, max |x| {np.abs(x[finite]).max():.6g} m",
                    "positions are in m: check the column's unit in the channel map (mm → 'mm')",
                )


def check_force_units(
    channels: Mapping[str, np.ndarray],
    problems: Problems,
    limits: PhysicalLimits,
    cmap: ChannelMap | None = None,
) -> None:
    """An in-plane force whose largest value stays below ``limits.force_peak_min_n`` is an
    error (a column in kN labelled N); for welds whose command oscillates (the gate calls it
    once the phases are found: a recording of the machine at rest carries no load)."""
    for name in FORCE_CHANNELS:
        x = channels.get(name)
        finite = x[np.isfinite(x)] if x is not None else np.empty(0)
        if finite.size == 0 or np.abs(finite).max() >= limits.force_peak_min_n:
            continue
        problems.add(
            "unit_suspect",
            f"the largest value is {np.abs(finite).max():.6g} N, below "
            f"{limits.force_peak_min_n:.6g} N ({FORCE_FLOOR_SHARE:.0%} of the actuator's force "
            "at supply pressure), which no weld shows: the column looks like kN, not N",
            "set the column's unit in the channel map (--channels, unit = 'kN'), or export it in N",
            where=describe_column(name, cmap),
        )


def check_flat(
    channels: Mapping[str, np.ndarray], problems: Problems, cmap: ChannelMap | None = None
) -> None:
    """A required channel that holds one value through a weld whose command oscillates is
    an error: each moves (with its sensor's noise at least) while the axis welds, so the
    column is a dead or disconnected sensor or a placeholder the export filled in, which
    calibration and discovery would leave out without a word and diagnosis would read as
    a fault of the machine."""
    for name, x in channels.items():
        finite = x[np.isfinite(x)]
        if name in REQUIRED_CHANNELS and len(finite) > 1 and np.ptp(finite) == 0:
            problems.add(
                "flat_channel",
                f"holds one value ({finite[0]:.6g}) for the whole weld: its sensor is dead "
                "or disconnected, or the export filled the column in",
                "check the sensor, its wiring and the export's channel list, then re-export; "
                "leave the file out until then",
                where=describe_column(name, cmap),
            )


def without_empty_optional(
    channels: Mapping[str, np.ndarray], problems: Problems, cmap: ChannelMap | None = None
) -> dict[str, np.ndarray]:
    """``channels`` without the optional ones that hold no sample at all (a dead sensor
    exported as a column of NaN), each with a warning: read as if the column were absent."""
    kept = {}
    for name, x in channels.items():
        if name not in REQUIRED_CHANNELS and np.isnan(x).all():
            problems.warn(
                "empty_channel",
                "holds no samples (every value NaN): read as absent",
                "check the sensor or leave the column out of the export",
                where=describe_column(name, cmap),
            )
            continue
        kept[name] = x
    return kept


def check_nan_runs(
    channels: Mapping[str, np.ndarray],
    sample_rate_hz: float,
    limit_s: float,
    problems: Problems,
    repairing: bool,
    time_s: np.ndarray | None = None,
    cmap: ChannelMap | None = None,
) -> None:
    """NaN runs longer than ``limit_s`` [s] are errors; shorter ones are warnings, except in
    the channels that drive the model (:data:`~lfwbatch.channels.MODEL_INPUTS`), which the
    simulation cannot run on with a sample missing."""
    limit = max_run_samples(limit_s, sample_rate_hz)
    for name, x in channels.items():
        starts, lengths = runs(np.isnan(x))
        if not len(starts):
            continue
        where = describe_column(name, cmap)
        long = lengths > limit
        if name in MODEL_INPUTS and not long.any():
            problems.add(
                "nan_in_input",
                f"{int(lengths.sum())} lost sample(s) in {len(starts)} run(s) of a channel that "
                "drives the model (the simulation needs every sample)"
                + (", at the start or end, where they cannot be interpolated" if repairing else ""),
                "re-export the channel"
                if repairing
                else f"run with --repair (interpolates runs up to {limit_s * 1e3:g} ms)",
                where=where,
                row=starts[0],
                time_s=None if time_s is None else time_s[starts[0]],
            )
            continue
        if long.any():
            k = _first(long)
            longest = int(lengths.max())
            problems.add(
                "nan_run",
                f"{int(long.sum())} NaN run(s) longer than the repair limit {limit_s * 1e3:g} ms, "
                f"the longest {longest} samples ({longest / sample_rate_hz * 1e3:.4g} ms)",
                "the channel lost too many samples to repair: re-export it, or raise "
                "--repair-max-gap if interpolating across such a gap is acceptable",
                where=where,
                row=starts[k],
                time_s=None if time_s is None else time_s[starts[k]],
            )
        short = ~long
        if short.any():
            k = _first(short)
            problems.warn(
                "short_nan_runs",
                f"{int(short.sum())} short NaN run(s), {int(lengths[short].sum())} lost sample(s)",
                "none needed: lost samples are left out of validation, limits and diagnosis",
                where=where,
                row=starts[k],
                time_s=None if time_s is None else time_s[starts[k]],
            )


def check_rate_metadata(
    metadata: Mapping[str, Any], sample_rate_hz: float, origin: str, problems: Problems
) -> None:
    """Metadata ``sample_rate_hz`` must agree with the rate of ``time_s`` within 1 %."""
    value = metadata.get("sample_rate_hz")
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        return  # absent, or already reported by the metadata check
    if abs(value - sample_rate_hz) > RATE_TOLERANCE * sample_rate_hz:
        problems.add(
            "sample_rate_mismatch",
            f"sample_rate_hz {value:g} Hz in {origin} disagrees with time_s "
            f"({sample_rate_hz:.6g} Hz)",
            f"correct sample_rate_hz in {origin}, or the time column's unit",
            where="metadata sample_rate_hz",
        )
