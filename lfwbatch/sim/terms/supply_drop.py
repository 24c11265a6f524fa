"""Supply-pressure drop under flow: the manifold loses k*Q^2 through a first-order lag.

Thesis 4.2.3 takes the supply pressure constant (accurate accumulator sizing: "a very small
system pressure drop during welding"). Here the valves see ps - d, where the drop d [Pa]
follows d_ss = k*Q^2 with the time constant of ``[terms.supply-drop] time_constant``
(accumulator and line), Q = (|q1| + |q2|)/2 the actuator's flow demand of both valves. The
sheet's ``supply.supply_pressure_drop`` [Pa] is read as the steady drop at the valves'
combined rated flow (the sum of ``fourth_stage.valve_a/valve_b.rated_flow``), which fixes
k (the engineering choice: the thesis quotes no flow with its drop). The drop is an extra
state and an extra output channel, ``supply_drop_pa``. The synthetic plant's
``supply-drop`` effect uses :func:`supply_drop_target` too.
"""

from __future__ import annotations

import numba as nb

from lfwbatch.sim import params as P
from lfwbatch.sim.terms.base import O0, Q0, S0, Param, Term


@nb.njit(cache=True, inline="always")
def supply_drop_target(q1: float, q2: float, k: float) -> float:
    """Steady supply-line drop [Pa] for the actuator flow demand (|q1| + |q2|)/2 [m^3/s]
    with the coefficient ``k`` [Pa s^2/m^6]."""
    q = 0.5 * (abs(q1) + abs(q2))
    return k * q * q


@nb.njit(cache=True, inline="always")
def supply(x, ps, p):
    """The valves' supply pressure: the supply input less the drop."""
    return ps - x[S0]


@nb.njit(cache=True, inline="always")
def rates(x, q1, q2, p, dx):
    """The drop's rate: towards the steady drop of the flow demand with the time constant."""
    dx[S0] = (supply_drop_target(q1, q2, p[Q0]) - x[S0]) / p[Q0 + 1]
    return 0.0


@nb.njit(cache=True, inline="always")
def outputs(x, u, ps, p, out):
    """The drop itself, ``supply_drop_pa`` [Pa]."""
    out[O0] = x[S0]
    return 0.0


def _block(value) -> tuple[float, ...]:
    rated = sum(value(f"fourth_stage.{v}.rated_flow") for v in P.VALVES)
    k = value("supply.supply_pressure_drop") / rated**2
    return (k, value("terms.supply-drop.time_constant"))


TERM = Term(
    id="supply-drop",
    description=(
        "supply pressure drop under flow: the valves see the supply less k*Q^2 of the "
        "actuator's flow demand, through a first-order lag (accumulator and line)"
    ),
    sheet_entries=("supply.supply_pressure_drop",),
    params=(
        Param(
            "time_constant",
            "s",
            1e-5,
            1.0,
            2e-3,
            "lag of the drop behind the flow demand (accumulator and supply line)",
        ),
    ),  # fmt: skip
    states=("supply_drop",),
    outputs=("supply_drop_pa",),
    n_params=2,
    block=_block,
    entries=(
        Param(
            "supply.supply_pressure_drop",
            "Pa",
            0.0,
            50e5,
            0.0,
            "steady supply drop at both valves' combined rated flow",
        ),
    ),
)
