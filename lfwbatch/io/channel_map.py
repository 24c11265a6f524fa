"""Channel maps: how an export's columns become the contract's channels (docs/channel-map.md).

A channel map is TOML::

    [time]
    column = "Time [ms]"
    unit = "ms"                 # s, ms, us | iso, epoch_s, epoch_ms, epoch_us, epoch_ns

    [channels]
    actuator_p1_pa = { column = "P1 [bar]", unit = "bar" }
    force_n = { column = "Load [kN]", unit = "kN", sign = -1 }
    servo_drive = { column = "Drive [V]", unit = "V", scale = 0.1 }

    [metadata]
    component = "blisk-a"
    weld_id = "{stem}"

Conversion of a channel: ``si = sign * (factor * (scale * raw + offset) + shift)`` where
``factor`` and ``shift`` come from the unit (``bar`` → 1e5 Pa; ``bar(a)`` also subtracts the
atmosphere 101 325 Pa, since contract pressures are gauge). ``V`` has no conversion: its
``scale`` is required and gives SI units per volt. An unknown unit, or a unit of the wrong
kind for its channel, is a :class:`~lfwbatch.errors.ChannelMapError`: never a guess.
Contract channels the map does not name are read under their own names in SI units.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl

from lfwbatch.channels import ALL_CHANNELS, REQUIRED_CHANNELS, TIME
from lfwbatch.errors import ChannelMapError
from lfwbatch.io.metadata import coerce_metadata_value
from lfwbatch.io.problems import Problems

#: Standard atmosphere [Pa], subtracted from absolute pressures.
ATMOSPHERE_PA = 101_325.0

#: The kind of quantity of each contract SI unit.
DIMENSIONS: dict[str, str] = {
    "m": "length",
    "N": "force",
    "Pa": "pressure",
    "m/s^2": "acceleration",
    "1": "dimensionless",
    "degC": "temperature",
}


@dataclass(frozen=True)
class Unit:
    """A unit: ``si = factor * x + shift`` for quantities of kind ``dimension``."""

    dimension: str
    factor: float
    shift: float = 0.0


_PSI = 6894.757293168361
#: Units a channel may be given in.
UNITS: dict[str, Unit] = {
    "Pa": Unit("pressure", 1.0),
    "hPa": Unit("pressure", 1e2),
    "kPa": Unit("pressure", 1e3),
    "MPa": Unit("pressure", 1e6),
    "mbar": Unit("pressure", 1e2),
    "bar": Unit("pressure", 1e5),
    "bar(g)": Unit("pressure", 1e5),
    "psi": Unit("pressure", _PSI),
    "psig": Unit("pressure", _PSI),
    "Pa(a)": Unit("pressure", 1.0, -ATMOSPHERE_PA),
    "kPa(a)": Unit("pressure", 1e3, -ATMOSPHERE_PA),
    "MPa(a)": Unit("pressure", 1e6, -ATMOSPHERE_PA),
    "bar(a)": Unit("pressure", 1e5, -ATMOSPHERE_PA),
    "psia": Unit("pressure", _PSI, -ATMOSPHERE_PA),
    "m": Unit("length", 1.0),
    "mm": Unit("length", 1e-3),
    "um": Unit("length", 1e-6),
    "µm": Unit("length", 1e-6),  # micro sign U+00B5
    "μm": Unit("length", 1e-6),  # Greek mu U+03BC
    "in": Unit("length", 0.0254),
    "N": Unit("force", 1.0),
    "kN": Unit("force", 1e3),
    "MN": Unit("force", 1e6),
    "lbf": Unit("force", 4.4482216152605),
    "m/s^2": Unit("acceleration", 1.0),
    "mm/s^2": Unit("acceleration", 1e-3),
    "g": Unit("acceleration", 9.80665),
    "1": Unit("dimensionless", 1.0),
    "%": Unit("dimensionless", 1e-2),
    "degC": Unit("temperature", 1.0),
    "°C": Unit("temperature", 1.0),
    "K": Unit("temperature", 1.0, -273.15),
    "degF": Unit("temperature", 5.0 / 9.0, -32.0 * 5.0 / 9.0),
}
#: A voltage: no conversion of its own; ``scale`` [SI unit per V] is required.
VOLT = "V"
#: Relative time units → seconds per unit.
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6}
#: Absolute time: epoch numbers (seconds per unit) or ISO 8601 text / date-time columns.
EPOCH_UNITS: dict[str, float] = {
    "epoch_s": 1.0,
    "epoch_ms": 1e-3,
    "epoch_us": 1e-6,
    "epoch_ns": 1e-9,
}
ISO = "iso"

_CHANNEL_KEYS = ("column", "unit", "scale", "offset", "sign")
_SECTIONS = ("time", "channels", "metadata", "csv")


@dataclass(frozen=True)
class ChannelSpec:
    """How one contract channel is read from a source column."""

    channel: str
    column: str
    unit: str
    scale: float = 1.0
    offset: float = 0.0
    sign: float = 1.0

    def to_si(self, raw: np.ndarray) -> np.ndarray:
        """The source values ``raw`` converted to the channel's SI unit."""
        x = self.scale * raw + self.offset
        if self.unit != VOLT:
            unit = UNITS[self.unit]
            x = unit.factor * x + unit.shift
        return self.sign * x


