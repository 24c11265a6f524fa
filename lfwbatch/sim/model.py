"""The in-plane model of thesis chapter 4, composed from its subsystems.

State vector (36 numbers): valve A (12, see :mod:`lfwbatch.sim.valve`), valve B (12), the
actuator (y [m], dy/dt [m/s], P1, P2 [Pa]) and the resonator (8, see
:mod:`lfwbatch.sim.resonator`). The main resonator piston, the inner cage, the tooling and
the actuator piston move as one rigid mass (4.2.5.3).

A *composition* is what the generic runner (:mod:`lfwbatch.sim.integrate`) needs: the state
size, a right-hand side, the controller's feedback, the output measurement and the initial
state. New physics (a lap, a hysteresis, a friction law, a leakage path) is a physics term
(:mod:`lfwbatch.sim.terms`): a module filling the hook points of :func:`rhs`,
:func:`feedback` and :func:`measure` below (no-ops here, so the thesis model's arithmetic
is the thesis's), with its own states, parameters and output channels;
:func:`lfwbatch.sim.terms.compose.compose` binds the hooks into copies of these functions. The equations, the runner, the
controller and the integrator are not edited. The synthetic plant
(:mod:`lfwbatch.synth.plant`) is a composition of its own that reuses the subsystem
functions, the terms' functions and :func:`write_outputs`.

Each valve reads its own block of the parameter vector (:mod:`lfwbatch.sim.params`), so
valves A and B may differ (the sheet's per-valve tables).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.actuator import actuator_force, actuator_pressure_rates
from lfwbatch.sim.hydraulics import clip, four_way_flows
from lfwbatch.sim.resonator import N_RESONATOR, PG1, PG2, resonator_initial, resonator_rates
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
    + [P1, P2, RES, RES + 1, RES + PG1, RES + PG2],
    dtype=np.int64,
)  # fmt: skip


# Hook points where a physics term (:mod:`lfwbatch.sim.terms`) enters the equations. The
# thesis model binds the no-ops below (inlined away: its arithmetic is the thesis's); a model
# with terms is a copy of rhs/measure with these globals bound to the terms' functions
# (:func:`lfwbatch.sim.terms.compose`).
@nb.njit(cache=True, inline="always")
def no_supply(x: np.ndarray, ps: float, p: np.ndarray) -> float:
    """Supply pressure at the valves [Pa] from the supply input ``ps``: unchanged."""
    return ps


@nb.njit(cache=True, inline="always")
def no_drive(x: np.ndarray, v: int, u: float, p: np.ndarray, dx: np.ndarray) -> float:
    """Input of valve ``v`` (0 = A, 1 = B) from the servo drive ``u``: unchanged."""
    return u


@nb.njit(cache=True, inline="always")
def no_flows(x, o, q, v, q1, q2, p1, p2, ps, p):
    """4th-stage flows of valve ``v`` (states at ``o``, parameters at ``q``): unchanged."""
    return q1, q2


@nb.njit(cache=True, inline="always")
def no_spool(x, o, q, v, p1, p2, ps, p, dx):
    """Extra forces on valve ``v``'s spools, added to ``dx``: none."""
    return 0.0


@nb.njit(cache=True, inline="always")
def no_rates(x: np.ndarray, q1: float, q2: float, p: np.ndarray, dx: np.ndarray) -> float:
    """Rates of the terms' own states from the actuator flows q1, q2 [m^3/s]: none."""
    return 0.0


@nb.njit(cache=True, inline="always")
def no_force(x: np.ndarray, p: np.ndarray) -> float:
    """Extra force on the actuator piston along +y [N], inside the load cell: none."""
    return 0.0


@nb.njit(cache=True, inline="always")
def no_load(x: np.ndarray, v: float, x_max: float, fz: float, p: np.ndarray) -> float:
    """Extra external load on the cage [N] (added to F of eq 45, opposing +y): none."""
    return 0.0


