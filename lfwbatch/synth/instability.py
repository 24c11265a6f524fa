"""Where the wear trend's load-control hold goes unstable (the truth of the wear-trend case).

The hold is unstable when the plant's clean in-plane force keeps oscillating in the late
forging hold (rms above :data:`UNSTABLE_RMS_N`; a stable hold settles to a few newtons).
The critical wear is found by bisection on simulated welds of the trend's first weld, so
"the weld at which an instability would start" is the plant's own answer, not a guess.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from lfwbatch.machine import Machine
from lfwbatch.synth.generate import WeldSpec, observed, simulate

UNSTABLE_RMS_N = 1000.0
BISECTION_STEPS = 7


def hold_unstable(spec: WeldSpec, machine: Machine, wear: float) -> tuple[bool, float]:
    """(unstable?, late-hold force rms [N]) of ``spec`` at wear state ``wear``."""
    trial = dataclasses.replace(spec, wear=wear, effects=(), faults=())
    rms = observed(simulate(trial, machine))["hold_force_oscillation_rms_n"]
    return rms > UNSTABLE_RMS_N, rms


def critical_wear(spec: WeldSpec, machine: Machine, wear_max: float) -> float | None:
    """The smallest wear state in [0, ``wear_max``] at which the hold of ``spec`` goes
    unstable (bisection, monotonic wear assumed), or None when it stays stable."""
    if not hold_unstable(spec, machine, wear_max)[0]:
        return None
    lo, hi = 0.0, wear_max
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if hold_unstable(spec, machine, mid)[0]:
            hi = mid
        else:
            lo = mid
    return hi


def wear_trend_truth(specs: list[WeldSpec], machine: Machine) -> dict[str, Any]:
    """The case-level truth of a wear trend: the critical wear and the first weld at or
    beyond it (index and weld id), or None when the trend stays stable."""
    wears = [s.wear or 0.0 for s in specs]
    w_crit = critical_wear(specs[0], machine, max(wears)) if max(wears) > 0 else None
    first = None
    if w_crit is not None:
        first = next(i for i, w in enumerate(wears) if w >= w_crit)
    return {
        "criterion": f"late forging-hold force rms above {UNSTABLE_RMS_N:g} N (clean plant)",
        "critical_wear": w_crit,
        "instability_weld_index": first,
        "instability_weld_id": None if first is None else specs[first].weld_id,
        "wear_by_weld": wears,
    }
