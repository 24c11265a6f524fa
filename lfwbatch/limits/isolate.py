"""Fault isolation: score the detected pattern against fault signatures kept as data.

The thesis isolates with a logic diagram (its figure 60, lost from the text) and the
Appendix 6 code, which tests exact sets of tripped signals. Which *secondary* signals trip
depends on how tight each signal's limits are (the thesis's Tables 10–12 and its code
already disagree), so an exact-set rule breaks as soon as limits change. Here each
signature (``signatures.toml``) says where and how its fault appears and every signature is
scored in [0, 1] as a weighted mean of five parts (docs/limits.md):

- leading: for each leading signal the share h of its fault time that lies where that
  signal shows the fault (its own ``phases``, else the signature's); weight-averaged h;
- phases: the share of all fault-episode time that lies in the signature's phases (and,
  with ``onset_phases``, whether the first fault starts there);
- character: measured on the leading signal of highest weight × h, inside its phases:
  each range given scores 1 inside and falls off as the ratio outside (halving per octave
  for ``band_hz``); the mean is scaled by that signal's h;
- table: the share of the thesis trip table's signals whose tripped state matches;
- quiet: the share of the signals the fault cannot disturb (``quiet``) that did not trip.

Parts that a signature does not define, or that no monitored signal can show, drop out of
the mean. The best signature wins if it scores at least ``min_score``; otherwise the
pattern is reported as unknown.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from lfwbatch.channels import ALL_CHANNELS, PHASES
from lfwbatch.errors import LimitsError
from lfwbatch.limits.detect import SignalDetection
from lfwbatch.limits.phase_time import PhaseGrid, PhaseTimes

DEFAULT_WEIGHTS: Mapping[str, float] = MappingProxyType(
    {"leading": 0.35, "phases": 0.25, "character": 0.25, "table": 0.15, "quiet": 0.15}
)
CHARACTER_KEYS: tuple[str, ...] = ("duty", "band_hz", "episodes", "spike_signals", "offset")
DETECTORS: tuple[str, ...] = ("level", "spike", "any")
_FAULT_KEYS = {
    "name", "diagnosis", "cause", "action", "detector", "phases", "onset_phases", "leading",
    "character", "table", "quiet", "weights", "source",
}  # fmt: skip
_LEADING_KEYS = ("weight", "phases")
_REQUIRED = ("name", "diagnosis", "cause", "action", "detector", "phases", "leading")
_BAND_PAD_S = 0.25  # residual taken this far either side of the episodes for the spectrum


@dataclass(frozen=True)
class Signature:
    """One fault signature (a ``[fault.ID]`` table of ``signatures.toml``)."""

    id: str
    name: str
    diagnosis: str
    cause: str
    action: str
    detector: str
    phases: tuple[str, ...]
    onset_phases: tuple[str, ...]
    leading: Mapping[str, float]
    character: Mapping[str, tuple[float, float]]
    table: Mapping[str, bool]
    weights: Mapping[str, float]
    source: str = ""
    leading_phases: Mapping[str, tuple[str, ...]] = field(
        default_factory=lambda: MappingProxyType({})
    )
    quiet: tuple[str, ...] = ()

    def phases_of(self, signal: str) -> tuple[str, ...]:
        """Where leading ``signal`` shows the fault (its own phases, else the signature's)."""
        return self.leading_phases.get(signal, self.phases)


@dataclass(frozen=True)
class SignatureTable:
    """All known faults, and what to say when none matches."""

    faults: tuple[Signature, ...]
    unknown_diagnosis: str
    unknown_action: str

    def get(self, fault_id: str) -> Signature:
        for f in self.faults:
            if f.id == fault_id:
                return f
        raise LimitsError(
            f"no fault signature {fault_id!r}; known: {', '.join(f.id for f in self.faults)}"
        )


@dataclass(frozen=True)
class Candidate:
    """A signature's score [0..1] and the scores of its parts."""

    fault_case: str
    score: float
    parts: Mapping[str, float]


@dataclass(frozen=True)
class Isolation:
    """Candidates best first; ``chosen`` is None when nothing scores ``min_score``."""

    candidates: tuple[Candidate, ...]
    chosen: Signature | None


# ---------------------------------------------------------------------- loading
def load_signatures(*site_files: str | Path, shipped: bool = True) -> SignatureTable:
    """The shipped signature table, extended (or overridden by id) by ``site_files``."""
    sources: list[tuple[str, dict[str, Any]]] = []
    if shipped:
        text = resources.files("lfwbatch.limits").joinpath("signatures.toml").read_text("utf-8")
        sources.append(("lfwbatch/limits/signatures.toml", _parse(text, "signatures.toml")))
    for f in site_files:
        try:
            text = Path(f).read_text(encoding="utf-8")
        except OSError as exc:
            raise LimitsError(f"cannot read fault signatures {f}: {exc.strerror or exc}") from None
        sources.append((str(f), _parse(text, str(f))))
    faults: dict[str, Signature] = {}
    unknown = {"diagnosis": "Unknown fault pattern", "action": "Call the mechanical engineer."}
    problems: list[str] = []
    for where, data in sources:
        extra = sorted(set(data) - {"schema", "unknown", "fault"})
        if extra:
            problems.append(
                f"{where}: unknown top-level key(s) {', '.join(extra)}; allowed: schema, unknown, fault"
            )
        if data.get("schema", 1) != 1:
            problems.append(f"{where}: schema {data.get('schema')!r} is not supported (1)")
        for key, value in data.get("unknown", {}).items():
            if key not in unknown:
                problems.append(
                    f"{where}: [unknown] key {key!r} unknown; allowed: diagnosis, action"
                )
            else:
                unknown[key] = str(value)
        for fid, table in data.get("fault", {}).items():
            sig = _signature(fid, table, f"{where} [fault.{fid}]", problems)
            if sig is not None:
                faults[fid] = sig
    if not faults and not problems:
        problems.append("no [fault.ID] signatures defined")
    if problems:
        raise LimitsError("fault signatures: " + "; ".join(problems))
    return SignatureTable(tuple(faults.values()), unknown["diagnosis"], unknown["action"])


def _parse(text: str, where: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise LimitsError(f"fault signatures {where} are not valid TOML: {exc}") from None


def _signature(fid: str, t: Any, where: str, problems: list[str]) -> Signature | None:
    if not isinstance(t, dict):
        problems.append(f"{where}: must be a table")
        return None
    n = len(problems)
    unknown = sorted(set(t) - _FAULT_KEYS)
    if unknown:
        problems.append(
            f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(_FAULT_KEYS))}"
        )
    problems.extend(f"{where}: missing key {k!r}" for k in _REQUIRED if k not in t)
    if len(problems) > n:
        return None
    if t["detector"] not in DETECTORS:
        problems.append(
            f"{where}: detector {t['detector']!r} must be one of {', '.join(DETECTORS)}"
        )
    phases = _phase_list(t.get("phases"), f"{where} phases", problems)
    onset = _phase_list(
        t.get("onset_phases", []), f"{where} onset_phases", problems, allow_empty=True
    )
    leading, leading_phases = _leading_of(t.get("leading"), f"{where} leading", problems)
    quiet = t.get("quiet", [])
    if not isinstance(quiet, list) or not all(isinstance(q, str) for q in quiet):
        problems.append(f"{where} quiet: must be a list of signal names")
        quiet = []
    for q in quiet:
        if q not in ALL_CHANNELS:
            problems.append(f"{where} quiet: unknown signal {q!r}")
    table = t.get("table", {})
    if not isinstance(table, dict) or not all(isinstance(v, bool) for v in table.values()):
        problems.append(f"{where} table: must map signal names to true/false")
        table = {}
    for s in table:
        if s not in ALL_CHANNELS:
            problems.append(f"{where} table: unknown signal {s!r}")
    character = {}
    for key, rng in dict(t.get("character", {})).items():
        if key not in CHARACTER_KEYS:
            problems.append(
                f"{where} character: unknown key {key!r}; allowed: {', '.join(CHARACTER_KEYS)}"
            )
            continue
        ok = (
            isinstance(rng, list) and len(rng) == 2 and all(isinstance(v, int | float) for v in rng)
        )
        if not ok or not 0 <= rng[0] <= rng[1]:
            problems.append(f"{where} character.{key}: must be [low, high] with 0 <= low <= high")
            continue
        character[key] = (float(rng[0]), float(rng[1]))
    weights = dict(DEFAULT_WEIGHTS)
    given = _weights_of(t.get("weights", {}), f"{where} weights", problems, allow_empty=True)
    for key in given:
        if key not in DEFAULT_WEIGHTS:
            problems.append(
                f"{where} weights: unknown key {key!r}; allowed: {', '.join(DEFAULT_WEIGHTS)}"
            )
    weights.update(given)
    if len(problems) > n:
        return None
    return Signature(
        id=fid,
        name=str(t["name"]),
        diagnosis=str(t["diagnosis"]),
        cause=str(t["cause"]),
        action=str(t["action"]),
        detector=t["detector"],
        phases=phases,
        onset_phases=onset,
        leading=MappingProxyType(leading),
        character=MappingProxyType(character),
        table=MappingProxyType(dict(table)),
        weights=MappingProxyType(weights),
        source=str(t.get("source", "")),
        leading_phases=MappingProxyType(leading_phases),
        quiet=tuple(quiet),
    )


