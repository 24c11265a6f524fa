"""The synthetic plant: the thesis model plus what it leaves out (a :class:`Composition`).

It reuses the model's subsystems (servo valves, actuator, resonator, weld friction) and
adds, parameterised by the effect vector ``ep`` (:mod:`lfwbatch.synth.effects`; all
effects 0 = the thesis model exactly):

- structural compliance: the inner cage (with the resonator piston, the tooling and the
  weld) is a second mass on a spring-damper behind the actuator rod; ``stroke_m`` and the
  load cell are on the rod, ``position_m`` and the accelerometer on the cage;
- actuator seal friction, spool viscous friction, 4th-stage lap (overlap or underlap) and
  flow gain per valve, valve hysteresis (a play on each valve's input), spool flow forces,
  a cross-port bleed, a supply-line pressure drop under flow, nitrogen-piston and resonator
  seal friction, weld-friction hysteresis (friction follows a lagged velocity);
- sensor effects: calibration of the position feedback and the load cell (both read by the
  controller), nitrogen-piston position offsets and first-order pressure transducers.

Per-sample disturbances come in ``aux`` (:data:`N_AUX` columns): a signal added on the
servo-drive path to the valves (a loose wire, FC3) and one added to the position feedback
(a loose connection, FC4). The recorded ``servo_drive`` is the controller's output, before
the wiring, so it shows the loop's reaction.

The effects that are also physics terms of the model (lap, hysteresis, flow force, supply
drop) use the terms' own functions (:mod:`lfwbatch.sim.terms`), and the outputs are written
by the model's :func:`lfwbatch.sim.model.write_outputs`, so plant and model share them.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from lfwbatch.sim import model as M
from lfwbatch.sim import params as P
from lfwbatch.sim.actuator import actuator_force, actuator_pressure_rates
from lfwbatch.sim.hydraulics import clip, signed_sqrt
from lfwbatch.sim.model import Composition, write_outputs
from lfwbatch.sim.resonator import VN1, VN2, XN1, XN2, resonator_rates
from lfwbatch.sim.terms.flow_force import spool_flow_force
from lfwbatch.sim.terms.spool_lap import lapped_flows
from lfwbatch.sim.terms.supply_drop import supply_drop_target
from lfwbatch.sim.terms.valve_hysteresis import play_rate
from lfwbatch.sim.valve import V3, V4, X4, valve_rates
from lfwbatch.sim.weld import external_load, weld_friction_coefficient
from lfwbatch.synth import effects as E

VALVE_A, VALVE_B, Y, VY, P1, P2, RES = M.VALVE_A, M.VALVE_B, M.Y, M.VY, M.P1, M.P2, M.RES
VA, VB = P.VALVE_A_PARAMS, P.VALVE_B_PARAMS  # the valves' parameter blocks
YC = M.N_STATES  # inner cage position [m] (= Y when rigid)
VC = YC + 1  # inner cage velocity [m/s]
DROP = VC + 1  # supply-line pressure drop [Pa]
HA = DROP + 1  # valve A input after its hysteresis play [1]
HB = HA + 1  # valve B input after its hysteresis play [1]
VLAG = HB + 1  # lagged cage velocity seen by the weld friction [m/s]
PF1 = VLAG + 1  # actuator C1, C2 and resonator C1, C2 transducer readings [Pa]
PF2, PFR1, PFR2 = PF1 + 1, PF1 + 2, PF1 + 3
N_STATES = PFR2 + 1

AUX_DRIVE = 0  # added to the servo drive on its way to both valves [1]
AUX_POSITION = 1  # added to the position feedback signal [m]
N_AUX = 2


@nb.njit(cache=True, inline="always")
def valve_flows(
    x: np.ndarray,
    o: int,
    q: int,
    p1: float,
    p2: float,
    ps: float,
    p: np.ndarray,
    lap: float,
    gain: float,
) -> tuple[float, float, float]:
    """The 4th-stage flows of the valve at offset ``o`` (parameters at ``q``) with its lap
    and flow-gain change."""
    opening = clip(x[o + X4] / p[q + P.S4_M], 1.0)
    kv = p[q + P.KV4] * (1.0 + gain)
    return lapped_flows(kv, opening, lap, p1, p2, ps, p[P.RETURN_PA], p[P.DP_REG_PA])


@nb.njit(cache=True, inline="always")
def valve(
    x: np.ndarray,
    o: int,
    q: int,
    drive: float,
    p1: float,
    p2: float,
    ps: float,
    p: np.ndarray,
    ep: np.ndarray,
    lap: float,
    gain: float,
    flow_force: float,
    dx: np.ndarray,
) -> tuple[float, float]:
    """One servo valve (lfwbatch.sim.valve; states at ``o``, parameters at ``q``) with the
    plant's spool friction, flow force ``flow_force`` [N/Pa at full opening], lap and flow
    gain; returns its actuator flows (q1 into C1, q2 out of C2) [m^3/s]."""
    q1, q2 = valve_rates(x, o, q, drive, p1, p2, ps, p, dx)
    dx[o + V3] -= ep[E.SPOOL3_VISCOUS_N_S_M] * x[o + V3] / p[q + P.M3_KG]
    dx[o + V4] -= ep[E.SPOOL4_VISCOUS_N_S_M] * x[o + V4] / p[q + P.M4_KG]
    if flow_force != 0.0:
        force = spool_flow_force(x[o + X4], p1, p2, ps, flow_force, flow_force, p, q)
        dx[o + V4] -= force / p[q + P.M4_KG]
    if lap != 0.0 or gain != 0.0:
        q1, q2, _ = valve_flows(x, o, q, p1, p2, ps, p, lap, gain)
    return q1, q2


@nb.njit(cache=True, inline="always")
def loads(
    x: np.ndarray, fz: float, x_max: float, f_res: float, p: np.ndarray, ep: np.ndarray
) -> tuple[float, float, float]:
    """(reported force_n [N], rod acceleration, cage acceleration [m/s^2]) for state ``x``.

    External load on the cage: eq 45 plus the resonator seal friction, with the weld friction
    at the lagged velocity when weld hysteresis is on. The load cell in the rod reads the
    spring force plus the inertia of the rod beyond it; the machine subtracts
    mass_compensation x the cage acceleration (contract ``force_n``).
    """
    rigid = ep[E.COMPLIANCE_M_N] == 0.0
    y, vy = x[Y], x[VY]
    yc = y if rigid else x[YC]
    vc = vy if rigid else x[VC]
    f_ext = external_load(vc, x_max, fz, f_res, p)
    if ep[E.WELD_LAG_S] > 0.0:
        mu_lag = weld_friction_coefficient(x[VLAG], x_max, p)
        f_ext += (mu_lag - weld_friction_coefficient(vc, x_max, p)) * fz
    f_ext += ep[E.RESONATOR_SEAL_N] * np.tanh(vc / E.RESONATOR_FRICTION_VELOCITY_M_S)
    seal = (
        ep[E.SEAL_COULOMB_N] * np.tanh(vy / E.COULOMB_VELOCITY_M_S) + ep[E.SEAL_VISCOUS_N_S_M] * vy
    )
    f_act = actuator_force(y, vy, x[P1], x[P2], p) - seal
    if rigid:
        acc = (f_act - f_ext) / p[P.MOVING_MASS_KG]
        a_rod = acc
        a_cage = acc
        f_cell = f_ext + ep[E.MASS_COMPENSATION_KG] * acc
    else:
        m_rod = ep[E.ROD_MASS_KG]
        m_cage = p[P.MOVING_MASS_KG] - m_rod
        k = 1.0 / ep[E.COMPLIANCE_M_N]
        c = 2.0 * ep[E.COMPLIANCE_DAMPING] * np.sqrt(k * m_rod * m_cage / (m_rod + m_cage))
        f_spring = k * (y - yc) + c * (vy - vc)
        a_rod = (f_act - f_spring) / m_rod
        a_cage = (f_spring - f_ext) / m_cage
        f_cell = f_spring + ep[E.BEYOND_CELL_KG] * a_rod
    reported = f_ext + ep[E.BEYOND_CELL_KG] * (a_rod - a_cage)
    reported += ep[E.FORCE_GAIN] * f_cell + ep[E.FORCE_OFFSET_N]
    return reported, a_rod, a_cage


@nb.njit(cache=True, inline="always")
def position_reading(x: np.ndarray, ep: np.ndarray, aux: np.ndarray) -> float:
    """The position feedback [m]: the cage position through the sensor's calibration plus
    the wiring disturbance of ``aux``."""
    yc = x[Y] if ep[E.COMPLIANCE_M_N] == 0.0 else x[YC]
    return yc + ep[E.POSITION_GAIN] * yc + ep[E.POSITION_OFFSET_M] + aux[AUX_POSITION]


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
    """dx/dt of the plant; returns (reported force_n [N], cage acceleration [m/s^2])."""
    p1, p2 = x[P1], x[P2]
    ps_m = ps - x[DROP]
    drive = u + aux[AUX_DRIVE]
    ua, ub = drive, drive
    dx[HA] = 0.0
    dx[HB] = 0.0
    if ep[E.HYSTERESIS_A] > 0.0:
        dx[HA] = play_rate(drive, x[HA], ep[E.HYSTERESIS_A])
        ua = x[HA]
    if ep[E.HYSTERESIS_B] > 0.0:
        dx[HB] = play_rate(drive, x[HB], ep[E.HYSTERESIS_B])
        ub = x[HB]
    ff_a = ep[E.FLOW_FORCE_N_PA] + ep[E.FLOW_FORCE_WEAR_A_N_PA]
    ff_b = ep[E.FLOW_FORCE_N_PA] + ep[E.FLOW_FORCE_WEAR_B_N_PA]
    q1a, q2a = valve(
        x, VALVE_A, VA, ua, p1, p2, ps_m, p, ep, ep[E.LAP_A], ep[E.FLOW_GAIN_A], ff_a, dx
    )
    q1b, q2b = valve(
        x, VALVE_B, VB, ub, p1, p2, ps_m, p, ep, ep[E.LAP_B], ep[E.FLOW_GAIN_B], ff_b, dx
    )
    q1 = q1a + q1b
    q2 = q2a + q2b
    dx[DROP] = 0.0
    if ep[E.SUPPLY_DROP_PA_S2_M6] > 0.0:
        target = supply_drop_target(q1, q2, ep[E.SUPPLY_DROP_PA_S2_M6])
        dx[DROP] = (target - x[DROP]) / ep[E.SUPPLY_DROP_TAU_S]
    if ep[E.BLEED_M3_S_PA05] != 0.0:
        q_bleed = ep[E.BLEED_M3_S_PA05] * signed_sqrt(p1 - p2, p[P.DP_REG_PA])
        q1 -= q_bleed
        q2 -= q_bleed
    y, vy = x[Y], x[VY]
    dx[P1], dx[P2] = actuator_pressure_rates(y, vy, p1, p2, q1, q2, p)
    rigid = ep[E.COMPLIANCE_M_N] == 0.0
    yc = y if rigid else x[YC]
    vc = vy if rigid else x[VC]
    f_res = resonator_rates(x, RES, yc, vc, p, dx)
    if ep[E.N2_FRICTION_N] != 0.0:
        m2 = p[P.RES_M2_KG]
        f_n2 = ep[E.N2_FRICTION_N]
        dx[RES + VN1] -= f_n2 * np.tanh(x[RES + VN1] / E.RESONATOR_FRICTION_VELOCITY_M_S) / m2
        dx[RES + VN2] -= f_n2 * np.tanh(x[RES + VN2] / E.RESONATOR_FRICTION_VELOCITY_M_S) / m2
    force, a_rod, a_cage = loads(x, fz, x_max, f_res, p, ep)
    dx[Y] = vy
    dx[VY] = a_rod
    dx[YC] = vc
    dx[VC] = a_cage
    dx[VLAG] = (vc - x[VLAG]) / ep[E.WELD_LAG_S] if ep[E.WELD_LAG_S] > 0.0 else 0.0
    tau = ep[E.PRESSURE_SENSOR_TAU_S]
    if tau > 0.0:
        dx[PF1] = (p1 - x[PF1]) / tau
        dx[PF2] = (p2 - x[PF2]) / tau
        dx[PFR1] = (x[RES] - x[PFR1]) / tau
        dx[PFR2] = (x[RES + 1] - x[PFR2]) / tau
    else:
        dx[PF1] = dx[PF2] = dx[PFR1] = dx[PFR2] = 0.0
    return force, a_cage


@nb.njit(cache=True)
def feedback(
    x: np.ndarray, fz: float, x_max: float, p: np.ndarray, ep: np.ndarray, aux: np.ndarray
):
    """What the controller reads: (position feedback [m], reported force_n [N])."""
    f_res = p[P.RES_A1_M2] * (x[RES] - x[RES + 1])
    return position_reading(x, ep, aux), loads(x, fz, x_max, f_res, p, ep)[0]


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
    """Write the plant's output channels (:data:`lfwbatch.sim.model.OUTPUTS`) into ``out``."""
    force, acc = rhs(x, u, fz, x_max, ps, p, ep, aux, dx)
    if ep[E.PRESSURE_SENSOR_TAU_S] > 0.0:
        p1, p2, pr1, pr2 = x[PF1], x[PF2], x[PFR1], x[PFR2]
    else:
        p1, p2, pr1, pr2 = x[P1], x[P2], x[RES], x[RES + 1]
    ps_m = ps - x[DROP]
    qa1, qa2, _ = valve_flows(x, VALVE_A, VA, x[P1], x[P2], ps_m, p, ep[E.LAP_A], ep[E.FLOW_GAIN_A])
    qb1, qb2, _ = valve_flows(x, VALVE_B, VB, x[P1], x[P2], ps_m, p, ep[E.LAP_B], ep[E.FLOW_GAIN_B])
    write_outputs(
        out, position_reading(x, ep, aux), x[Y], force, acc, p1, p2, pr1, pr2,
        x[RES + XN1] + ep[E.RESONATOR_X1_OFFSET_M], x[RES + XN2] + ep[E.RESONATOR_X2_OFFSET_M],
        x[VALVE_A + X4], x[VALVE_B + X4], u, (qa1, qa2, qb1, qb2), p,
    )  # fmt: skip


def initial_state(p: np.ndarray, ep: np.ndarray) -> np.ndarray:
    """At rest, centred, as the thesis model (sheet header), transducers reading the truth."""
    x = np.zeros(N_STATES)
    x[: M.N_STATES] = M.initial_state(p, ep)
    x[PF1] = x[PF2] = x[P1]
    x[PFR1], x[PFR2] = x[RES], x[RES + 1]
    return x


PLANT = Composition(
    name="synthetic-plant",
    n_states=N_STATES,
    rhs=rhs,
    feedback=feedback,
    measure=measure,
    initial_state=initial_state,
    pressure_states=np.concatenate([M.PRESSURE_STATES, [PF1, PF2, PFR1, PFR2]]).astype(np.int64),
    extra=E.EP_NAMES,
)
