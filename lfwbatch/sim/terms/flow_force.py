"""Steady axial flow forces on the 4th-stage spools, per valve and land.

Table 4 gives the 4th stage's flow force per land and bar of land pressure drop (0: not
modelled by the thesis). The jet through an open metering land pushes the spool towards
closing: F = -(k_in * dp_in + k_out * dp_out) * opening, with ``opening`` the normalised
spool position, dp_in the drop across the metering-in land (supply to the actuator port)
and dp_out across the metering-out land (the other port to return). The sheet's
``fourth_stage.flow_force_per_land_1`` is k_in and ``..._2`` k_out (Table 4 prints two rows
without saying which land is which; this reading is the engineering choice), in N/Pa
(``value_si``; 1 kN per bar = 0.01 N/Pa), per valve through ``fourth_stage.valve_b.*``.
The synthetic plant's ``flow-force`` effect uses :func:`spool_flow_force` with k_in = k_out.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.hydraulics import clip
from lfwbatch.sim.terms.base import Q0, Param, Term
from lfwbatch.sim.valve import V4, X4


@nb.njit(cache=True, inline="always")
def spool_flow_force(
    x4: float, p1: float, p2: float, ps: float, k_in: float, k_out: float, p: np.ndarray, q: int
) -> float:
    """Flow force [N] on a 4th-stage spool at position ``x4`` [m] (valve parameters at
    ``q``), positive along +x4; it closes the spool (opposes the opening)."""
    opening = clip(x4 / p[q + P.S4_M], 1.0)
    pr = p[P.RETURN_PA]
    if opening >= 0.0:
        d_in, d_out = abs(ps - p1), abs(p2 - pr)
    else:
        d_in, d_out = abs(ps - p2), abs(p1 - pr)
    return (k_in * d_in + k_out * d_out) * opening


@nb.njit(cache=True, inline="always")
def spool(x, o, q, v, p1, p2, ps, p, dx):
    """Valve ``v``'s flow force on its 4th-stage spool, added to the spool's acceleration."""
    k_in, k_out = p[Q0 + 2 * v], p[Q0 + 2 * v + 1]
    if k_in != 0.0 or k_out != 0.0:
        force = spool_flow_force(x[o + X4], p1, p2, ps, k_in, k_out, p, q)
        dx[o + V4] -= force / p[q + P.M4_KG]
    return 0.0


def _block(value) -> tuple[float, ...]:
    out: list[float] = []
    for v in P.VALVES:
        out += [
            value(f"fourth_stage.{v}.flow_force_per_land_1"),
            value(f"fourth_stage.{v}.flow_force_per_land_2"),
        ]
    return tuple(out)


TERM = Term(
    id="flow-force",
    description=(
        "steady axial flow forces on the 4th-stage spools: each open land's jet pushes the "
        "spool towards closing, in proportion to its pressure drop"
    ),
    sheet_entries=("fourth_stage.flow_force_per_land_1", "fourth_stage.flow_force_per_land_2"),
    params=(),
    states=(),
    outputs=(),
    n_params=4,
    block=_block,
    entries=(
        Param(
            "fourth_stage.flow_force_per_land_1",
            "N/Pa",
            0.0,
            5e-3,
            0.0,
            "flow force of the metering-in land per Pa of its drop, at full opening",
        ),
        Param(
            "fourth_stage.flow_force_per_land_2",
            "N/Pa",
            0.0,
            5e-3,
            0.0,
            "flow force of the metering-out land per Pa of its drop, at full opening",
        ),
    ),
)