def _phase_list(
    value: Any, where: str, problems: list[str], allow_empty: bool = False
) -> tuple[str, ...]:
    if not isinstance(value, list) or (not value and not allow_empty):
        problems.append(f"{where}: must be a list of phases from {', '.join(PHASES)}")
        return ()
    bad = [p for p in value if p not in PHASES]
    if bad:
        problems.append(f"{where}: unknown phase(s) {bad}; allowed: {', '.join(PHASES)}")
    return tuple(p for p in PHASES if p in value)


def _leading_of(
    value: Any, where: str, problems: list[str]
) -> tuple[dict[str, float], dict[str, tuple[str, ...]]]:
    """Leading signals: ``signal = weight`` or ``signal = { weight = w, phases = [...] }``."""
    if not isinstance(value, dict) or not value:
        problems.append(f"{where}: must be a table of signal = weight")
        return {}, {}
    plain: dict[str, Any] = {}
    phases: dict[str, tuple[str, ...]] = {}
    for k, v in value.items():
        if not isinstance(v, dict):
            plain[k] = v
            continue
        extra = sorted(set(v) - set(_LEADING_KEYS))
        if extra or "weight" not in v:
            problems.append(
                f"{where}.{k}: needs 'weight' and may have 'phases'"
                + (f"; unknown key(s) {', '.join(extra)}" if extra else "")
            )
            continue
        plain[k] = v["weight"]
        if "phases" in v:
            phases[k] = _phase_list(v["phases"], f"{where}.{k} phases", problems)
    return _weights_of(plain, where, problems, signals=True), phases


