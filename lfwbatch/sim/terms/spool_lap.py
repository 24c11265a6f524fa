"""4th-stage spool lap per valve: a dead band (overlap) or a leak-through (underlap) at null.

The thesis's metering (eqs 28-31) is critically centred. With a lap, each land opens only by
``opening - lap``: an overlap (lap > 0) is a dead band in which no flow reaches the actuator,
an underlap (lap < 0) lets both lands of a port pass flow near null. The sheet's
``fourth_stage.overlap`` [% of the half stroke, + overlap, - underlap] sets it, per valve
through ``fourth_stage.valve_a.overlap`` / ``valve_b.overlap``. The synthetic plant's
``spool-lap`` effect uses :func:`lapped_flows` too.
"""

from __future__ import annotations

import numba as nb

from lfwbatch.sim import params as P
from lfwbatch.sim.hydraulics import clip, signed_sqrt
from lfwbatch.sim.terms.base import Q0, Param, Term
from lfwbatch.sim.valve import X4


@nb.njit(cache=True, inline="always")
def lapped_flows(
    kv: float, opening: float, lap: float, p1: float, p2: float, ps: float, pr: float, reg: float
) -> tuple[float, float, float]:
    """4-way metering with lap (eqs 28-31 per land): (q1 into C1, q2 out of C2, supply flow).

    Each land opens by ``opening - lap`` (normalised), so ``lap`` > 0 is an overlap (dead
    band) and ``lap`` < 0 an underlap, where near null both lands of a port pass flow.
    ``lap`` = 0 is :func:`lfwbatch.sim.hydraulics.four_way_flows`.
    """
    a_p1 = max(opening - lap, 0.0)  # supply -> C1
    a_2t = a_p1  # C2 -> return
    a_1t = max(-opening - lap, 0.0)  # C1 -> return
    a_p2 = a_1t  # supply -> C2
    qp1 = kv * a_p1 * signed_sqrt(ps - p1, reg)
    qp2 = kv * a_p2 * signed_sqrt(ps - p2, reg)
    q1 = qp1 - kv * a_1t * signed_sqrt(p1 - pr, reg)
    q2 = kv * a_2t * signed_sqrt(p2 - pr, reg) - qp2
    return q1, q2, qp1 + qp2


@nb.njit(cache=True, inline="always")
def flows(x, o, q, v, q1, q2, p1, p2, ps, p):
    """Valve ``v``'s 4th-stage flows with its lap (unchanged where the lap is 0)."""
    lap = p[Q0 + v]
    if lap != 0.0:
        opening = clip(x[o + X4] / p[q + P.S4_M], 1.0)
        pr, reg = p[P.RETURN_PA], p[P.DP_REG_PA]
        q1, q2, _ = lapped_flows(p[q + P.KV4], opening, lap, p1, p2, ps, pr, reg)
    return q1, q2


def _block(value) -> tuple[float, ...]:
    return tuple(value(f"fourth_stage.{v}.overlap") / 100.0 for v in P.VALVES)


TERM = Term(
    id="spool-lap",
    description=(
        "4th-stage spool lap per valve: each metering land opens only beyond the lap "
        "(overlap: a dead band at null; underlap: flow through both lands near null)"
    ),
    sheet_entries=("fourth_stage.overlap",),
    params=(),
    states=(),
    outputs=(),
    n_params=2,
    block=_block,
    entries=(
        Param(
            "fourth_stage.overlap",
            "%",
            -5.0,
            5.0,
            0.0,
            "lap of the 4th-stage lands, % of the half stroke (+ overlap, - underlap)",
        ),
    ),
)
