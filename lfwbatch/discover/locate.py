"""Locate the mismatch: each signal's residual split by phase and kind, as energy shares.

For one weld, the residual r = recording − model of every compared signal is divided by
the recording's standard deviation over the weld. In each phase it is fitted by least
squares with a constant (``offset``), a linear trend (``drift``), the weld frequency
f0 (``fundamental-amplitude``: the part in phase with the model's own fundamental, an
amplitude error; ``fundamental-phase``: the part in quadrature, a phase error) and its
harmonics 2..:data:`N_HARMONICS` f0 (``harmonics``; contact and forging, which do not
oscillate, have no fundamental or harmonics). What is left is split by frequency at
:data:`HIGH_BAND_HZ`: ``broadband`` below, ``high-band`` above; in contact and forging,
where nothing is commanded to oscillate, that rest is compared by the magnitude of its
spectrum, not sample by sample (:mod:`lfwbatch.discover.phase_free`). A cell's energy is its
mean square times the phase's share of the weld, so all cells of a signal add up to its
NRMSE/std squared (at most that where contact and forging are compared by spectrum).

Where in the stroke (oscillating phases): the residual energy density where the model's
stroke is near its ends (``end-of-stroke``: beyond :data:`STROKE_QUANTILE` of |x|, which is
also where the motion reverses), at high velocity and at high pressure difference across
the actuator, each relative to the density over the phase (1: nowhere in particular).

Against what explains a mismatch without missing physics, both measured on the welds:
sensor noise and quantisation (each weld's own, :func:`lfwbatch.dsp.noise.white_noise_rms`
of the recording where the machine is still, in contact and forging, in the cell's share of
the band; the sheet's noise, :func:`lfwbatch.calibrate.residual.sensor_noise`, only for a
weld too short in those phases to measure it) and weld-to-weld spread (the standard
deviation of the cell's energy over the welds).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from lfwbatch.calibrate.residual import sensor_noise
from lfwbatch.channels import MODEL_OUTPUTS, OSCILLATION_PHASES, PHASES
from lfwbatch.discover.phase_free import magnitude_difference
from lfwbatch.dsp.noise import white_noise_rms
from lfwbatch.io.phases import WeldPhases
from lfwbatch.io.weld import Weld
from lfwbatch.machine import Machine

KINDS: tuple[str, ...] = (
    "offset", "drift", "fundamental-amplitude", "fundamental-phase", "harmonics",
    "broadband", "high-band",
)  # fmt: skip
WHERE: tuple[str, ...] = ("end-of-stroke", "high-velocity", "high-pressure-difference")
N_HARMONICS = 8
HIGH_BAND_HZ = 450.0
STROKE_QUANTILE = 0.8
#: Fewest samples a phase needs to be decomposed.
MIN_SAMPLES = 64
#: A cell is a mismatch when its mean energy exceeds noise by this many standard errors of
#: the weld-to-weld spread ...
Z_SPREAD = 3.0
#: ... and its RMS is at least this share of the signal's standard deviation (below it a
#: mismatch is too small to name: the thesis's Table 6 errors are tens of percent).
MIN_CELL_NRMSE = 0.05


@dataclass(frozen=True)
class WeldCells:
    """One weld's residual energies ``{(signal, phase, kind): energy}`` [fraction of the
    signal's variance], the noise's share of each, and where in the stroke each signal's
    oscillating-phase residual sits ``{signal: {where: density ratio}}``."""

    weld_id: str
    energy: Mapping[tuple[str, str, str], float]
    noise: Mapping[tuple[str, str, str], float]
    where: Mapping[str, Mapping[str, float]]


def _design(t: np.ndarray, f0: float, oscillating: bool) -> tuple[np.ndarray, list[str]]:
    """Columns of the least-squares fit and the kind of each."""
    tc = (t - t.mean()) / max(float(np.ptp(t)), 1e-9)
    cols, kinds = [np.ones_like(t), tc], ["offset", "drift"]
    if oscillating and f0 > 0:
        for k in range(1, N_HARMONICS + 1):
            w = 2 * np.pi * k * f0 * t
            cols += [np.cos(w), np.sin(w)]
            kinds += ["fundamental"] * 2 if k == 1 else ["harmonics"] * 2
    return np.column_stack(cols), kinds


@dataclass(frozen=True, eq=False)
class _Fit:
    """The least-squares design of one phase and its pseudo-inverse (shared by signals)."""

    a: np.ndarray
    pinv: np.ndarray
    kinds: np.ndarray
    #: Whether the phase is driven (compared sample by sample) or held (by spectrum).
    oscillating: bool

    @classmethod
    def of(cls, t: np.ndarray, f0: float, oscillating: bool) -> _Fit:
        a, kinds = _design(t, f0, oscillating)
        return cls(a, np.linalg.pinv(a), np.array(kinds), oscillating)


def _segment(fit: _Fit, r: np.ndarray, m: np.ndarray, fs: float) -> dict[str, float]:
    """Mean-square energy per kind of residual ``r`` (model ``m``) on one phase."""
    a, kinds_arr = fit.a, fit.kinds
    coef = fit.pinv @ r
    out = dict.fromkeys(KINDS, 0.0)
    n = len(r)
    kinds = list(kinds_arr)
    for kind in ("offset", "drift", "harmonics"):
        part = a[:, kinds_arr == kind] @ coef[kinds_arr == kind]
        out[kind] = float(np.mean(part * part)) if part.size else 0.0
    if "fundamental" in kinds:
        sel = kinds_arr == "fundamental"
        rc = complex(coef[sel][0], -coef[sel][1])  # r ~ Re(rc e^{iwt})
        mc_coef = fit.pinv[sel] @ m
        mc = complex(mc_coef[0], -mc_coef[1])
        u = mc / abs(mc) if abs(mc) > 0 else 1.0
        along = (rc * np.conj(u)).real
        across = (rc * np.conj(u)).imag
        out["fundamental-amplitude"] = along * along / 2
        out["fundamental-phase"] = across * across / 2
    if fit.oscillating:
        rest = r - a @ coef
    else:  # a held phase: the rest compared by spectrum (lfwbatch.discover.phase_free)
        rec = r + m
        rest = magnitude_difference(rec - a @ (fit.pinv @ rec), m - a @ (fit.pinv @ m), fs)
    spec = np.fft.rfft(rest)
    freqs = np.fft.rfftfreq(n, 1.0 / fs)
    high = spec.copy()
    high[freqs < HIGH_BAND_HZ] = 0
    hb = np.fft.irfft(high, n)
    out["high-band"] = float(np.mean(hb * hb))
    out["broadband"] = max(float(np.mean(rest * rest)) - out["high-band"], 0.0)
    return out


def _band_share(kind: str, fs: float, n: int) -> float:
    """Share of white noise's power that lands in ``kind`` on ``n`` samples."""
    nyq = fs / 2
    if kind == "high-band":
        return max(1.0 - HIGH_BAND_HZ / nyq, 0.0)
    if kind == "broadband":
        return min(HIGH_BAND_HZ / nyq, 1.0)
    per = {"offset": 1, "drift": 1, "harmonics": 2 * (N_HARMONICS - 1)}.get(kind, 1)
    return per / max(n, 1)


