"""Servo-valve hysteresis per valve: the valve's input follows the servo drive through a play.

Table 4 gives the three-stage valve's hysteresis (0 %). A valve with hysteresis h [% of its
rated input] answers a reversal of its drive only after the drive has moved by h % of the
full scale, so its input follows the drive through a play (backlash) of half width
h/200 of the normalised drive (the loop's full width is h %). The play's output is a state
per valve that follows its input with :data:`PLAY_TAU_S` outside the band. The sheet's
``third_stage.hysteresis`` (the 3-stage valve's figure; per valve through
``third_stage.valve_b.hysteresis``) sets it; the synthetic plant's ``valve-hysteresis``
effect uses :func:`play_rate` too.
"""

from __future__ import annotations

import numba as nb

from lfwbatch.sim import params as P
from lfwbatch.sim.terms.base import Q0, S0, Param, Term

#: Time constant with which the play follows its input outside the band [s].
PLAY_TAU_S = 1e-4


@nb.njit(cache=True, inline="always")
def play_rate(u: float, z: float, half_width: float) -> float:
    """dz/dt of a play (backlash) of half width ``half_width`` followed with PLAY_TAU_S."""
    e = u - z
    if e > half_width:
        return (e - half_width) / PLAY_TAU_S
    if e < -half_width:
        return (e + half_width) / PLAY_TAU_S
    return 0.0


@nb.njit(cache=True, inline="always")
def drive(x, v, u, p, dx):
    """Valve ``v``'s input: the play's output where its half width is non-zero, else ``u``."""
    width = p[Q0 + v]
    if width > 0.0:
        dx[S0 + v] = play_rate(u, x[S0 + v], width)
        return x[S0 + v]
    dx[S0 + v] = 0.0
    return u


def _block(value) -> tuple[float, ...]:
    return tuple(value(f"third_stage.{v}.hysteresis") / 200.0 for v in P.VALVES)


TERM = Term(
    id="valve-hysteresis",
    description=(
        "servo-valve hysteresis per valve: the valve input follows the servo drive through "
        "a play whose full width is the sheet's hysteresis [% of the rated input]"
    ),
    sheet_entries=("third_stage.hysteresis",),
    params=(),
    states=("valve_a_input", "valve_b_input"),
    outputs=(),
    n_params=2,
    block=_block,
    entries=(
        Param(
            "third_stage.hysteresis",
            "%",
            0.0,
            5.0,
            0.0,
            "full width of the valve's hysteresis loop, % of its rated input",
        ),
    ),
)
