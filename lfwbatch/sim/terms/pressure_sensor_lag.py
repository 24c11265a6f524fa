"""First-order lag of the pressure transducers (actuator C1/C2, resonator C1/C2).

The model records its pressures as they are; a real strain-gauge transducer on a tapping
(and its line, its filter) reads them through a first-order lag, tau * dP_read/dt =
P - P_read, so the recorded pressures lose amplitude and lag in phase by about w*tau at
the weld frequency w, more at the harmonics; ``resonator_load_n`` (A1 times the difference
of two lagged readings) shows it most. The machine moves as before: the controller reads
no pressure. The readings are four states that start at the true pressures; at ``tau_s``
= 0 the channels are the pressures themselves.
"""

from __future__ import annotations

import numba as nb

from lfwbatch.sim import params as P
from lfwbatch.sim.model import O_P1, O_P2, O_RLOAD, O_RP1, O_RP2, P1, P2, RES
from lfwbatch.sim.terms.base import Q0, S0, Param, Term


@nb.njit(cache=True, inline="always")
def rates(x, q1, q2, p, dx):
    """Each reading follows its pressure with the lag (frozen when it is 0)."""
    tau = p[Q0]
    if tau > 0.0:
        dx[S0] = (x[P1] - x[S0]) / tau
        dx[S0 + 1] = (x[P2] - x[S0 + 1]) / tau
        dx[S0 + 2] = (x[RES] - x[S0 + 2]) / tau
        dx[S0 + 3] = (x[RES + 1] - x[S0 + 3]) / tau
    else:
        dx[S0] = dx[S0 + 1] = dx[S0 + 2] = dx[S0 + 3] = 0.0
    return 0.0


@nb.njit(cache=True, inline="always")
def outputs(x, u, ps, p, out):
    """The pressure channels (and the resonator load from them) as the transducers read."""
    if p[Q0] > 0.0:
        out[O_P1], out[O_P2] = x[S0], x[S0 + 1]
        out[O_RP1], out[O_RP2] = x[S0 + 2], x[S0 + 3]
        out[O_RLOAD] = p[P.RES_A1_M2] * (x[S0 + 2] - x[S0 + 3])
    return 0.0


def initial(x, s0, p) -> None:
    """The readings start at the true pressures."""
    x[s0 : s0 + 4] = x[P1], x[P2], x[RES], x[RES + 1]


TERM = Term(
    id="pressure-sensor-lag",
    description=(
        "first-order lag of the pressure transducers: the recorded actuator and resonator "
        "pressures lose amplitude and lag in phase, more at the harmonics; the machine "
        "itself moves as before"
    ),
    sheet_entries=(),
    params=(Param("tau_s", "s", 0.0, 5e-3, 0.0, "time constant of each pressure transducer"),),
    states=("actuator_p1_read", "actuator_p2_read", "resonator_p1_read", "resonator_p2_read"),
    outputs=(),
    n_params=1,
    block=lambda value: (value("terms.pressure-sensor-lag.tau_s"),),
)