def _weights_of(
    value: Any, where: str, problems: list[str], signals: bool = False, allow_empty: bool = False
) -> dict[str, float]:
    if not isinstance(value, dict) or (not value and not allow_empty):
        problems.append(f"{where}: must be a table of name = weight")
        return {}
    out = {}
    for k, v in value.items():
        if signals and k not in ALL_CHANNELS:
            problems.append(f"{where}: unknown signal {k!r}")
        elif not isinstance(v, int | float) or isinstance(v, bool) or v < 0 or not math.isfinite(v):
            problems.append(f"{where}: weight of {k!r} must be a number >= 0")
        else:
            out[k] = float(v)
    return out


# ---------------------------------------------------------------------- scoring
def isolate(
    detections: Mapping[str, SignalDetection],
    time_s: np.ndarray,
    phases: PhaseTimes,
    table: SignatureTable,
    min_score: float,
) -> Isolation:
    """Score every signature against the detected faults; nothing faulted → no candidates."""
    if not any(d.tripped for d in detections.values()):
        return Isolation((), None)
    grid = PhaseGrid(2)
    bounds = grid.boundaries(phases)
    t = np.asarray(time_s, dtype=np.float64)
    cands = [_score(sig, detections, t, bounds) for sig in table.faults]
    cands.sort(key=lambda c: (-c.score, c.fault_case))
    best = cands[0]
    chosen = table.get(best.fault_case) if best.score >= min_score else None
    return Isolation(tuple(cands), chosen)