@dataclass(frozen=True)
class TimeSpec:
    """The time column and its unit (relative: s, ms, us; absolute: iso, epoch_*)."""

    column: str = TIME
    unit: str = "s"

    @property
    def absolute(self) -> bool:
        return self.unit == ISO or self.unit in EPOCH_UNITS


@dataclass(frozen=True)
class ChannelMap:
    """A parsed, validated channel map; ``source`` is the TOML file it came from."""

    source: str
    time: TimeSpec = TimeSpec()
    channels: tuple[ChannelSpec, ...] = ()
    metadata: Mapping[str, Any] = field(default_factory=dict)
    separator: str = ","
    decimal: str = "."  # the CSV's decimal mark: "." or ","

    def spec(self, channel: str) -> ChannelSpec | None:
        for spec in self.channels:
            if spec.channel == channel:
                return spec
        return None

    @property
    def name(self) -> str:
        return Path(self.source).name


def _known_units(dimension: str) -> str:
    names = [n for n, u in UNITS.items() if u.dimension == dimension] + [f"{VOLT} (with scale)"]
    return ", ".join(names)


def _number(value: Any, where: str, problems: list[str]) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        problems.append(f"{where}: must be a finite number, got {value!r}")
        return math.nan
    return float(value)


def _parse_channel(name: str, entry: Any, problems: list[str]) -> ChannelSpec | None:
    where = f"channels.{name}"
    if name not in ALL_CHANNELS:
        problems.append(f"{where}: unknown channel; contract channels: {', '.join(ALL_CHANNELS)}")
        return None
    if not isinstance(entry, dict):
        problems.append(f"{where}: expected a table {{ column = ..., unit = ... }}")
        return None
    for key in entry:
        if key not in _CHANNEL_KEYS:
            problems.append(f"{where}.{key}: unknown key; valid keys: {', '.join(_CHANNEL_KEYS)}")
    column, unit = entry.get("column"), entry.get("unit")
    if not isinstance(column, str) or not column:
        problems.append(f"{where}.column: the source column name (a string) is required")
    dimension = DIMENSIONS[ALL_CHANNELS[name]]
    if not isinstance(unit, str):
        problems.append(
            f"{where}.unit: required; known {dimension} units: {_known_units(dimension)}"
        )
    elif unit == VOLT:
        if "scale" not in entry:
            problems.append(
                f"{where}: unit 'V' needs an explicit scale in {ALL_CHANNELS[name]} per volt"
            )
    elif unit not in UNITS:
        problems.append(
            f"{where}.unit: unknown unit {unit!r} for column {column!r}; "
            f"known {dimension} units: {_known_units(dimension)}"
        )
    elif UNITS[unit].dimension != dimension:
        problems.append(
            f"{where}.unit: {unit!r} is a {UNITS[unit].dimension} unit but {name} is a "
            f"{dimension}; known {dimension} units: {_known_units(dimension)}"
        )
    scale = _number(entry.get("scale", 1.0), f"{where}.scale", problems)
    offset = _number(entry.get("offset", 0.0), f"{where}.offset", problems)
    sign = _number(entry.get("sign", 1), f"{where}.sign", problems)
    if sign not in (1.0, -1.0) and not math.isnan(sign):
        problems.append(f"{where}.sign: must be 1 or -1, got {entry.get('sign')!r}")
    if scale == 0.0:
        problems.append(f"{where}.scale: must not be zero")
    return ChannelSpec(name, str(column), str(unit), scale, offset, sign)


