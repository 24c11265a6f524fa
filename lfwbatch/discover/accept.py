"""Whether a fitted candidate earns acceptance: held-out welds, spread, information, share.

A candidate is accepted only if all of these hold:

1. every held-out weld improves, and the mean improvement of the held-out objective per
   weld exceeds :data:`Z_HELD_OUT` standard errors of its weld-to-weld spread;
2. the held-out objective falls by at least :data:`MIN_GAIN` (a smaller gain is within what
   calibrated sheets of fault-free welds leave; measured on effect-free synthetic archives);
3. the Bayesian information criterion on the training welds falls (each fitted parameter
   costs ln(n) with n the residual samples, each independent: they are taken at about
   256 Hz, below twice their 200 Hz low-pass, :mod:`lfwbatch.calibrate.residual`);
4. the candidate removes at least :data:`MIN_EXPLAINED` of the energy of the located
   mismatch (the significant cells of :mod:`lfwbatch.discover.locate`) on the held-out
   welds: physics that shaves a little off everywhere but leaves the mismatch where it was
   is the wrong physics, and naming it is worse than saying "unexplained";
5. no signal contradicts it: no signal's held-out residual energy (its (RMS error / std)²,
   all phases and kinds) grows in every held-out weld by more, on average, than the energy
   of the smallest mismatch that locating calls one (:data:`MIN_CELL_NRMSE` squared).
   Physics that removes a mismatch from some signals by putting one into another is
   contradicted there (measured: with the seal-friction term withheld from the library,
   the resonator-piston friction took 69 % off the acceleration's mismatch of a plant with
   actuator seal friction and raised the load cell's from 5 to 15 % of its std: the seal
   acts inside the load cell, the resonator pistons outside it);
6. its magnitude is a constant of the machine: each phase that carries at least
   :data:`MIN_PHASE_SHARE` of the fit's information on it, alone, puts it within
   :data:`PHASE_TOLERANCE` of the fitted value, or within :data:`Z_PHASE` standard errors
   of its weld-to-weld spread (:func:`lfwbatch.discover.explain.by_phase`). A physical
   parameter does not depend on the operating point; a term that stands in for other
   physics fits each regime (amplitude, pressure, velocity) with a different value.
   Measured (synthetic plant, 10 blisk-a welds per archive at magnitude 4, 2026-12-24):
   on the ten archives whose effect the library names, the right term's phases agreed
   within 0.2-6.3 % (the 6.3 % a forging estimate within 1.3 standard errors); with the
   spool-lap term withheld, cross-port leakage standing in for a spool overlap was put
   at 1.16 x its fit by ramp up and 0.87 x by ramp down (each beyond 3 standard errors),
   and had been named. The tolerance lies between the two; it is read off those archives,
   as rule 2's gain is.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lfwbatch.discover.explain import Fit
from lfwbatch.discover.locate import MIN_CELL_NRMSE

Z_HELD_OUT = 2.0
MIN_GAIN = 0.10
MIN_EXPLAINED = 0.5
MIN_PHASE_SHARE = 0.10
PHASE_TOLERANCE = 0.10
Z_PHASE = 2.0


@dataclass(frozen=True)
class Verdict:
    """The acceptance tests of one fitted candidate (see module docstring)."""

    accepted: bool
    gain: float
    z: float
    delta_bic: float
    explained: float
    reason: str


def verdict(
    f: Fit,
    held_before: np.ndarray,
    held_after: np.ndarray,
    explained: float,
    worse: Sequence[tuple[str, float, float]] = (),
) -> Verdict:
    """Judge ``f`` from the held-out per-weld objectives before/after, the share of the
    located mismatch energy it removes there and the signals it makes worse
    (:func:`contradicting`)."""
    d = np.asarray(held_before) - np.asarray(held_after)
    n = len(d)
    gain = 1.0 - float(np.sum(held_after)) / max(float(np.sum(held_before)), 1e-300)
    sd = float(np.std(d, ddof=1)) if n > 1 else 0.0
    z = float(np.mean(d)) / (sd / np.sqrt(n)) if sd > 0 else (np.inf if np.all(d > 0) else 0.0)
    n_eff = f.n_independent
    k = len(f.x)
    delta_bic = n_eff * float(
        np.log(max(f.sse_after, 1e-300) / max(f.sse_before, 1e-300))
    ) + k * float(np.log(n_eff))
    problems = []
    if not np.all(d > 0):
        problems.append(f"{int(np.sum(d <= 0))} of {n} held-out welds do not improve")
    elif z < Z_HELD_OUT:
        problems.append(f"held-out improvement within weld-to-weld spread (z = {z:.1f})")
    if gain < MIN_GAIN:
        problems.append(f"held-out objective falls by {100 * gain:.1f} % only")
    if delta_bic >= 0:
        problems.append(f"information criterion does not fall (dBIC = {delta_bic:.3g})")
    if explained < MIN_EXPLAINED:
        problems.append(f"explains {100 * explained:.0f} % of the located mismatch only")
    for signal, rms_before, rms_after in worse:
        problems.append(
            f"contradicted by {signal}: every held-out weld fits it worse ({100 * rms_before:.1f} "
            f"-> {100 * rms_after:.1f} % of its std)"
        )
    apart = inconstant_phases(f)
    if apart:
        said = ", ".join(f"{phase} alone {ratio:.2f}" for phase, ratio in apart)
        problems.append(
            f"not a constant of the machine: {f.candidate.params[0].name} differs by phase "
            f"({said} x the fit)"
        )
    return Verdict(not problems, gain, z, delta_bic, explained, "; ".join(problems) or "accepted")


def inconstant_phases(f: Fit) -> list[tuple[str, float]]:
    """(phase, ratio to the fit) of each informative phase that puts the fitted magnitude
    elsewhere (rule 6)."""
    return [
        (phase, e.ratio)
        for phase, e in f.phases.items()
        if e.share >= MIN_PHASE_SHARE and abs(e.ratio - 1.0) > max(PHASE_TOLERANCE, Z_PHASE * e.se)
    ]


def explained_share(before: Sequence[dict], after: Sequence[dict], keys: Sequence[tuple]) -> float:
    """Share of the energy in cells ``keys`` that ``after`` removes from ``before`` (per-weld
    cell energies, summed over welds)."""
    b = sum(w.get(k, 0.0) for w in before for k in keys)
    a = sum(w.get(k, 0.0) for w in after for k in keys)
    return 1.0 - a / b if b > 0 else 0.0


def contradicting(before: Sequence[dict], after: Sequence[dict]) -> list[tuple[str, float, float]]:
    """Signals that ``after`` fits worse than ``before`` (per-weld cell energies keyed by
    (signal, phase, kind)) in every weld, by more than ``MIN_CELL_NRMSE**2`` of energy on
    average (rule 5): (signal, RMS error before, after) [share of its std], pooled over the
    welds."""
    out = []
    for signal in sorted({k[0] for w in before for k in w}):
        b = np.array([sum(v for k, v in w.items() if k[0] == signal) for w in before])
        a = np.array([sum(v for k, v in w.items() if k[0] == signal) for w in after])
        if np.all(a > b) and float(np.mean(a - b)) > MIN_CELL_NRMSE**2:
            out.append((signal, float(np.sqrt(np.mean(b))), float(np.sqrt(np.mean(a)))))
    return out
