"""Constant offsets of the position transducers: a zero error of each sensor.

A transducer whose zero has drifted (a loosened clamp, a re-fitted sensor, an uncalibrated
electrical zero) reads the true position plus a constant. For the nitrogen-piston
transducers (``resonator_x1_m``, ``resonator_x2_m``, Appendix 4) that is all it does: the
recorded channel is shifted, the machine moves as before. The cage position transducer is
the controller's feedback: with an offset the controller brings the *reading* to the
command, so the cage itself sits shifted by minus the offset; ``position_m`` (the reading)
still follows the command, while ``stroke_m`` (the actuator's own LVDT) shows the shift.
"""

from __future__ import annotations

import numba as nb

from lfwbatch.sim.model import O_RX1, O_RX2
from lfwbatch.sim.terms.base import Q0, Param, Term


@nb.njit(cache=True, inline="always")
def position(x, y, p):
    """The cage position transducer's reading [m]: the position plus its offset."""
    return y + p[Q0]


@nb.njit(cache=True, inline="always")
def outputs(x, u, ps, p, out):
    """The nitrogen-piston position channels with their transducers' offsets."""
    out[O_RX1] = out[O_RX1] + p[Q0 + 1]
    out[O_RX2] = out[O_RX2] + p[Q0 + 2]
    return 0.0


def _block(value) -> tuple[float, ...]:
    return tuple(value(f"terms.sensor-offset.{prm.name}") for prm in TERM.params)


TERM = Term(
    id="sensor-offset",
    description=(
        "zero offsets of the position transducers: the nitrogen-piston channels read "
        "shifted; an offset of the cage position feedback shifts the cage itself, which the "
        "actuator LVDT (stroke) shows"
    ),
    sheet_entries=(),
    params=(
        Param(
            "position_m",
            "m",
            -5e-3,
            5e-3,
            0.0,
            "offset of the cage position transducer (the controller's feedback)",
        ),
        Param(
            "resonator_x1_m",
            "m",
            -5e-3,
            5e-3,
            0.0,
            "offset of the C1 nitrogen-piston position transducer",
        ),
        Param(
            "resonator_x2_m",
            "m",
            -5e-3,
            5e-3,
            0.0,
            "offset of the C2 nitrogen-piston position transducer",
        ),
    ),
    states=(),
    outputs=(),
    n_params=3,
    block=_block,
)
