"""Metadata set points checked against the signal they describe.

The model takes the weld's oscillation frequency and amplitude set points from the metadata
(``frequency_hz``, ``amplitude_m``: the APC's set points, thesis 4.2.1), so a wrong value
in an export makes a healthy weld look faulty. Both are measured from the recording:

- *frequency*: from the zero crossings of ``command_position_m`` over the oscillation
  (interpolated between samples, so a few hundred periods give it to better than 0.1 %),
  with ``position_m`` as a second witness named in the message;
- *amplitude*: the command's amplitude over the full-amplitude hold, as found by the phase
  detection (:func:`lfwbatch.io.phases.detect_phases`).

A set point that differs from its measurement by more than :data:`FREQUENCY_TOLERANCE`
(2 %) or :data:`AMPLITUDE_TOLERANCE` (10 %) is a **warning** (kind ``metadata_mismatch``):
the measured value replaces it for processing and the weld's ``processing`` says so. The
weld stays usable because the recording itself is sound; only a label is wrong. The
tolerances lie well above the measurement's own error (0.1 % and the APC's few-percent
correction of the command) and well below the errors that matter (60 for 50 Hz, x10).

The sample rate is checked elsewhere (:func:`lfwbatch.io.validate.check_rate_metadata`)
and a disagreement with ``time_s`` beyond 1 % stays an **error**: the time column is the
truth, but a rate that disagrees with it usually means a wrong time unit, which no
measured value can repair.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lfwbatch.io.phases import WeldPhases
from lfwbatch.io.problems import Problems
from lfwbatch.io.weld import Weld

#: Allowed relative difference of metadata frequency_hz from the measured one [1].
FREQUENCY_TOLERANCE = 0.02
#: Allowed relative difference of metadata amplitude_m from the measured one [1].
AMPLITUDE_TOLERANCE = 0.10


def oscillation_frequency(
    x: np.ndarray, time_s: np.ndarray, span: tuple[float, float]
) -> float | None:
    """Frequency [Hz] of ``x`` within ``span`` [s] from its interpolated zero crossings
    (about its median there), or None when it crosses fewer than 3 times."""
    inside = (time_s >= span[0]) & (time_s < span[1]) & np.isfinite(x)
    t, v = time_s[inside], x[inside]
    if v.size < 4:
        return None
    v = v - np.median(v)
    i = np.flatnonzero(np.signbit(v[1:]) != np.signbit(v[:-1]))
    if i.size < 3:
        return None
    frac = v[i] / (v[i] - v[i + 1])
    crossings = t[i] + frac * (t[i + 1] - t[i])
    return float((i.size - 1) / (2.0 * (crossings[-1] - crossings[0])))


def cross_check(weld: Weld, phases: WeldPhases, problems: Problems) -> Weld:
    """Check ``frequency_hz`` and ``amplitude_m`` against the recording; returns the weld
    with measured values in place of mismatching ones (warnings added to ``problems``)."""
    hold = (phases.span("conditioning")[0], phases.span("ramp_down")[0])
    f_cmd = oscillation_frequency(weld["command_position_m"], weld.time_s, hold)
    f_pos = (
        oscillation_frequency(weld["position_m"], weld.time_s, hold)
        if weld.has("position_m")
        else None
    )
    changes: dict[str, float] = {}
    notes = []
    meta = weld.metadata
    given = meta.get("frequency_hz")
    if f_cmd is not None and _number(given) and abs(given - f_cmd) > FREQUENCY_TOLERANCE * f_cmd:
        witness = f", {f_pos:.5g} Hz from position_m" if f_pos is not None else ""
        problems.warn(
            "metadata_mismatch",
            f"frequency_hz {given:g} Hz disagrees with the oscillation recorded "
            f"({f_cmd:.5g} Hz from command_position_m{witness}) by "
            f"{abs(given / f_cmd - 1):.1%}, more than {FREQUENCY_TOLERANCE:.0%}; the measured "
            f"{f_cmd:.5g} Hz is used",
            "correct frequency_hz in the export (the welder's frequency set point)",
            where="metadata frequency_hz",
        )
        changes["frequency_hz"] = f_cmd
    a_cmd = phases.amplitude_m
    given = meta.get("amplitude_m")
    if a_cmd > 0 and _number(given) and abs(given - a_cmd) > AMPLITUDE_TOLERANCE * a_cmd:
        problems.warn(
            "metadata_mismatch",
            f"amplitude_m {given:g} m disagrees with the amplitude of command_position_m "
            f"({a_cmd:.5g} m) by {abs(given / a_cmd - 1):.1%}, more than "
            f"{AMPLITUDE_TOLERANCE:.0%}; the measured {a_cmd:.5g} m is used",
            "correct amplitude_m in the export (m, not mm)",
            where="metadata amplitude_m",
        )
        changes["amplitude_m"] = a_cmd
    if not changes:
        return weld
    for key, value in changes.items():
        notes.append(f"metadata:{key}={value:.9g}:measured")
    return dataclasses.replace(
        weld, metadata={**meta, **changes}, processing=weld.processing + tuple(notes)
    )


def _number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and value > 0
