"""Contract metadata: defaults from the channel map and ``--meta``, merging and checking."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from datetime import datetime
from typing import Any

from lfwbatch.channels import CONTRACT_VERSION, OPTIONAL_METADATA, REQUIRED_METADATA, WELD_KINDS
from lfwbatch.errors import LfwError
from lfwbatch.io.problems import Problems
from lfwbatch.io.store import unsafe_weld_id_reason

#: Every contract metadata key with its Python type(s).
METADATA_TYPES: dict[str, type | tuple[type, ...]] = {**REQUIRED_METADATA, **OPTIONAL_METADATA}
#: Numeric keys that must be > 0.
POSITIVE_KEYS: tuple[str, ...] = ("frequency_hz", "amplitude_m", "sample_rate_hz")
#: In a string default, this is replaced by the file's name without its suffix.
STEM_PLACEHOLDER = "{stem}"


def _type_name(t: type | tuple[type, ...]) -> str:
    return {str: "a string", int: "an integer"}.get(t, "a number")  # type: ignore[call-overload]


def coerce_metadata_value(
    key: str, value: Any, where: str, error: type[LfwError] = LfwError
) -> str | int | float:
    """``value`` (a TOML value or a command-line string) as the contract type of ``key``.

    An unknown key or a value of the wrong type raises ``error`` naming ``where``.
    """
    if key not in METADATA_TYPES:
        raise error(
            f"{where}: unknown metadata key {key!r}; known keys: {', '.join(METADATA_TYPES)}"
        )
    want = METADATA_TYPES[key]
    bad = error(f"{where}: metadata {key} must be {_type_name(want)}, got {value!r}")
    if want is str:
        if not isinstance(value, str):
            raise bad
        return value
    if isinstance(value, bool):
        raise bad
    if isinstance(value, str):
        try:
            value = int(value) if want is int else float(value)
        except ValueError:
            raise bad from None
    if want is int:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int):
            raise bad
        return value
    if not isinstance(value, int | float) or not math.isfinite(value):
        raise bad
    return float(value)


def parse_assignments(items: Iterable[str], where: str = "--meta") -> dict[str, str | int | float]:
    """``["component=blisk-a", "frequency_hz=50"]`` → typed metadata defaults."""
    out: dict[str, str | int | float] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise LfwError(f"{where} {item!r}: expected KEY=VALUE, for example component=blisk-a")
        out[key] = coerce_metadata_value(key, value.strip(), f"{where} {item!r}")
    return out


def merge_metadata(
    file_metadata: Mapping[str, Any] | None, defaults: Mapping[str, Any], stem: str
) -> tuple[dict[str, Any], tuple[str, ...]]:
    """File metadata with missing keys taken from ``defaults``; returns the merged object
    and the keys taken from the defaults. ``{stem}`` in a string default becomes ``stem``."""
    merged = dict(file_metadata or {})
    taken = []
    for key, value in defaults.items():
        if key not in merged:
            if isinstance(value, str):
                value = value.replace(STEM_PLACEHOLDER, stem)
            merged[key] = value
            taken.append(key)
    return merged, tuple(taken)


def _type_ok(value: Any, want: type | tuple[type, ...]) -> bool:
    if isinstance(value, bool):
        return False
    if not isinstance(value, want):
        return False
    return not (isinstance(value, float) and not math.isfinite(value))


def check_metadata(
    metadata: Mapping[str, Any],
    origin: str,
    problems: Problems,
    defaults_used: Iterable[str] = (),
    absent_reason: str | None = None,
    absent_kind: str = "missing_metadata",
) -> None:
    """Add every metadata problem of a weld to ``problems``.

    ``origin`` names where the metadata came from (``sidecar W.json``); ``absent_reason``
    says why there was none (no sidecar, no ``lfw`` key), turning missing keys into one
    problem of kind ``absent_kind`` about the missing source.
    """
    from_defaults = set(defaults_used)

    def source(key: str) -> str:
        return "the metadata defaults (--meta / channel map)" if key in from_defaults else origin

    missing = [k for k in REQUIRED_METADATA if k not in metadata]
    if missing and absent_reason is not None:
        problems.add(
            absent_kind,
            f"{absent_reason}, and no metadata defaults give {', '.join(missing)}",
            "write the contract's metadata object there, or give the keys in the channel "
            "map's [metadata] table or with --meta KEY=VALUE",
            where="metadata",
        )
    else:
        for key in missing:
            problems.add(
                "missing_metadata",
                f"required metadata key {key!r} is missing from {origin}",
                f"add {key} to {origin}, or give it with --meta {key}=VALUE or in the channel "
                "map's [metadata] table",
                where=f"metadata {key}",
            )
    for key, want in METADATA_TYPES.items():
        if key not in metadata:
            continue
        value = metadata[key]
        if not _type_ok(value, want):
            problems.add(
                "wrong_metadata_type",
                f"{key} in {source(key)} must be {_type_name(want)}, got "
                f"{type(value).__name__} {value!r}",
                f"write {key} as {_type_name(want)} (contract 'Metadata')",
                where=f"metadata {key}",
            )
            continue
        _check_value(key, value, source(key), problems)


def _check_value(key: str, value: Any, origin: str, problems: Problems) -> None:
    where = f"metadata {key}"
    if key == "schema_version" and value != CONTRACT_VERSION:
        problems.add(
            "bad_metadata_value",
            f"schema_version {value} in {origin} is not supported (this tool reads {CONTRACT_VERSION})",
            f"convert the file to contract version {CONTRACT_VERSION}",
            where=where,
        )
    elif key == "weld_id":
        reason = unsafe_weld_id_reason(value)
        if reason is not None:
            problems.add(
                "unsafe_weld_id",
                f"weld_id {value!r} in {origin} is refused: {reason}; weld ids become file names",
                "rename the weld with letters, digits, '-', '_' and single '.'",
                where=where,
            )
    elif key == "started_at":
        try:
            stamp = datetime.fromisoformat(value)
        except ValueError:
            stamp = None
        if stamp is None or stamp.tzinfo is None:
            problems.add(
                "bad_metadata_value",
                f"started_at {value!r} in {origin} is not an ISO 8601 time with a UTC offset",
                "write it like 2024-05-06T08:30:00+02:00",
                where=where,
            )
    elif key == "weld_kind" and value not in WELD_KINDS:
        problems.add(
            "bad_metadata_value",
            f"weld_kind {value!r} in {origin} is not one of {', '.join(WELD_KINDS)}",
            f"use one of {', '.join(WELD_KINDS)}",
            where=where,
        )
    elif key in POSITIVE_KEYS and not value > 0:
        problems.add(
            "bad_metadata_value",
            f"{key} {value!r} in {origin} must be > 0",
            f"give the set point in SI units ({key.rsplit('_', 1)[-1]})",
            where=where,
        )
    elif key == "blade_index" and value < 0:
        problems.add(
            "bad_metadata_value",
            f"blade_index {value} in {origin} must be >= 0",
            "number blades from 0",
            where=where,
        )
