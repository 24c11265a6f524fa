"""Null leakage of the 4th-stage spools: clearance flow across the closed metering lands.

The thesis's metering (eqs 28-31) passes no flow through a closed land. A real spool leaks
through the radial clearance of each land: supply to each port and each port to return,
most visibly at null, where no land is open. Each land here passes c * sqrt(dp) (an
orifice-law clearance flow, independent of the spool position over the small strokes of a
weld) besides its metering flow. The parameter is the datasheet's figure: the internal
leakage of one valve at null with its ports blocked, supply to return, at the sheet's supply
and return pressures (both ports then sit at (Ps + Pr)/2, so c = Q / (2 sqrt((Ps - Pr)/2))).
It pulls both actuator chambers towards (Ps + Pr)/2 while the spool sits near null, softens
the valves' pressure gain there (P1 - P2 changes less for a small spool move) and adds a
flow that no spool motion commands.
"""

from __future__ import annotations

import math

import numba as nb

from lfwbatch.sim import params as P
from lfwbatch.sim.hydraulics import signed_sqrt
from lfwbatch.sim.terms.base import Q0, Param, Term


@nb.njit(cache=True, inline="always")
def flows(x, o, q, v, q1, q2, p1, p2, ps, p):
    """Valve ``v``'s flows with its lands' clearance leakage added."""
    c = p[Q0]
    if c != 0.0:
        pr, reg = p[P.RETURN_PA], p[P.DP_REG_PA]
        q1 += c * (signed_sqrt(ps - p1, reg) - signed_sqrt(p1 - pr, reg))
        q2 += c * (signed_sqrt(p2 - pr, reg) - signed_sqrt(ps - p2, reg))
    return q1, q2


def _block(value) -> tuple[float, ...]:
    drop = (value("supply.supply_pressure") - value("supply.return_pressure")) / 2.0
    return (value("terms.valve-leakage.null_leakage_m3_s") / (2.0 * math.sqrt(drop)),)


TERM = Term(
    id="valve-leakage",
    description=(
        "null leakage of the 4th-stage spools: oil passes the closed metering lands "
        "through their clearance, so near null the valves leak supply to both ports and "
        "ports to return"
    ),
    sheet_entries=(),
    params=(
        Param(
            "null_leakage_m3_s",
            "m^3/s",
            0.0,
            1e-3,
            0.0,
            "internal leakage of each valve at null, ports blocked (1.7e-4: 10 l/min)",
        ),
    ),
    states=(),
    outputs=(),
    n_params=1,
    block=_block,
)
