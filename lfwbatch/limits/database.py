"""The residual-limits database: Parquet tables plus a JSON manifest, in one folder.

Layout (see docs/limits.md)::

    DB/manifest.json              what the database holds, per component
    DB/envelopes-<hash>.parquet   component, signal, kind, phase, position, limit
    DB/welds-<hash>.parquet       per-weld aligned envelopes and statistics (parts)

``limit`` is the maximum over the component's accepted welds of their un-margined
forward/reverse envelopes on the phase-aligned grid; the margin is applied on use
(:meth:`ComponentLimits.limit`). Every weld's own aligned envelope is kept (float32, one
row per weld, signal and kind) so that extending never recomputes old welds (new maximum
= max(stored maximum, new welds)) and removing a weld is a maximum over the remaining
rows. The stored maximum is computed from the same float32 values, so extending and
building from scratch give identical limits.

Parquet files are named after a hash of their content and written atomically; the
manifest, written atomically last, names the files in use, so a crash part-way leaves the
previous database intact. Files the manifest no longer names are then deleted. One writer
at a time: :func:`remove_welds` and the build pipeline
(:func:`lfwbatch.batch.limits.build_from_archive`) hold the folder's lock
(:func:`lfwbatch.io.lock.folder_lock`) while they write; a second writer fails with
:class:`~lfwbatch.io.lock.LockHeld` naming the first. File names in the manifest must stay
inside the database folder (a name with a path is refused, never opened).

Each component records the sample rate its limits were learnt at (``sample_rate_hz``) and
the model key (``model_sha256``: equations, sheet and run options); a weld at another rate
is resampled onto the learnt rate before it is compared (the spike detector's signal, a
derivative, scales with the rate).

Each component also records the welders its limits were learnt from (``machines``: the
sorted ``machine_id`` of its accepted welds, each weld's kept in its record): machines
differ, so a weld of another machine is not diagnosed against them
(:func:`lfwbatch.api.diagnose`). ``machines`` is null when one of the welds did not say
(and absent in databases written before it was kept): any machine is then accepted.
"""

from __future__ import annotations

import hashlib
import io
import json
from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

from lfwbatch.channels import PHASES
from lfwbatch.errors import LimitsError
from lfwbatch.io.lock import folder_lock
from lfwbatch.io.store import PARQUET_COMPRESSION, atomic_write_bytes, write_json
from lfwbatch.limits.phase_time import GridPosition, PhaseGrid, PhaseTimes
from lfwbatch.limits.screening import screen
from lfwbatch.limits.settings import LimitSettings
from lfwbatch.limits.summary import KINDS, WeldSummary
from lfwbatch.limits.tolerance import independent_tests, tolerance_bound

MANIFEST = "manifest.json"
FORMAT = "lfwbatch-limits"
SCHEMA_VERSION = 1
#: Sample rate [Hz] assumed for databases written before the rate was recorded: the rate
#: of the archives they were built from (contract: archives use 2048 Hz).
ARCHIVE_RATE_HZ = 2048.0
#: New welds are screened against this many of the component's accepted welds, the last
#: added (with the new welds themselves): median and MAD over 64 welds are as robust as over
#: more, and the envelopes read stay bounded (15 signals x 2 kinds x 7 phases x 256 points
#: of float32 are 0.2 MB a weld; a database that nightly --learn grows by thousands of welds
#: would otherwise be read whole at every run).
SCREEN_REFERENCE = 64
_REMOVED_REASON = "removed by the user (lfwbatch limits remove)"
_EXCLUDED_REASON = "excluded by the user (--exclude)"