def _score(
    sig: Signature, dets: Mapping[str, SignalDetection], t: np.ndarray, bounds: np.ndarray
) -> Candidate:
    spans = _spans(sig.phases, bounds)
    eps = {s: _episodes(d, sig.detector) for s, d in dets.items()}
    inside = {s: _overlap(e, spans) for s, e in eps.items()}
    parts: dict[str, float] = {}

    leading = {s: w for s, w in sig.leading.items() if s in dets}
    own = {s: _spans(sig.phases_of(s), bounds) for s in leading}
    # how much of each leading signal's fault time lies where that signal shows the fault
    hit = {s: _share(eps[s], own[s]) for s in leading}
    if leading and sum(leading.values()) > 0:
        parts["leading"] = sum(w * hit[s] for s, w in leading.items()) / sum(leading.values())

    total = sum(_duration(e) for e in eps.values())
    if total > 0:
        phase_part = sum(inside.values()) / total
        if sig.onset_phases:
            first = min(float(e[0, 0]) for e in eps.values() if e.shape[0])
            onset_spans = _spans(sig.onset_phases, bounds)
            phase_part = 0.5 * phase_part + 0.5 * float(any(a <= first < b for a, b in onset_spans))
        parts["phases"] = phase_part
    else:
        parts["phases"] = 0.0

    if sig.character:
        primary = max(
            (s for s in leading if hit[s] > 0),
            key=lambda s: (leading[s] * hit[s], dets[s].peak_ratio),
            default=None,
        )
        weight = hit[primary] if primary is not None else 1.0  # weak presence, weak evidence
        where = own[primary] if primary is not None else spans
        parts["character"] = weight * _character(sig, primary, dets, eps, spans, where, t)

    checked = [s for s in sig.table if s in dets]
    if checked:
        parts["table"] = sum(dets[s].tripped == sig.table[s] for s in checked) / len(checked)
    quiet = [s for s in sig.quiet if s in dets]
    if quiet:
        parts["quiet"] = sum(not dets[s].tripped for s in quiet) / len(quiet)

    weights = {k: sig.weights.get(k, 0.0) for k in parts}
    norm = sum(weights.values())
    score = sum(weights[k] * parts[k] for k in parts) / norm if norm > 0 else 0.0
    return Candidate(sig.id, float(min(1.0, max(0.0, score))), MappingProxyType(parts))


def _character(
    sig: Signature,
    primary: str | None,
    dets: Mapping[str, SignalDetection],
    eps: Mapping[str, np.ndarray],
    spans: Sequence[tuple[float, float]],
    where: Sequence[tuple[float, float]],
    t: np.ndarray,
) -> float:
    """Mean range score of the signature's character; ``spike_signals`` counts over the
    signature's ``spans``, the rest is measured on ``primary`` inside its own ``where``."""
    scores = []
    where_s = sum(b - a for a, b in where)
    for key, (lo, hi) in sig.character.items():
        if key == "spike_signals":
            n = sum(_overlap(d.spike_episodes, spans) > 0 for d in dets.values())
            scores.append(_in_range(float(n), lo, hi))
            continue
        if primary is None:
            scores.append(0.0)
            continue
        clipped = _clip(eps[primary], where)
        if key == "duty":
            duty = float(np.sum(clipped[:, 1] - clipped[:, 0])) / where_s if where_s > 0 else 0.0
            scores.append(_in_range(duty, lo, hi))
        elif key == "episodes":
            scores.append(_in_range(float(clipped.shape[0]), lo, hi))
        elif key == "band_hz":
            f = dominant_frequency(dets[primary].residual, t, clipped, where)
            scores.append(0.0 if f is None else _in_range(f, lo, hi))
        elif key == "offset":
            mask = _mask(t, clipped)
            r = np.nan_to_num(dets[primary].residual[mask])
            rms = float(np.sqrt(np.mean(r * r))) if r.size else 0.0
            scores.append(_in_range(abs(float(np.mean(r))) / rms if rms > 0 else 0.0, lo, hi))
    return float(np.mean(scores)) if scores else 0.0