@nb.njit(cache=True, inline="always")
def no_cage(x: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """Position [m] and velocity [m/s] of the inner cage: the rigid axis's, y and dy/dt."""
    return x[Y], x[VY]


@nb.njit(cache=True, inline="always")
def no_motion(
    x: np.ndarray, f_act: float, force: float, p: np.ndarray
) -> tuple[float, float, float]:
    """(reported force_n [N], actuator rod and cage accelerations [m/s^2]) from the force on
    the piston ``f_act`` and the external load ``force`` [N]: one rigid mass, eq 32."""
    acc = (f_act - force) / p[P.MOVING_MASS_KG]
    return force, acc, acc


@nb.njit(cache=True, inline="always")
def no_mechanics(x: np.ndarray, v: float, a: float, p: np.ndarray, dx: np.ndarray) -> float:
    """Extra rates added to ``dx`` after every thesis rate, given the cage velocity ``v``
    [m/s] and acceleration ``a`` [m/s^2]: none."""
    return 0.0


@nb.njit(cache=True, inline="always")
def no_position(x: np.ndarray, y: float, p: np.ndarray) -> float:
    """The position transducer's reading [m] of the cage position ``y``: ``y``."""
    return y


@nb.njit(cache=True, inline="always")
def no_outputs(x: np.ndarray, u: float, ps: float, p: np.ndarray, out: np.ndarray) -> float:
    """The terms' own output channels (after :data:`OUTPUTS` in ``out``): none."""
    return 0.0


term_supply, term_drive, term_flows = no_supply, no_drive, no_flows
term_spool, term_rates, term_outputs = no_spool, no_rates, no_outputs
term_force, term_load, term_mechanics, term_position = no_force, no_load, no_mechanics, no_position
term_cage, term_motion = no_cage, no_motion
VA, VB = P.VALVE_A_PARAMS, P.VALVE_B_PARAMS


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
    """dx/dt of the thesis model; returns (reported force_n: the external load F [N], cage
    acceleration [m/s^2])."""
    y, vy, p1, p2 = x[Y], x[VY], x[P1], x[P2]
    psv = term_supply(x, ps, p)
    q1a, q2a = valve_rates(x, VALVE_A, VA, term_drive(x, 0, u, p, dx), p1, p2, psv, p, dx)
    q1a, q2a = term_flows(x, VALVE_A, VA, 0, q1a, q2a, p1, p2, psv, p)
    term_spool(x, VALVE_A, VA, 0, p1, p2, psv, p, dx)
    q1b, q2b = valve_rates(x, VALVE_B, VB, term_drive(x, 1, u, p, dx), p1, p2, psv, p, dx)
    q1b, q2b = term_flows(x, VALVE_B, VB, 1, q1b, q2b, p1, p2, psv, p)
    term_spool(x, VALVE_B, VB, 1, p1, p2, psv, p, dx)
    term_rates(x, q1a + q1b, q2a + q2b, p, dx)
    dx[P1], dx[P2] = actuator_pressure_rates(y, vy, p1, p2, q1a + q1b, q2a + q2b, p)
    yc, vc = term_cage(x, p)
    f_res = resonator_rates(x, RES, yc, vc, p, dx)
    force = external_load(vc, x_max, fz, f_res, p) + term_load(x, vc, x_max, fz, p)
    f_act = actuator_force(y, vy, p1, p2, p) + term_force(x, p)
    reported, acc, a_cage = term_motion(x, f_act, force, p)
    dx[Y] = vy
    dx[VY] = acc
    term_mechanics(x, vc, a_cage, p, dx)
    return reported, a_cage


@nb.njit(cache=True)
def feedback(
    x: np.ndarray, fz: float, x_max: float, p: np.ndarray, ep: np.ndarray, aux: np.ndarray
):
    """What the controller measures: (position reading [m], reported force_n [N])."""
    f_res = p[P.RES_A1_M2] * (x[RES] - x[RES + 1])
    yc, vc = term_cage(x, p)
    force = external_load(vc, x_max, fz, f_res, p) + term_load(x, vc, x_max, fz, p)
    f_act = actuator_force(x[Y], x[VY], x[P1], x[P2], p) + term_force(x, p)
    return term_position(x, yc, p), term_motion(x, f_act, force, p)[0]


@nb.njit(cache=True, inline="always")
def fourth_stage_flows(
    x: np.ndarray, o: int, q: int, p1: float, p2: float, ps: float, p: np.ndarray
) -> tuple[float, float]:
    """The 4th-stage flows (into C1, out of C2) [m^3/s] of the valve at state offset ``o``
    with parameters at block ``q`` (eqs 28-31, as the valve computes them)."""
    opening = clip(x[o + X4] / p[q + P.S4_M], 1.0)
    return four_way_flows(p[q + P.KV4], opening, p1, p2, ps, p[P.RETURN_PA], p[P.DP_REG_PA])


@nb.njit(cache=True, inline="always")
def write_outputs(
    out: np.ndarray,
    position: float,
    stroke: float,
    force: float,
    acc: float,
    p1: float,
    p2: float,
    pr1: float,
    pr2: float,
    rx1: float,
    rx2: float,
    spool_a: float,
    spool_b: float,
    u: float,
    flows: tuple[float, float, float, float],
    p: np.ndarray,
) -> None:
    """The output row (:data:`OUTPUTS`) from what the sensors read; ``flows`` are
    (valve A q1, valve A q2, valve B q1, valve B q2) [m^3/s]. Shared by every composition
    (the thesis model and the synthetic plant) so the channels mean the same everywhere."""
    out[O_POS] = position
    out[O_STROKE] = stroke
    out[O_FORCE] = force
    out[O_ACC] = acc
    out[O_P1] = p1
    out[O_P2] = p2
    out[O_RP1] = pr1
    out[O_RP2] = pr2
    out[O_RLOAD] = p[P.RES_A1_M2] * (pr1 - pr2)
    out[O_RX1] = rx1
    out[O_RX2] = rx2
    out[O_SPA] = spool_a
    out[O_SPB] = spool_b
    out[O_DRIVE] = u
    out[O_QA1], out[O_QA2], out[O_QB1], out[O_QB2] = flows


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
    """Write the model's output channels (:data:`OUTPUTS`, then the terms') into ``out``."""
    force, acc = rhs(x, u, fz, x_max, ps, p, ep, aux, dx)
    psv = term_supply(x, ps, p)
    qa1, qa2 = fourth_stage_flows(x, VALVE_A, VA, x[P1], x[P2], psv, p)
    qa1, qa2 = term_flows(x, VALVE_A, VA, 0, qa1, qa2, x[P1], x[P2], psv, p)
    qb1, qb2 = fourth_stage_flows(x, VALVE_B, VB, x[P1], x[P2], psv, p)
    qb1, qb2 = term_flows(x, VALVE_B, VB, 1, qb1, qb2, x[P1], x[P2], psv, p)
    write_outputs(
        out, term_position(x, term_cage(x, p)[0], p), x[Y], force, acc, x[P1], x[P2], x[RES],
        x[RES + 1], x[RES + 2], x[RES + 4], x[VALVE_A + X4], x[VALVE_B + X4], u,
        (qa1, qa2, qb1, qb2), p,
    )  # fmt: skip
    term_outputs(x, u, ps, p, out)


def initial_state(p: np.ndarray, ep: np.ndarray) -> np.ndarray:
    """At rest, centred: actuator chambers at the sheet's starting pressure (sheet header)."""
    x = np.zeros(N_STATES)
    x[VALVE_A : VALVE_A + N_VALVE] = valve_initial(p, VA)
    x[VALVE_B : VALVE_B + N_VALVE] = valve_initial(p, VB)
    x[P1] = x[P2] = p[P.ACT_P0]
    x[RES : RES + N_RESONATOR] = resonator_initial(p)
    return x


@dataclass(frozen=True, eq=False)
class Composition:
    """The pieces the runner compiles together; ``extra`` describes ``ep`` (effect params),
    ``outputs`` names the columns ``measure`` writes (the contract's :data:`OUTPUTS` first),
    ``valve_params`` where each valve's parameter block starts (:mod:`lfwbatch.sim.params`)
    and ``stroke_state`` the actuator position state checked against the cylinder's end."""

    name: str
    n_states: int
    rhs: Any
    feedback: Any
    measure: Any
    initial_state: Any
    pressure_states: np.ndarray
    extra: tuple[str, ...] = ()
    outputs: tuple[str, ...] = OUTPUTS
    valve_params: tuple[int, ...] = P.VALVE_PARAMS
    stroke_state: int = Y


THESIS_MODEL = Composition(
    name="thesis-ch4",
    n_states=N_STATES,
    rhs=rhs,
    feedback=feedback,
    measure=measure,
    initial_state=initial_state,
    pressure_states=PRESSURE_STATES,
)