def weld_cells(
    weld: Weld, phases: WeldPhases, model: Mapping[str, np.ndarray], machine: Machine
) -> WeldCells:
    """The residual energies of one weld against one model run (see module docstring)."""
    t = weld.time_s
    fs = weld.sample_rate_hz
    f0 = phases.frequency_hz
    idx = phases.phase_index(t)
    energy: dict[tuple[str, str, str], float] = {}
    noise: dict[tuple[str, str, str], float] = {}
    where: dict[str, dict[str, float]] = {}
    osc = np.isin(idx, [PHASES.index(p) for p in OSCILLATION_PHASES])
    masks = _stroke_masks(model, osc)
    fits = {
        ph: _Fit.of(t[idx == i], f0, ph in OSCILLATION_PHASES)
        for i, ph in enumerate(PHASES)
        if np.sum(idx == i) >= MIN_SAMPLES
    }
    for s in MODEL_OUTPUTS:
        if not weld.has(s) or s not in model:
            continue
        a = np.asarray(weld[s], dtype=float)
        ok = np.isfinite(a)
        scale = float(np.std(a[ok])) if ok.any() else 0.0
        if not scale > 0:
            continue
        mod = np.asarray(model[s], dtype=float)
        r = np.where(ok, a - mod, 0.0) / scale
        measured = white_noise_rms(a, ~osc)
        sn = ((sensor_noise(machine, s) if measured is None else measured) / scale) ** 2
        for i, ph in enumerate(PHASES):
            if ph not in fits:
                continue
            sel = idx == i
            n = int(sel.sum())
            frac = n / len(t)
            parts = _segment(fits[ph], r[sel], mod[sel] / scale, fs)
            for kind, e in parts.items():
                energy[(s, ph, kind)] = e * frac
                noise[(s, ph, kind)] = sn * _band_share(kind, fs, n) * frac
        dens = float(np.mean(r[osc] ** 2)) if osc.any() else 0.0
        where[s] = {
            k: (float(np.mean(r[m] ** 2)) / dens if dens > 0 and m.any() else 1.0)
            for k, m in masks.items()
        }
    return WeldCells(weld.weld_id, energy, noise, where)