@dataclass(frozen=True, eq=False)
class ComponentLimits:
    """The learnt limits of one component, ready for detection.

    ``envelopes[(signal, kind)]`` is the un-margined aligned envelope [signal unit, or
    signal unit / s for kind ``spike``]; ``weld_counts`` how many welds each signal's
    envelope was learnt from; ``signals`` the monitored ones (learnt from at least
    ``settings.min_welds`` welds); ``spike_floor[signal]`` the tolerance bound the spike
    limit never falls below (:mod:`lfwbatch.limits.tolerance`, un-margined, aligned).
    """

    component: str
    settings: LimitSettings
    sheet_sha256: str
    model_sha256: str
    n_welds: int
    weld_counts: Mapping[str, int]
    envelopes: Mapping[tuple[str, str], np.ndarray]
    sample_rate_hz: float = ARCHIVE_RATE_HZ  # [Hz] the rate the limits were learnt at
    spike_floor: Mapping[str, np.ndarray] = field(default_factory=dict)
    #: Median forging hold [s] of the accepted welds (NaN: a database built before it was kept).
    forging_s: float = float("nan")
    #: Median oscillation frequency [Hz] of the accepted welds (NaN: a database built before
    #: it was kept).
    frequency_hz: float = float("nan")
    #: Median rate [Hz] the accepted welds were recorded at, before any resampling on read
    #: (NaN: a database built before it was kept; then taken as ``sample_rate_hz``).
    recorded_at_hz: float = float("nan")

    @property
    def recorded_rate_hz(self) -> float:
        """The rate [Hz] the accepted welds were recorded at (``sample_rate_hz`` if not kept)."""
        return self.recorded_at_hz if np.isfinite(self.recorded_at_hz) else self.sample_rate_hz

    #: Machine ids of the accepted welds (None: not known for all of them, any machine fits).
    machines: tuple[str, ...] | None = None

    @property
    def grid(self) -> PhaseGrid:
        return PhaseGrid(self.settings.points_per_phase)

    @property
    def signals(self) -> tuple[str, ...]:
        need = self.settings.min_welds
        return tuple(s for s in sorted(self.weld_counts) if self.weld_counts[s] >= need)

    def limit(
        self,
        signal: str,
        kind: str,
        time_s: np.ndarray,
        phases: PhaseTimes,
        margin: float | None = None,
        position: GridPosition | None = None,
    ) -> np.ndarray:
        """The limit of ``signal`` for detector ``kind`` on a weld's time base [signal unit].

        ``margin`` defaults to the settings' ``margin`` (level) or ``spike_margin`` (spike);
        the spike limit is at least the signal's ``spike_floor``; ``position``: the grid's
        :meth:`~PhaseGrid.position` of ``time_s``, when the caller has it (one per weld,
        whatever the signal).
        """
        key = (signal, kind)
        if key not in self.envelopes:
            raise LimitsError(
                f"component {self.component!r} has no {kind} limits for signal {signal!r}; "
                f"it has: {', '.join(self.signals) or 'none'}"
            )
        if margin is None:
            margin = self.settings.margin if kind == "level" else self.settings.spike_margin
        aligned = margin * self.envelopes[key]
        if kind == "spike" and signal in self.spike_floor:
            aligned = np.maximum(aligned, self.spike_floor[signal])
        return self.grid.to_weld(aligned, time_s, phases, position)


@dataclass
class BuildReport:
    """What a build, extension or rebuild did for one component."""

    path: Path
    component: str
    added: list[str] = field(default_factory=list)
    already_present: list[str] = field(default_factory=list)
    screened_out: list[tuple[str, str]] = field(default_factory=list)
    excluded: list[str] = field(default_factory=list)
    unmatched: list[str] = field(default_factory=list)  # --exclude/--include ids not seen
    conflicts: list[tuple[str, str]] = field(default_factory=list)  # (weld id, why), not used
    n_welds: int = 0
    written: bool = False


def no_database(path: str | Path) -> LimitsError:
    """The error for a ``--limits`` path that holds no limits database."""
    path = Path(path)
    if path.is_file():
        return LimitsError(
            f"{path} is a file, not a limits database (a folder holding {MANIFEST}): give "
            "the folder `lfwbatch limits build ARCHIVE --out DB` made"
        )
    return LimitsError(
        f"no limits database at {path} ({MANIFEST} not found): build one with "
        f"`lfwbatch limits build ARCHIVE --out {path}`"
    )


