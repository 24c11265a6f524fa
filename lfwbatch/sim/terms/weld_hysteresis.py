"""Weld-friction hysteresis: the friction follows a first-order-lagged sliding velocity.

Appendix 1 draws the weld's friction coefficient mu(v) as a single curve through the
origin, although the measured force-velocity loops open up (the thesis's figures show the
hysteresis). The plasticised layer at the interface has a memory: its shear stress answers
a change of the sliding velocity only after a relaxation time. Here the friction is
mu(v_lag) * F_forge, with v_lag following the cage velocity through a first-order lag of
``lag_s`` [s] (a state), so the force lags the velocity by about w*lag_s at the weld
frequency w and the force-velocity loop opens. ``force_n`` shows it most, near the
velocity's zero crossings (direction reversals), in the phases with a forge load.
"""

from __future__ import annotations

import numba as nb

from lfwbatch.sim.model import VY
from lfwbatch.sim.terms.base import O0, Q0, S0, Param, Term
from lfwbatch.sim.weld import weld_friction_coefficient


@nb.njit(cache=True, inline="always")
def rates(x, q1, q2, p, dx):
    """The lagged velocity follows the cage velocity with the lag (frozen when it is 0)."""
    lag = p[Q0]
    dx[S0] = (x[VY] - x[S0]) / lag if lag > 0.0 else 0.0
    return 0.0


@nb.njit(cache=True, inline="always")
def load(x, v, x_max, fz, p):
    """The weld friction at the lagged velocity less eq 37's at the velocity itself [N]."""
    if p[Q0] > 0.0:
        mu = weld_friction_coefficient(x[S0], x_max, p) - weld_friction_coefficient(v, x_max, p)
        return mu * fz
    return 0.0


@nb.njit(cache=True, inline="always")
def outputs(x, u, ps, p, out):
    """The lagged sliding velocity, ``weld_velocity_lagged_m_s`` [m/s]."""
    out[O0] = x[S0]
    return 0.0


TERM = Term(
    id="weld-friction-hysteresis",
    description=(
        "hysteresis of the weld friction: the interface's shear answers the sliding "
        "velocity through a first-order lag, so the force-velocity loop opens and the "
        "force lags at each reversal"
    ),
    sheet_entries=(),
    params=(
        Param(
            "lag_s",
            "s",
            0.0,
            5e-3,
            0.0,
            "time constant with which the friction follows the sliding velocity",
        ),
    ),
    states=("weld_velocity_lagged",),
    outputs=("weld_velocity_lagged_m_s",),
    n_params=1,
    block=lambda value: (value("terms.weld-friction-hysteresis.lag_s"),),
)
