"""The recorded transducers' own calibration, taken out of the residual before the fit.

Every transducer that no controller reads (actuator and resonator pressures, the actuator
LVDT, the nitrogen-piston positions, the accelerometer) has a gain and a zero of its own,
set when it was last calibrated: typically within a few tenths of a percent and a
fraction of its noise. The model cannot know them, and the parameters
would bend to make up for them: on the moved plant (``benchmarks/calibrate.py``) the fit
ended with the bulk modulus 0.35 % and the resonator pre-charges 0.3 % off, outside their
own intervals, because the resonator pressure transducers read up to 0.4 % low; the
bulk modulus's error alone raised the acceleration's held-out NRMSE by 18 %.

So each (machine, channel) of :data:`CALIBRATED_CHANNELS` gets the gain g and zero o
that best fit ``recording ≈ (1 + g) · model + o`` over all the welds of that machine in
the fit at once (a linear least-squares problem solved in closed form at every residual
evaluation: variable projection), and the fit sees what is left. A machine's sensors are
the same in all its welds, so the welds together fix g and o, while the parameters keep
what only the dynamics tell (a pre-charge moves a resonator's stiffness, not just its
mean pressure). ``|g|`` is held within :data:`GAIN_LIMIT`: a larger gain is a wrong
parameter, not a transducer, and must stay in the residual.

The sensors a controller reads are not here: the position feedback's gain and zero and
the load cell's change the weld itself (the physics term ``sensor-gain``), the 4th-stage
spool LVDTs close the valves' own analog loops (and carry what tells the pilot's
parameters apart: with their gains free, the pilot's natural frequency and delay ended
14 % and 32 % off on the moved plant), and the force and servo-drive channels are made
by the controller. ``resonator_load_n`` is A1 · (P1 − P2), two calibrated pressures, so
it gets a gain and zero of its own too. Missing-physics discovery calibrates without this
(``CalibrateOptions.transducers``): its later steps read the recordings as they are.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lfwbatch.channels import UNREAD_TRANSDUCERS

#: The channels whose gain and zero are taken out: every transducer no controller reads.
CALIBRATED_CHANNELS: tuple[str, ...] = UNREAD_TRANSDUCERS
#: Largest transducer gain error [1] taken out: 1 %, twice the 0.25-0.5 % accuracy class
#: of industrial pressure transducers and LVDTs; a larger error is a fault of its own, and
#: a wider limit lets the parameters wander further along a gain-like valley.
GAIN_LIMIT = 0.01


@dataclass(frozen=True, eq=False)
class TransducerColumns:
    """What one weld's transducer calibration is fitted on: ``spans`` (signal, start,
    stop) of each calibrated channel in the weld's residual vector and, on those rows,
    ``columns`` [2 x len(residual)]: the normalised model (what a gain multiplies) and the
    normalisation factor (what a zero adds); ``machine_id`` names whose sensors they are."""

    columns: np.ndarray
    spans: tuple[tuple[str, int, int], ...]
    machine_id: str


def without_calibration(
    residuals: Sequence[np.ndarray], welds: Sequence[TransducerColumns]
) -> list[np.ndarray]:
    """Each weld's residual with every (machine, channel)'s best gain and zero removed
    (module docstring); the other channels' rows as they are."""
    out = [np.array(r, dtype=float) for r in residuals]
    groups: dict[tuple[str, str], list[tuple[int, slice]]] = {}
    for i, w in enumerate(welds):
        for signal, start, stop in w.spans:
            groups.setdefault((w.machine_id, signal), []).append((i, slice(start, stop)))
    for parts in groups.values():
        a = np.concatenate([welds[i].columns[:, sl] for i, sl in parts], axis=1).T
        r = np.concatenate([residuals[i][sl] for i, sl in parts])
        gain, zero = _gain_and_zero(a, r)
        for i, sl in parts:
            out[i][sl] -= gain * welds[i].columns[0, sl] + zero * welds[i].columns[1, sl]
    return out


def _gain_and_zero(a: np.ndarray, r: np.ndarray) -> tuple[float, float]:
    """Least-squares (g, o) of ``r ≈ a @ [g, o]`` with ``|g| <= GAIN_LIMIT``."""
    if not (np.any(a[:, 0]) and np.any(a[:, 1])):
        return 0.0, 0.0
    (gain, zero), *_ = np.linalg.lstsq(a, r, rcond=None)
    if abs(gain) > GAIN_LIMIT:
        gain = float(np.clip(gain, -GAIN_LIMIT, GAIN_LIMIT))
        rest = r - gain * a[:, 0]
        zero = float(a[:, 1] @ rest / (a[:, 1] @ a[:, 1]))
    return float(gain), float(zero)