class LimitsDatabase:
    """An opened limits database (read-only view of its manifest and envelopes)."""

    def __init__(self, path: Path, manifest: dict[str, Any]) -> None:
        self.path = path
        self.manifest = manifest
        self._envelopes: pl.DataFrame | None = None
        self._limits: dict[str, ComponentLimits] = {}  # per component, made on first use

    @classmethod
    def open(cls, path: str | Path) -> LimitsDatabase:
        """Open the database folder ``path``; missing or malformed is a LimitsError."""
        path = Path(path)
        file = path / MANIFEST
        if not file.is_file():
            raise no_database(path)
        try:
            manifest = json.loads(file.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise LimitsError(f"limits database {file} cannot be read: {exc}") from None
        if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
            raise LimitsError(f"{file} is not a lfwbatch limits manifest (format {FORMAT!r})")
        if manifest.get("schema_version") != SCHEMA_VERSION:
            raise LimitsError(
                f"{file} has schema version {manifest.get('schema_version')!r}, this lfwbatch "
                f"reads {SCHEMA_VERSION}: recompute it with `lfwbatch limits rebuild {path} ARCHIVE`"
            )
        return cls(path, manifest)

    @property
    def components(self) -> tuple[str, ...]:
        return tuple(sorted(self.manifest.get("components", {})))

    def entry(self, component: str) -> dict[str, Any]:
        """The manifest entry of ``component``; a LimitsError naming the ones it holds."""
        entries = self.manifest.get("components", {})
        if component not in entries:
            raise LimitsError(
                f"limits database {self.path} has no limits for component {component!r} "
                f"(it holds: {', '.join(self.components) or 'none'}); build them with "
                f"`lfwbatch limits build ARCHIVE --out {self.path} --component {component}`, "
                f"or recompute the database from an archive with `lfwbatch limits rebuild "
                f"{self.path} ARCHIVE`"
            )
        return entries[component]

    def check_compatible(
        self, component: str, sheet_sha256: str | None, model_sha256: str | None
    ) -> None:
        """Raise a LimitsError naming ``rebuild`` when the sheet or model hash differs."""
        entry = self.entry(component)
        for what, stored, given in (
            ("machine sheet", entry["sheet_sha256"], sheet_sha256),
            ("model", entry["model_sha256"], model_sha256),
        ):
            if given is not None and given != stored:
                todo = (
                    "run with the sheet they were built with (--machine SHEET), or recompute "
                    f"them for this one with `lfwbatch limits rebuild {self.path} ARCHIVE "
                    "--machine SHEET`"
                    if what == "machine sheet"
                    else f"recompute them with `lfwbatch limits rebuild {self.path} ARCHIVE`"
                )
                raise LimitsError(
                    f"limits for component {component!r} in {self.path} were built with "
                    f"{what} {stored[:12]}, this run uses {what} {given[:12]}: they do not fit "
                    f"any more; {todo}"
                )

    def component_limits(
        self,
        component: str,
        *,
        sheet_sha256: str | None = None,
        model_sha256: str | None = None,
    ) -> ComponentLimits:
        """The limits of ``component``, checked against the run's sheet and model hashes;
        made once per opened database (every weld of a batch asks for them)."""
        self.check_compatible(component, sheet_sha256, model_sha256)
        if component not in self._limits:
            self._limits[component] = self._component_limits(component)
        return self._limits[component]

    def _component_limits(self, component: str) -> ComponentLimits:
        """:meth:`component_limits` read from the manifest and the envelope table."""
        entry = self.entry(component)
        settings = LimitSettings.from_dict(entry["settings"], f"{self.path / MANIFEST} settings")
        n_welds = len(entry["welds"])
        if n_welds < settings.min_welds:
            raise LimitsError(
                f"component {component!r} in {self.path} has {n_welds} accepted welds, "
                f"{settings.min_welds} are needed: add {settings.min_welds - n_welds} more "
                f"fault-free welds with `lfwbatch limits build ARCHIVE --out {self.path} "
                f"--component {component}`"
            )
        envelopes = {k: v.astype(np.float64) for k, v in self.maxima(component).items()}
        counts = dict(entry["signals"])
        monitored = [s for s in counts if counts[s] >= settings.min_welds]
        grid = _check_grid(entry, self.path)
        n_tests = independent_tests(len(monitored), grid.size, settings.spike_jitter_points)
        spike_floor = {
            signal: tolerance_bound(
                welds, n_tests, settings.spike_false_alarm, settings.spike_confidence,
                settings.spike_jitter_points,
            )
            for signal, welds in self.spike_envelopes(component).items()
            if signal in monitored
        }  # fmt: skip
        return ComponentLimits(
            component=component,
            settings=settings,
            sheet_sha256=entry["sheet_sha256"],
            model_sha256=entry["model_sha256"],
            n_welds=n_welds,
            weld_counts=counts,
            envelopes=envelopes,
            sample_rate_hz=self.sample_rate_hz(component),
            spike_floor=spike_floor,
            forging_s=_median(entry["welds"], "forging_s"),
            frequency_hz=_median(entry["welds"], "frequency_hz"),
            recorded_at_hz=_median(entry["welds"], "recorded_rate_hz"),
            machines=self.machines(component),
        )

    def machines(self, component: str) -> tuple[str, ...] | None:
        """The machine ids the component's limits were learnt from (None: not recorded, or
        not known for every weld)."""
        machines = self.entry(component).get("machines")
        return tuple(machines) if isinstance(machines, list) and machines else None

    def sample_rate_hz(self, component: str) -> float:
        """The sample rate [Hz] the component's limits were learnt at (databases written
        before it was recorded: :data:`ARCHIVE_RATE_HZ`)."""
        rate = self.entry(component).get("sample_rate_hz")
        return float(rate) if isinstance(rate, int | float) and rate > 0 else ARCHIVE_RATE_HZ

    def weld_states(self, component: str) -> list[dict[str, Any]]:
        """Every weld the component's entry knows, by id: ``{"weld_id", "date", "state",
        "reason"}`` with state ``accepted``, ``screened_out`` (by the screening, with its
        reason), ``excluded`` (by ``--exclude``) or ``removed`` (by ``limits remove``);
        ``date`` is the day it was added (accepted welds) or None."""
        entry = self.entry(component)
        out = [
            {"weld_id": w["weld_id"], "date": (w.get("added_at") or "")[:10] or None,
             "state": "accepted", "reason": None}
            for w in entry["welds"]
        ]  # fmt: skip
        for w in entry["screened_out"]:
            reason = w.get("reason")
            if w.get("by") != "user":
                state = "screened_out"
            else:
                state = "removed" if reason == _REMOVED_REASON else "excluded"
            out.append({"weld_id": w["weld_id"], "date": None, "state": state, "reason": reason})
        return sorted(out, key=lambda w: w["weld_id"])

    def describe(self) -> dict[str, Any]:
        """A JSON-able summary of what the database holds (for ``lfwbatch limits show``)."""
        out: dict[str, Any] = {"path": str(self.path), "components": {}}
        for name in self.components:
            e = self.entry(name)
            out["components"][name] = {
                "welds": len(e["welds"]),
                "screened_out": e["screened_out"],
                "weld_list": self.weld_states(name),
                "sample_rate_hz": self.sample_rate_hz(name),
                "machines": self.machines(name),
                "signals": e["signals"],
                "sheet_sha256": e["sheet_sha256"],
                "model_sha256": e["model_sha256"],
                "settings": e["settings"],
                "created_at": e["created_at"],
                "updated_at": e["updated_at"],
            }
        return out

    def maxima(self, component: str) -> dict[tuple[str, str], np.ndarray]:
        """The stored un-margined maximum over welds per (signal, kind), aligned, float32."""
        grid = _check_grid(self.entry(component), self.path)
        rows = self._envelope_table().filter(pl.col("component") == component)
        out: dict[tuple[str, str], np.ndarray] = {}
        for (signal, kind), part in rows.group_by(["signal", "kind"], maintain_order=True):
            values = part.sort(["phase_index", "position"])["limit"].to_numpy()
            if values.size != grid.size:
                raise LimitsError(
                    f"limits database {self.path}: {signal}/{kind} of {component!r} has "
                    f"{values.size} points, expected {grid.size}; recompute it with "
                    f"`lfwbatch limits rebuild {self.path} ARCHIVE`"
                )
            out[(str(signal), str(kind))] = values.astype(np.float32)
        return out

    def spike_envelopes(self, component: str) -> dict[str, np.ndarray]:
        """Per signal the accepted welds' aligned spike envelopes, ``(welds, points)``
        float32, in weld-id order (the same however the welds were added)."""
        grid = _check_grid(self.entry(component), self.path)
        columns = ["weld_id", "signal", "kind", "envelope"]
        frames = [self._read(name, columns) for name in self.entry(component)["parts"]]
        if not frames:
            return {}
        rows = pl.concat(frames).filter(pl.col("kind") == "spike").sort(["signal", "weld_id"])
        out = {}
        for (signal,), part in rows.group_by(["signal"], maintain_order=True):
            values = np.stack(part["envelope"].to_numpy()).astype(np.float32)
            out[str(signal)] = values.reshape(len(part), grid.size)
        return out

    def weld_summaries(
        self, component: str, weld_ids: Collection[str] | None = None
    ) -> list[WeldSummary]:
        """The stored welds of ``component`` (those of ``weld_ids`` only, read without the
        others): aligned envelopes and statistics."""
        entry = self.entry(component)
        grid = _check_grid(entry, self.path)
        columns = ["component", "weld_id", "sha256", "signal", "kind", "rms", "peak", "envelope"]
        frames = [self._read(name, columns, weld_ids) for name in entry["parts"]]
        if not frames:
            return []
        return _summaries_from_rows(pl.concat(frames), grid)

    # ------------------------------------------------------------------ internals
    def _envelope_table(self) -> pl.DataFrame:
        if self._envelopes is None:
            self._envelopes = self._read(self.manifest["files"]["envelopes"])
        return self._envelopes

    def _read(
        self, name: str, columns: list[str] | None = None, weld_ids: Collection[str] | None = None
    ) -> pl.DataFrame:
        file = inside(self.path, name)
        try:
            if weld_ids is None:
                return pl.read_parquet(file, columns=columns)
            rows = pl.scan_parquet(file).filter(pl.col("weld_id").is_in(list(weld_ids)))
            return rows.select(columns or pl.all()).collect()
        except (OSError, pl.exceptions.PolarsError) as exc:
            raise LimitsError(
                f"limits database {self.path} is incomplete or damaged ({name}: {exc}); "
                f"recompute it with `lfwbatch limits rebuild {self.path} ARCHIVE`"
            ) from None


def inside(folder: Path, name: object) -> Path:
    """``folder / name`` for a manifest's file name; a name that is not a plain file name in
    the folder (a path, ``..``, absolute) is a LimitsError and is never opened."""
    if (
        not isinstance(name, str)
        or name in ("", ".", "..")
        or Path(name).name != name
        or "\\" in name
    ):
        raise LimitsError(
            f"limits database {folder}: {MANIFEST} names the file {name!r}, which is not a "
            f"file name inside the database folder; the manifest was edited or damaged: "
            f"recompute it with `lfwbatch limits rebuild {folder} ARCHIVE`"
        )
    return folder / name


def open_limits(path: str | Path) -> LimitsDatabase:
    """Open a limits database folder (see :meth:`LimitsDatabase.open`)."""
    return LimitsDatabase.open(path)


# ---------------------------------------------------------------------- build / extend
def build_limits(
    path: str | Path,
    summaries: Iterable[WeldSummary],
    *,
    component: str,
    sheet_sha256: str,
    model_sha256: str,
    sample_rate_hz: float = ARCHIVE_RATE_HZ,
    settings: LimitSettings | None = None,
    exclude: Collection[str] = (),
    include: Collection[str] = (),
    replace: bool = False,
) -> BuildReport:
    """Build or extend the limits of ``component`` in the database folder ``path``.

    New welds are screened against the component's accepted ones (and each other); the
    accepted ones raise the stored maximum, old welds are not recomputed. A weld already
    in the database (same ``weld_id`` and content hash, accepted or screened out) is not
    counted twice; the same id with other content is not used and is listed in the
    report's ``conflicts`` (the other welds go on). ``exclude`` ids are left
    out (reported), ``include`` ids are accepted whatever the screening says.
    ``replace=True`` (rebuild) discards the component's stored welds and limits first,
    keeping the user's exclusions and, unless ``settings`` is given, the stored settings.
    Fewer than ``settings.min_welds`` accepted welds is a LimitsError saying how many more
    are needed; nothing is written then. ``sample_rate_hz`` [Hz] is the rate the summaries
    were made at; extending a component learnt at another rate is a LimitsError.
    """
    path = Path(path)
    manifest = _load_or_new(path)
    old = manifest["components"].get(component)
    exclude, include = set(exclude), set(include)
    user_records: dict[str, dict[str, Any]] = {}
    if old is not None and replace:
        user_records = {r["weld_id"]: r for r in old["screened_out"] if r.get("by") == "user"}
        settings = settings or LimitSettings.from_dict(old["settings"])
        old = None
    settings = _resolve_settings(old, settings, component, path)
    db = LimitsDatabase(path, manifest)
    if old is not None:
        db.check_compatible(component, sheet_sha256, model_sha256)
        _check_grid(old, path)
        learnt = db.sample_rate_hz(component)
        if abs(learnt - sample_rate_hz) > 1e-3 * learnt:
            raise LimitsError(
                f"limits of component {component!r} in {path} were learnt at {learnt:g} Hz, "
                f"these welds are summarised at {sample_rate_hz:g} Hz: resample them onto "
                f"{learnt:g} Hz (--resample {learnt:g}) or rebuild the component"
            )
    report = BuildReport(path=path, component=component)
    accepted_old = {w["weld_id"]: w for w in (old or {}).get("welds", [])}
    rejected_old = {w["weld_id"]: w for w in (old or {}).get("screened_out", [])}
    rejected_old.update({w: r for w, r in user_records.items() if w not in include})
    conflict = sorted(exclude & set(accepted_old))
    if conflict:
        raise LimitsError(
            f"weld(s) {', '.join(conflict)} are already in the limits of {component!r}; "
            f"take them out with `lfwbatch limits remove {path} {' '.join(conflict)}`"
        )
    candidates: list[WeldSummary] = []
    new_rejected: list[dict[str, Any]] = []
    seen: dict[str, str] = {}
    for s in summaries:
        _check_summary(s, component, settings)
        known = (accepted_old.get(s.weld_id) or rejected_old.get(s.weld_id) or {}).get("sha256")
        clash = [
            other
            for other in (seen.get(s.weld_id), None if s.weld_id in user_records else known)
            if other is not None and other != s.sha256
        ]
        if clash:
            report.conflicts.append(
                (
                    s.weld_id,
                    f"weld {s.weld_id!r} appears with two different contents (hashes "
                    f"{clash[0][:12]} and {s.sha256[:12]}); weld ids must be unique per "
                    "component: this one is not used",
                )
            )
            continue
        if s.weld_id in seen:
            continue
        seen[s.weld_id] = s.sha256
        if s.weld_id in accepted_old:
            report.already_present.append(s.weld_id)
        elif s.weld_id in rejected_old and s.weld_id not in include:
            by_user = rejected_old[s.weld_id].get("by") == "user"
            (report.excluded if by_user else report.already_present).append(s.weld_id)
        elif s.weld_id in exclude:
            new_rejected.append(_record(s, _EXCLUDED_REASON, "user"))
            report.excluded.append(s.weld_id)
        else:
            candidates.append(s)
    report.unmatched = sorted(
        (exclude | include) - set(seen) - set(accepted_old) - set(rejected_old)
    )
    report.n_welds = len(accepted_old)
    if not candidates and not new_rejected and old is not None:
        return report
    need = settings.min_welds
    reference = (
        db.weld_summaries(component, [w["weld_id"] for w in old["welds"][-SCREEN_REFERENCE:]])
        if old is not None
        else []
    )
    have = len(reference) + len(candidates)
    if have < need:
        raise LimitsError(
            f"component {component!r} has {have} welds to learn limits from "
            f"({len(reference)} in the database, {len(candidates)} new), {need} are needed: "
            f"add {need - have} more fault-free welds"
        )
    accepted = []
    for s, v in zip(candidates, screen(candidates, reference, settings, component), strict=True):
        if v.accepted or s.weld_id in include:
            accepted.append(s)
        else:
            new_rejected.append(_record(s, v.reason, "screening"))
            report.screened_out.append((s.weld_id, v.reason))
    total = len(reference) + len(accepted)
    if total < need:
        listed = "; ".join(f"{w}: {r}" for w, r in report.screened_out[:5])
        raise LimitsError(
            f"component {component!r} would have {total} accepted fault-free welds, {need} are "
            f"needed: add {need - total} more (screened out: {listed or 'none'})"
        )
    now = _now()
    start = db.maxima(component) if old is not None else {}
    maxima, counts = _maxima(accepted, start, (old or {}).get("signals"))
    added = {s.weld_id for s in accepted}
    welds = list(accepted_old.values()) + [_record(s, added_at=now) for s in accepted]
    entry = {
        "component": component,
        "sheet_sha256": sheet_sha256,
        "model_sha256": model_sha256,
        "sample_rate_hz": float(sample_rate_hz),
        "settings": settings.to_dict(),
        "grid": {"phases": list(PHASES), "points_per_phase": settings.points_per_phase},
        "signals": counts,
        "machines": _machines(welds),
        "welds": welds,
        "screened_out": [r for w, r in rejected_old.items() if w not in added] + new_rejected,
        "parts": list((old or {}).get("parts", [])),
        "created_at": (old or {}).get("created_at", now),
        "updated_at": now,
    }
    if accepted:
        entry["parts"].append(_write_table(path, "welds", _part_table(component, accepted)))
    _write_manifest(path, manifest, entry, maxima)
    report.added = [s.weld_id for s in accepted]
    report.n_welds = total
    report.written = True
    return report


def rebuild_limits(
    path: str | Path,
    summaries: Iterable[WeldSummary],
    *,
    component: str,
    sheet_sha256: str,
    model_sha256: str,
    sample_rate_hz: float = ARCHIVE_RATE_HZ,
    settings: LimitSettings | None = None,
    exclude: Collection[str] = (),
    include: Collection[str] = (),
) -> BuildReport:
    """Recompute ``component`` from scratch (after a model, sheet or settings change),
    keeping the user's exclusions and, unless ``settings`` is given, the stored settings."""
    return build_limits(
        path,
        summaries,
        component=component,
        sheet_sha256=sheet_sha256,
        model_sha256=model_sha256,
        sample_rate_hz=sample_rate_hz,
        settings=settings,
        exclude=exclude,
        include=include,
        replace=True,
    )


def remove_welds(
    path: str | Path, component: str, weld_ids: Collection[str], lock_wait_s: float = 0.0
) -> list[str]:
    """Take welds out of ``component``'s limits and recompute the maximum over the rest.

    Removed welds are recorded as excluded by the user, so a later build from the same
    archive does not add them again. Returns the removed ids; an unknown id is an error.
    A component left with fewer than ``min_welds`` welds stays in the database but cannot
    be used until welds are added. The database is locked while it is written
    (``lock_wait_s`` [s]: how long to wait for another writer).
    """
    path = Path(path)
    LimitsDatabase.open(path)  # a missing database is its own error, not a lock
    with folder_lock(path, lock_wait_s, what=f"limits database {path}"):
        return _remove(path, component, weld_ids)


def _remove(path: Path, component: str, weld_ids: Collection[str]) -> list[str]:
    db = LimitsDatabase.open(path)
    entry = dict(db.entry(component))
    _check_grid(entry, path)
    known = {w["weld_id"]: w for w in entry["welds"]}
    drop = set(weld_ids)
    unknown = sorted(drop - set(known))
    if unknown:
        others = {w["weld_id"]: w for w in entry["screened_out"]}
        why = "; ".join(
            f"{w} is not in the database"
            if w not in others
            else f"{w} is not among its accepted welds (it was left out: {others[w]['reason']})"
            for w in unknown
        )
        raise LimitsError(
            f"cannot remove from component {component!r} of {path}: {why}; nothing was "
            f"removed (the {len(known)} accepted welds are listed by `lfwbatch limits show "
            f"{path}`)"
        )
    remaining = [s for s in db.weld_summaries(component) if s.weld_id not in drop]
    maxima, counts = _maxima(remaining)
    removed = [
        {"weld_id": w, "sha256": known[w]["sha256"], "reason": _REMOVED_REASON, "by": "user"}
        for w in sorted(drop)
    ]
    kept = [w for w in entry["welds"] if w["weld_id"] not in drop]
    entry.update(
        signals=counts,
        machines=_machines(kept),
        welds=kept,
        screened_out=entry["screened_out"] + removed,
        parts=[_write_table(path, "welds", _part_table(component, remaining))] if remaining else [],
        updated_at=_now(),
    )
    _write_manifest(path, db.manifest, entry, maxima)
    return sorted(drop)


# ---------------------------------------------------------------------- writing
def _write_manifest(
    path: Path,
    manifest: dict[str, Any],
    entry: dict[str, Any],
    maxima: Mapping[tuple[str, str], np.ndarray],
) -> None:
    """Write the envelopes of every component with ``entry``'s new maxima, then the
    manifest naming them, then delete the files no longer named."""
    component = entry["component"]
    grid = PhaseGrid(entry["grid"]["points_per_phase"])
    mine = _envelope_frame(component, maxima, grid)
    if manifest["files"]:
        others = LimitsDatabase(path, manifest)._envelope_table()
        mine = pl.concat([others.filter(pl.col("component") != component), mine])
    table = mine.sort(["component", "signal", "kind", "phase_index", "position"]).to_arrow()
    manifest["files"] = {"envelopes": _write_table(path, "envelopes", table)}
    manifest["components"][component] = entry
    manifest["components"] = dict(sorted(manifest["components"].items()))
    manifest["updated_at"] = entry["updated_at"]
    write_json(manifest, path / MANIFEST)
    _collect_garbage(path, manifest)


def _median(welds: list[dict[str, Any]], key: str) -> float:
    """Median of ``key`` (``forging_s`` [s], ``frequency_hz`` [Hz]) over the accepted welds'
    records that keep it (NaN: none)."""
    held = [w[key] for w in welds if isinstance(w.get(key), int | float)]
    return float(np.median(held)) if held else float("nan")


def _machines(welds: list[dict[str, Any]]) -> list[str] | None:
    """The sorted machine ids of the weld records; None when a record has none (a weld
    whose metadata did not say, a database written before they were kept)."""
    ids = [w.get("machine_id") for w in welds]
    return sorted(set(ids)) if ids and all(isinstance(i, str) and i for i in ids) else None


def _record(
    s: WeldSummary, reason: str | None = None, by: str | None = None, added_at: str | None = None
) -> dict[str, Any]:
    rec: dict[str, Any] = {"weld_id": s.weld_id, "sha256": s.sha256}
    if s.machine_id is not None:
        rec["machine_id"] = s.machine_id
    if np.isfinite(s.forging_s):
        rec["forging_s"] = round(float(s.forging_s), 4)
    for key in ("frequency_hz", "recorded_rate_hz"):
        if np.isfinite(getattr(s, key)):
            rec[key] = round(float(getattr(s, key)), 4)
    if added_at is not None:
        rec["added_at"] = added_at
    if reason is not None:
        rec.update(reason=reason, by=by)
    return rec


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _write_table(path: Path, prefix: str, table: pa.Table) -> str:
    """Write ``table`` as ``prefix-<content hash>.parquet`` (atomically); returns the name."""
    path.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    pq.write_table(table, buffer, compression=PARQUET_COMPRESSION)
    data = buffer.getvalue()
    name = f"{prefix}-{hashlib.sha256(data).hexdigest()[:20]}.parquet"
    if not (path / name).is_file():
        atomic_write_bytes(path / name, data)
    return name


def _collect_garbage(path: Path, manifest: dict[str, Any]) -> None:
    used = {manifest["files"]["envelopes"]}
    for entry in manifest["components"].values():
        used.update(entry["parts"])
    for prefix in ("envelopes", "welds"):
        for file in path.glob(f"{prefix}-*.parquet"):
            if file.name not in used:
                file.unlink(missing_ok=True)


def _part_table(component: str, welds: list[WeldSummary]) -> pa.Table:
    rows = [(s, i, j) for s in welds for i in range(len(s.signals)) for j in range(len(KINDS))]
    size = welds[0].envelopes.shape[-1]
    env = np.stack([s.envelopes[i, j] for s, i, j in rows]).astype(np.float32)
    rms = np.stack([s.rms[i, j] for s, i, j in rows])
    peak = np.stack([s.peak[i, j] for s, i, j in rows])
    return pa.table(
        {
            "component": pa.array([component] * len(rows)),
            "weld_id": pa.array([s.weld_id for s, _, _ in rows]),
            "sha256": pa.array([s.sha256 for s, _, _ in rows]),
            "signal": pa.array([s.signals[i] for s, i, _ in rows]),
            "kind": pa.array([KINDS[j] for _, _, j in rows]),
            "envelope": pa.FixedSizeListArray.from_arrays(pa.array(env.ravel()), size),
            "rms": pa.FixedSizeListArray.from_arrays(pa.array(rms.ravel()), len(PHASES)),
            "peak": pa.FixedSizeListArray.from_arrays(pa.array(peak.ravel()), len(PHASES)),
        }
    )


def _summaries_from_rows(rows: pl.DataFrame, grid: PhaseGrid) -> list[WeldSummary]:
    out = []
    kind_index = {k: j for j, k in enumerate(KINDS)}
    for (weld_id,), part in rows.group_by(["weld_id"], maintain_order=True):
        signals = tuple(sorted(set(part["signal"].to_list())))
        index = {s: i for i, s in enumerate(signals)}
        env = np.zeros((len(signals), len(KINDS), grid.size), dtype=np.float32)
        rms = np.full((len(signals), len(KINDS), len(PHASES)), np.nan)
        peak = np.full_like(rms, np.nan)
        e, r, p = (part[c].to_numpy() for c in ("envelope", "rms", "peak"))
        for n, (signal, kind) in enumerate(zip(part["signal"], part["kind"], strict=True)):
            i, j = index[signal], kind_index[kind]
            rms[i, j], peak[i, j], env[i, j] = r[n], p[n], e[n]
        out.append(
            WeldSummary(
                str(weld_id),
                str(part["component"][0]),
                str(part["sha256"][0]),
                signals,
                env,
                rms,
                peak,
            )
        )
    return out


def _maxima(
    welds: list[WeldSummary],
    maxima: dict[tuple[str, str], np.ndarray] | None = None,
    counts: dict[str, int] | None = None,
) -> tuple[dict[tuple[str, str], np.ndarray], dict[str, int]]:
    """Fold welds into a running maximum per (signal, kind) and a weld count per signal."""
    maxima = dict(maxima or {})
    counts = dict(counts or {})
    for s in welds:
        for i, signal in enumerate(s.signals):
            counts[signal] = counts.get(signal, 0) + 1
            for j, kind in enumerate(KINDS):
                env = np.asarray(s.envelopes[i, j], dtype=np.float32)
                key = (signal, kind)
                maxima[key] = env.copy() if key not in maxima else np.maximum(maxima[key], env)
    return maxima, dict(sorted(counts.items()))


def _envelope_frame(
    component: str, maxima: Mapping[tuple[str, str], np.ndarray], grid: PhaseGrid
) -> pl.DataFrame:
    n = grid.points_per_phase
    phase_index = np.repeat(np.arange(len(grid.phases), dtype=np.int32), n)
    position = np.tile(np.arange(n, dtype=np.int32), len(grid.phases))
    frames = [
        pl.DataFrame(
            {
                "component": [component] * grid.size,
                "signal": [signal] * grid.size,
                "kind": [kind] * grid.size,
                "phase": [grid.phases[k] for k in phase_index],
                "phase_index": phase_index,
                "position": position,
                "limit": values.astype(np.float64),
            }
        )
        for (signal, kind), values in sorted(maxima.items())
    ]
    if not frames:
        return pl.DataFrame(
            schema={
                "component": pl.String, "signal": pl.String, "kind": pl.String, "phase": pl.String,
                "phase_index": pl.Int32, "position": pl.Int32, "limit": pl.Float64,
            }
        )  # fmt: skip
    return pl.concat(frames)


# ---------------------------------------------------------------------- checks
def _load_or_new(path: Path) -> dict[str, Any]:
    if (path / MANIFEST).is_file():
        return LimitsDatabase.open(path).manifest
    if path.exists() and not path.is_dir():
        raise LimitsError(f"limits database path {path} is a file; give a folder")
    return {"format": FORMAT, "schema_version": SCHEMA_VERSION, "files": {}, "components": {}}


def _resolve_settings(
    old: dict[str, Any] | None, settings: LimitSettings | None, component: str, path: Path
) -> LimitSettings:
    if old is None:
        return settings or LimitSettings()
    stored = LimitSettings.from_dict(old["settings"], f"{path / MANIFEST} settings")
    if settings is None:
        return stored
    if settings.build_key() != stored.build_key():
        diff = ", ".join(
            f"{k} {stored.build_key()[k]} -> {v}"
            for k, v in settings.build_key().items()
            if stored.build_key()[k] != v
        )
        raise LimitsError(
            f"limits of component {component!r} in {path} were built with other envelope "
            f"settings ({diff}); recompute them with `lfwbatch limits rebuild {path} ARCHIVE`"
        )
    return settings


def _check_summary(s: WeldSummary, component: str, settings: LimitSettings) -> None:
    if s.component != component:
        raise LimitsError(
            f"weld {s.weld_id!r} is of component {s.component!r}, not {component!r}: limits "
            "are kept per component (select the welds of one component)"
        )
    if s.build_key != settings.build_key():
        raise LimitsError(
            f"weld {s.weld_id!r} was summarised with envelope settings {s.build_key}, the "
            f"database uses {settings.build_key()}: summarise it with the database's settings"
        )


def _check_grid(entry: Mapping[str, Any], path: Path) -> PhaseGrid:
    grid = entry.get("grid", {})
    if list(grid.get("phases", [])) != list(PHASES):
        raise LimitsError(
            f"limits database {path} uses phases {grid.get('phases')}, this lfwbatch uses "
            f"{list(PHASES)}: recompute it with `lfwbatch limits rebuild {path} ARCHIVE`"
        )
    return PhaseGrid(int(grid["points_per_phase"]))