def _stroke_masks(model: Mapping[str, np.ndarray], osc: np.ndarray) -> dict[str, np.ndarray]:
    """Samples of the oscillating phases near the stroke's ends, at high velocity and at
    high actuator pressure difference (beyond :data:`STROKE_QUANTILE` of each)."""
    x = np.asarray(model["position_m"], dtype=float)
    v = np.abs(np.gradient(x))
    dp = np.abs(np.asarray(model["actuator_p1_pa"]) - np.asarray(model["actuator_p2_pa"]))
    out = {}
    for name, q in (("end-of-stroke", np.abs(x)), ("high-velocity", v),
                    ("high-pressure-difference", dp)):  # fmt: skip
        if not osc.any():
            out[name] = np.zeros_like(osc)
            continue
        thr = np.quantile(q[osc], STROKE_QUANTILE)
        out[name] = osc & (q >= thr)
    return out


@dataclass(frozen=True)
class Cell:
    """One located mismatch over the welds: mean energy [fraction of the signal's
    variance], its share of all residual energy, weld-to-weld spread, noise floor."""

    signal: str
    phase: str
    kind: str
    energy: float
    share: float
    spread: float
    noise: float
    significant: bool

    @property
    def nrmse(self) -> float:
        """The cell's RMS as a share of the signal's standard deviation."""
        return float(np.sqrt(self.energy))

    def to_json(self) -> dict:
        return {
            "signal": self.signal, "phase": self.phase, "kind": self.kind,
            "share": self.share, "nrmse": self.nrmse, "significant": self.significant,
        }  # fmt: skip


def located(welds: Sequence[WeldCells]) -> list[Cell]:
    """The cells over ``welds``, largest energy first (see module docstring)."""
    keys = sorted({k for w in welds for k in w.energy})
    n = len(welds)
    e = np.array([[w.energy.get(k, 0.0) for k in keys] for w in welds])
    z = np.array([[w.noise.get(k, 0.0) for k in keys] for w in welds])
    mean, noise = e.mean(axis=0), z.mean(axis=0)
    spread = e.std(axis=0, ddof=1) if n > 1 else np.zeros_like(mean)
    total = float(mean.sum()) or 1.0
    cells = []
    for j, (s, ph, kind) in enumerate(keys):
        sig = bool(
            mean[j] > noise[j] + Z_SPREAD * spread[j] / np.sqrt(max(n, 1))
            and mean[j] >= MIN_CELL_NRMSE**2
        )
        cells.append(Cell(s, ph, kind, float(mean[j]), float(mean[j] / total),
                          float(spread[j]), float(noise[j]), sig))  # fmt: skip
    cells.sort(key=lambda c: -c.energy)
    return cells


def pooled_nrmse(welds: Sequence[Weld], cells: Sequence[WeldCells]) -> dict[str, float]:
    """Pooled NRMSE (a fraction; thesis eq 1 but as located) per signal over ``welds``:
    the sum of each weld's ``cells`` of the signal, so the driven phases sample by sample
    and contact and forging by spectrum; phases shorter than :data:`MIN_SAMPLES` are left
    out. A hunting that the model has but not in step with the recording counts as matched
    here, and as twice its error sample by sample."""
    err2: dict[str, float] = {}
    act2: dict[str, float] = {}
    for weld, wc in zip(welds, cells, strict=True):
        for s in dict.fromkeys(k[0] for k in wc.energy):
            a = np.asarray(weld[s], dtype=float)
            ok = np.isfinite(a)
            energy = sum(v for k, v in wc.energy.items() if k[0] == s)  # of the variance
            err2[s] = err2.get(s, 0.0) + energy * float(np.var(a[ok])) * len(a)
            act2[s] = act2.get(s, 0.0) + float(np.sum(a[ok] ** 2))
    return {s: float(np.sqrt(err2[s] / act2[s])) for s in err2 if act2[s] > 0}


def stroke_location(welds: Sequence[WeldCells], signal: str) -> str:
    """Where in the stroke ``signal``'s residual concentrates over ``welds`` (a
    :data:`WHERE` name whose density ratio exceeds 1.5, else ``throughout``)."""
    ratios = {
        k: float(np.mean([w.where.get(signal, {}).get(k, 1.0) for w in welds])) for k in WHERE
    }
    best = max(ratios, key=ratios.__getitem__)
    return best if ratios[best] > 1.5 else "throughout"