def _parse_time(entry: Any, problems: list[str]) -> TimeSpec:
    if not isinstance(entry, dict):
        problems.append("[time]: expected a table with column and unit")
        return TimeSpec()
    for key in entry:
        if key not in ("column", "unit"):
            problems.append(f"time.{key}: unknown key; valid keys: column, unit")
    column, unit = entry.get("column", TIME), entry.get("unit", "s")
    known = [*TIME_UNITS, ISO, *EPOCH_UNITS]
    if not isinstance(column, str) or not column:
        problems.append("time.column: must be the name of the time column")
    if unit not in known:
        problems.append(
            f"time.unit: unknown time unit {unit!r} for column {column!r}; known: {', '.join(known)}"
        )
    return TimeSpec(str(column), str(unit))


def parse_channel_map(raw: Mapping[str, Any], source: str = "<channel map>") -> ChannelMap:
    """Validate a parsed channel map; every problem is reported in one ChannelMapError."""
    problems: list[str] = []
    for key in raw:
        if key not in _SECTIONS:
            problems.append(f"[{key}]: unknown section; valid: {', '.join(_SECTIONS)}")
    time = _parse_time(raw["time"], problems) if "time" in raw else TimeSpec()
    specs: list[ChannelSpec] = []
    table = raw.get("channels", {})
    if not isinstance(table, dict):
        problems.append("[channels]: expected a table of channel = { column, unit }")
        table = {}
    for name, entry in table.items():
        spec = _parse_channel(name, entry, problems)
        if spec is not None:
            specs.append(spec)
    metadata: dict[str, Any] = {}
    meta_table = raw.get("metadata", {})
    if not isinstance(meta_table, dict):
        problems.append("[metadata]: expected a table of contract metadata keys")
        meta_table = {}
    for key, value in meta_table.items():
        try:
            metadata[key] = coerce_metadata_value(key, value, "[metadata]", ChannelMapError)
        except ChannelMapError as exc:
            problems.append(str(exc))
    csv = raw.get("csv", {})
    separator = csv.get("separator", ",") if isinstance(csv, dict) else None
    if not isinstance(separator, str) or len(separator) != 1:
        problems.append(f"csv.separator: must be one character, got {separator!r}")
        separator = ","
    decimal = csv.get("decimal", ".") if isinstance(csv, dict) else "."
    if decimal not in (".", ","):
        problems.append(f"csv.decimal: must be '.' or ',', got {decimal!r}")
        decimal = "."
    elif decimal == separator:
        problems.append(f"csv.decimal: {decimal!r} cannot also be the separator")
    if isinstance(csv, dict):
        for key in csv:
            if key not in ("separator", "decimal"):
                problems.append(f"csv.{key}: unknown key; valid keys: separator, decimal")
    if problems:
        raise ChannelMapError(
            f"channel map {source} has {len(problems)} problem(s):\n  " + "\n  ".join(problems)
        )
    return ChannelMap(source, time, tuple(specs), metadata, separator, decimal)


