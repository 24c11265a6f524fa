"""The in-plane model of thesis chapter 4, composed from its subsystems.

State vector (34 numbers): valve A (12, see :mod:`lfwbatch.sim.valve`), valve B (12), the
actuator (y [m], dy/dt [m/s], P1, P2 [Pa]) and the resonator (6, see
:mod:`lfwbatch.sim.resonator`). The main resonator piston, the inner cage, the tooling and
the actuator piston move as one rigid mass (4.2.5.3).

A *composition* is what the generic runner (:mod:`lfwbatch.sim.integrate`) needs: the state
size, a right-hand side, the controller's feedback, the output measurement and the initial
state. New physics (a friction law, structural compliance, a leakage path, sensor dynamics)
is a new composition module that reuses the subsystem functions and adds its term; the
runner, the controller and the integrator are not edited. The synthetic plant
(:mod:`lfwbatch.synth.plant`) is such a composition.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.actuator import actuator_force, actuator_pressure_rates
from lfwbatch.sim.hydraulics import clip, four_way_flows
from lfwbatch.sim.resonator import N_RESONATOR, resonator_initial, resonator_rates
from lfwbatch.sim.valve import N_VALVE, X4, valve_initial, valve_rates
from lfwbatch.sim.weld import external_load

VALVE_A = 0
VALVE_B = VALVE_A + N_VALVE
ACT = VALVE_B + N_VALVE
Y, VY, P1, P2 = ACT, ACT + 1, ACT + 2, ACT + 3
RES = ACT + 4
N_STATES = RES + N_RESONATOR

#: Output columns of every composition: the contract's model outputs, then the 4th-stage
#: flows of each valve into C1 and out of C2 [m^3/s] (internal signals for prediction).
OUTPUTS: tuple[str, ...] = (
    "position_m", "force_n", "acceleration_m_s2", "actuator_p1_pa", "actuator_p2_pa",
    "resonator_load_n", "resonator_p1_pa", "resonator_p2_pa", "resonator_x1_m",
    "resonator_x2_m", "stroke_m", "valve_a_spool_m", "valve_b_spool_m", "servo_drive",
    "valve_a_q1_m3_s", "valve_b_q1_m3_s", "valve_a_q2_m3_s", "valve_b_q2_m3_s",
)  # fmt: skip
N_OUTPUTS = len(OUTPUTS)
(O_POS, O_FORCE, O_ACC, O_P1, O_P2, O_RLOAD, O_RP1, O_RP2, O_RX1, O_RX2, O_STROKE, O_SPA, O_SPB,
 O_DRIVE, O_QA1, O_QB1, O_QA2, O_QB2) = range(N_OUTPUTS)  # fmt: skip

#: Indices of the pressure states, checked for numerical blow-up by the runner.
PRESSURE_STATES = np.array(
    [VALVE_A + i for i in (6, 7, 10, 11)] + [VALVE_B + i for i in (6, 7, 10, 11)]
    + [P1, P2, RES, RES + 1],
    dtype=np.int64,
)  # fmt: skip


@nb.njit(cache=True)
def rhs(
    x: np.ndarray,
    u: float,
    fz: float,
    x_max: float,
    ps: float,
    p: np.ndarray,
    ep: np.ndarray,
    aux: np.ndarray,
    dx: np.ndarray,
) -> tuple[float, float]:
    """dx/dt of the thesis model; returns (external load F [N], acceleration [m/s^2])."""
    y, vy, p1, p2 = x[Y], x[VY], x[P1], x[P2]
    q1a, q2a = valve_rates(x, VALVE_A, u, p1, p2, ps, p, dx)
    q1b, q2b = valve_rates(x, VALVE_B, u, p1, p2, ps, p, dx)
    dx[P1], dx[P2] = actuator_pressure_rates(y, vy, p1, p2, q1a + q1b, q2a + q2b, p)
    f_res = resonator_rates(x, RES, y, vy, p, dx)
    force = external_load(vy, x_max, fz, f_res, p)
    acc = (actuator_force(y, vy, p1, p2, p) - force) / p[P.MOVING_MASS_KG]
    dx[Y] = vy
    dx[VY] = acc
    return force, acc


@nb.njit(cache=True)
def feedback(
    x: np.ndarray, fz: float, x_max: float, p: np.ndarray, ep: np.ndarray, aux: np.ndarray
):
    """What the controller measures: (position [m], external load F [N])."""
    f_res = p[P.RES_A1_M2] * (x[RES] - x[RES + 1])
    return x[Y], external_load(x[VY], x_max, fz, f_res, p)


@nb.njit(cache=True)
def measure(
    x: np.ndarray,
    u: float,
    fz: float,
    x_max: float,
    ps: float,
    p: np.ndarray,
    ep: np.ndarray,
    aux: np.ndarray,
    dx: np.ndarray,
    out: np.ndarray,
) -> None:
    """Write the model's output channels (:data:`OUTPUTS`) for state ``x`` into ``out``."""
    force, acc = rhs(x, u, fz, x_max, ps, p, ep, aux, dx)
    out[O_POS] = x[Y]
    out[O_STROKE] = x[Y]
    out[O_FORCE] = force
    out[O_ACC] = acc
    out[O_P1] = x[P1]
    out[O_P2] = x[P2]
    out[O_RP1] = x[RES]
    out[O_RP2] = x[RES + 1]
    out[O_RLOAD] = p[P.RES_A1_M2] * (x[RES] - x[RES + 1])
    out[O_RX1] = x[RES + 2]
    out[O_RX2] = x[RES + 4]
    out[O_SPA] = x[VALVE_A + X4]
    out[O_SPB] = x[VALVE_B + X4]
    out[O_DRIVE] = u
    pr, reg, s4, kv4 = p[P.RETURN_PA], p[P.DP_REG_PA], p[P.S4_M], p[P.KV4]
    out[O_QA1], out[O_QA2] = four_way_flows(
        kv4, clip(x[VALVE_A + X4] / s4, 1.0), x[P1], x[P2], ps, pr, reg
    )
    out[O_QB1], out[O_QB2] = four_way_flows(
        kv4, clip(x[VALVE_B + X4] / s4, 1.0), x[P1], x[P2], ps, pr, reg
    )


def initial_state(p: np.ndarray, ep: np.ndarray) -> np.ndarray:
    """At rest, centred: actuator chambers at the sheet's starting pressure (sheet header)."""
    x = np.zeros(N_STATES)
    x[VALVE_A : VALVE_A + N_VALVE] = valve_initial(p)
    x[VALVE_B : VALVE_B + N_VALVE] = valve_initial(p)
    x[P1] = x[P2] = p[P.ACT_P0]
    x[RES : RES + N_RESONATOR] = resonator_initial(p)
    return x


@dataclass(frozen=True, eq=False)
class Composition:
    """The pieces the runner compiles together; ``extra`` describes ``ep`` (effect params)."""

    name: str
    n_states: int
    rhs: Any
    feedback: Any
    measure: Any
    initial_state: Any
    pressure_states: np.ndarray
    extra: tuple[str, ...] = ()


THESIS_MODEL = Composition(
    name="thesis-ch4",
    n_states=N_STATES,
    rhs=rhs,
    feedback=feedback,
    measure=measure,
    initial_state=initial_state,
    pressure_states=PRESSURE_STATES,
)
