"""Gain error of the cage position transducer: the feedback reads the position scaled.

A transducer calibrated a little off reads ``y_read = y · (1 + g)`` (``g`` dimensionless,
a relative gain error; a real LVDT's calibration leaves a few tenths of a percent). The
cage position transducer is the controller's feedback: the controller brings the
*reading* to the command, so in steady oscillation the cage itself moves the command's
amplitude divided by ``(1 + g)``; ``position_m`` (the reading) still follows the command,
while ``stroke_m`` (the actuator's own LVDT) and everything the cage drives (acceleration,
weld force, resonator) show the changed amplitude. The model without this term reads the
cage exactly, so a fit would make up for a gain error with whatever else changes the
motion (the oil's stiffness: docs/calibrate.md). Registered before ``sensor-offset``, so a
model with both reads ``y · (1 + g) + offset``, as the synthetic plant's feedback does.
"""

from __future__ import annotations

import numba as nb

from lfwbatch.sim.terms.base import Q0, Param, Term


@nb.njit(cache=True, inline="always")
def position(x, y, p):
    """The cage position transducer's reading [m]: the position times (1 + its gain error)."""
    return y * (1.0 + p[Q0])


def _block(value) -> tuple[float, ...]:
    return tuple(value(f"terms.sensor-gain.{prm.name}") for prm in TERM.params)


TERM = Term(
    id="sensor-gain",
    description=(
        "gain error of the cage position transducer (the controller's feedback): the cage "
        "moves the command divided by (1 + gain), which the actuator LVDT (stroke), the "
        "acceleration and the weld force show"
    ),
    sheet_entries=(),
    params=(
        Param(
            "position_gain",
            "1",
            -0.02,
            0.02,
            0.0,
            "relative gain error of the cage position transducer (reads y·(1 + gain))",
        ),
    ),
    states=(),
    outputs=(),
    n_params=1,
    block=_block,
)