def dominant_frequency(
    residual: np.ndarray,
    time_s: np.ndarray,
    episodes: np.ndarray,
    spans: Sequence[tuple[float, float]],
) -> float | None:
    """Dominant frequency [Hz] of a residual over its fault episodes (padded by 0.25 s,
    kept inside ``spans``): peak of the Hann-windowed spectrum, DC excluded."""
    if episodes.shape[0] == 0:
        return None
    lo = max(float(episodes[0, 0]) - _BAND_PAD_S, min(a for a, _ in spans))
    hi = min(float(episodes[-1, 1]) + _BAND_PAD_S, max(b for _, b in spans))
    i0, i1 = np.searchsorted(time_s, [lo, hi])
    seg = np.nan_to_num(np.asarray(residual[i0:i1], dtype=np.float64))
    if seg.size < 8:
        return None
    seg = seg - seg.mean()
    spec = np.abs(np.fft.rfft(seg * np.hanning(seg.size)))
    spec[0] = 0.0
    if not np.any(spec > 0):
        return None
    dt = float(time_s[1] - time_s[0])
    return float(np.fft.rfftfreq(seg.size, dt)[int(np.argmax(spec))])


def _episodes(d: SignalDetection, detector: str) -> np.ndarray:
    if detector == "level":
        return d.episodes
    if detector == "spike":
        return d.spike_episodes
    both = np.concatenate([d.episodes, d.spike_episodes])
    return both[np.argsort(both[:, 0])] if both.size else both


def _spans(phase_ids: Sequence[str], bounds: np.ndarray) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for p in phase_ids:
        k = PHASES.index(p)
        a, b = float(bounds[k]), float(bounds[k + 1])
        if out and abs(out[-1][1] - a) < 1e-12:
            out[-1] = (out[-1][0], b)
        elif b > a:
            out.append((a, b))
    return out


def _clip(episodes: np.ndarray, spans: Sequence[tuple[float, float]]) -> np.ndarray:
    rows = [
        (max(a, lo), min(b, hi)) for a, b in episodes for lo, hi in spans if min(b, hi) > max(a, lo)
    ]
    return np.array(sorted(rows)) if rows else np.empty((0, 2))


def _share(episodes: np.ndarray, spans: Sequence[tuple[float, float]]) -> float:
    """Share of the episodes' time that lies inside ``spans`` (0 without episodes)."""
    total = _duration(episodes)
    return _overlap(episodes, spans) / total if total > 0 else 0.0


def _duration(episodes: np.ndarray) -> float:
    return float(np.sum(episodes[:, 1] - episodes[:, 0])) if episodes.size else 0.0


def _overlap(episodes: np.ndarray, spans: Sequence[tuple[float, float]]) -> float:
    c = _clip(episodes, spans)
    return float(np.sum(c[:, 1] - c[:, 0])) if c.size else 0.0


def _mask(t: np.ndarray, episodes: np.ndarray) -> np.ndarray:
    mask = np.zeros(t.size, dtype=bool)
    for a, b in episodes:
        mask[np.searchsorted(t, a) : np.searchsorted(t, b)] = True
    return mask


def _in_range(value: float, lo: float, hi: float) -> float:
    """1 inside [lo, hi], value/lo below, hi/value above (for a frequency: halving per octave)."""
    if value < lo:
        return value / lo if lo > 0 else 0.0
    if value > hi:
        return hi / value if value > 0 else 0.0
    return 1.0