def load_channel_map(path: str | Path) -> ChannelMap:
    """Read and validate the channel map TOML at ``path``."""
    p = Path(path)
    try:
        text = p.read_text("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ChannelMapError(f"cannot read channel map {p}: {exc}") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ChannelMapError(f"channel map {p} is not valid TOML: {exc}") from None
    return parse_channel_map(raw, source=str(p))


# ----------------------------------------------------------------------------- applying a map
def column_to_float(
    series: pl.Series, where: str, problems: Problems, csv: bool = False
) -> np.ndarray | None:
    """A raw column as float64 (null and empty cells → NaN), or None with a ``wrong_type``
    problem when it is not numeric (text is parsed as numbers in CSV files only)."""
    dtype = series.dtype
    if dtype == pl.Null:
        return np.full(len(series), np.nan)
    if dtype == pl.Float64 and series.null_count() == 0:
        return series.to_numpy()  # the export's own buffer, not copied
    if dtype.is_numeric():
        return series.cast(pl.Float64).fill_null(np.nan).to_numpy().astype(np.float64, copy=False)
    if dtype != pl.String or not csv:  # numbers as text only in CSV
        problems.add(
            "wrong_type",
            f"has type {dtype}, expected float64 numbers",
            "export the column as numbers (float64)",
            where=where,
        )
        return None
    text = series.str.strip_chars()
    values = text.cast(pl.Float64, strict=False)
    bad = (values.is_null() & text.is_not_null() & (text != "")).to_numpy()
    if bad.any():
        rows = np.flatnonzero(bad)
        line = f" (CSV line {rows[0] + 2})" if csv else ""
        problems.add(
            "wrong_type",
            f"{len(rows)} value(s) are not numbers, the first {text[int(rows[0])]!r}{line}",
            "export the column as plain numbers with '.' as the decimal point",
            where=where,
            row=int(rows[0]),
        )
        return None
    return values.fill_null(np.nan).to_numpy().astype(np.float64, copy=False)


def _iso_seconds(series: pl.Series, where: str, problems: Problems) -> np.ndarray | None:
    if isinstance(series.dtype, pl.Datetime):
        ns = series.dt.epoch("ns").to_numpy().astype(np.float64)
        return ns * 1e-9
    if series.dtype != pl.String:
        problems.add(
            "wrong_type",
            f"has type {series.dtype}, expected ISO 8601 time stamps",
            "export ISO 8601 text such as 2024-05-06T08:30:00.000488+02:00, or map an epoch unit",
            where=where,
        )
        return None
    out = np.full(len(series), np.nan)
    first: datetime | None = None
    for i, text in enumerate(series.to_list()):
        if text is None or not text.strip():
            continue
        try:
            stamp = datetime.fromisoformat(text.strip())
        except ValueError:
            problems.add(
                "wrong_type",
                f"{text!r} is not an ISO 8601 time stamp",
                "export ISO 8601 text such as 2024-05-06T08:30:00.000488+02:00",
                where=where,
                row=i,
            )
            return None
        if first is None:
            first = stamp
        if (stamp.tzinfo is None) != (first.tzinfo is None):
            problems.add(
                "wrong_type",
                "time stamps mix times with and without a UTC offset",
                "export every time stamp with the same form",
                where=where,
                row=i,
            )
            return None
        out[i] = (stamp - first) / timedelta(microseconds=1) * 1e-6
    return out


def time_seconds(
    series: pl.Series, spec: TimeSpec, where: str, problems: Problems, csv: bool = False
) -> np.ndarray | None:
    """The time column in seconds; absolute time stamps become seconds since the first."""
    if spec.unit == ISO:
        t = _iso_seconds(series, where, problems)
    else:
        t = column_to_float(series, where, problems, csv)
        if t is not None:
            t = t * (TIME_UNITS.get(spec.unit) or EPOCH_UNITS[spec.unit])
    if t is not None and spec.absolute:
        finite = np.flatnonzero(np.isfinite(t))
        if len(finite):
            t = t - t[finite[0]]
    return t


def source_column(channel: str, cmap: ChannelMap | None) -> tuple[str, ChannelSpec | None]:
    """The column a channel is read from, and its spec (None: contract name, SI)."""
    spec = cmap.spec(channel) if cmap is not None else None
    return (spec.column if spec else channel), spec


def describe_column(channel: str, cmap: ChannelMap | None) -> str:
    column, spec = source_column(channel, cmap)
    if spec is None:
        return f"column {channel}"
    return f"column {column!r} ({channel}, {spec.unit})"


def _column_list(columns: list[str], most: int = 30) -> str:
    """The file's column names, quoted, the first ``most`` of them."""
    shown = ", ".join(repr(c) for c in columns[:most])
    return shown + (f", ... ({len(columns)} in all)" if len(columns) > most else "")


def apply_channel_map(
    frame: pl.DataFrame, cmap: ChannelMap | None, problems: Problems, csv: bool = False
) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
    """Time [s] and contract channels [SI] from the raw columns of ``frame``.

    Missing required columns and non-numeric columns are added to ``problems``.
    """
    via = f" (named in channel map {cmap.name})" if cmap is not None else ""
    tspec = cmap.time if cmap is not None else TimeSpec()
    time = None
    if tspec.column not in frame.columns:
        problems.add(
            "missing_column",
            f"the time column {tspec.column!r}{via} is missing",
            f"export {TIME} in seconds, or map the time column with [time] in a channel map "
            "(--channels)",
            where=f"column {tspec.column}",
        )
    else:
        time = time_seconds(frame[tspec.column], tspec, f"column {tspec.column}", problems, csv)
    channels: dict[str, np.ndarray] = {}
    for name in ALL_CHANNELS:
        column, spec = source_column(name, cmap)
        where = describe_column(name, cmap)
        if column not in frame.columns:
            if name in REQUIRED_CHANNELS:
                fix = (
                    f"the file has no column {column!r}: correct the map's column name for "
                    f"{name} (the file's columns: {_column_list(frame.columns)})"
                    if spec
                    else f"export {name} [{ALL_CHANNELS[name]}], or map the export's column "
                    "onto it in a channel map (--channels)"
                )
                problems.add(
                    "missing_column",
                    f"required channel {name} is missing"
                    + (f": no column {column!r}{via}" if spec else ""),
                    fix,
                    where=where,
                )
            continue
        values = column_to_float(frame[column], where, problems, csv)
        if values is not None:
            channels[name] = spec.to_si(values) if spec is not None else values
    return time, channels
