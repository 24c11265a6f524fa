"""Structural compliance between the actuator rod and the inner cage: a second mass.

Thesis 4.2.5.3 moves the actuator piston, the main resonator piston, the inner cage and the
tooling as one rigid mass. The rod, its joint to the cage and the frame give: the actuator
piston and rod (``actuator.piston_mass``) drive the cage (the rest of the moving mass)
through a spring of compliance ``compliance_m_n`` [m/N] and a damper of ``damping_ratio``
of the mode's critical damping. The rod-cage mode, at f = sqrt(k*(1/m_rod + 1/m_cage))/2pi,
rings at each reversal and sharp change of force; below it the two move together. The
actuator LVDT (``stroke_m``) and the load cell are on the rod, the position feedback
(``position_m``), the accelerometer, the resonator and the weld on the cage; so
``stroke_m - position_m`` is the spring's stretch, and the load cell reads the spring force
plus the inertia of the rod beyond it (``actuator.rod_mass_beyond_load_cell``), from which
the machine subtracts ``sensors.mass_compensation`` times the cage's acceleration
(``force_n`` = F + m_beyond*(a_rod - a_cage) with that compensation). Two states: the
cage's position and velocity. At ``compliance_m_n`` = 0 the axis is rigid: the thesis
equations.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.model import VY, Y
from lfwbatch.sim.terms.base import Q0, S0, Param, Term


@nb.njit(cache=True, inline="always")
def cage(x, p):
    """The cage's position and velocity: its own states, or the rod's when rigid."""
    if p[Q0] == 0.0:
        return x[Y], x[VY]
    return x[S0], x[S0 + 1]


@nb.njit(cache=True, inline="always")
def motion(x, f_act, force, p):
    """Rod and cage on the spring-damper: (reported force_n, rod and cage accelerations)."""
    mass = p[P.MOVING_MASS_KG]
    if p[Q0] == 0.0:
        acc = (f_act - force) / mass
        return force, acc, acc
    m_rod = p[Q0 + 2]
    m_cage = mass - m_rod
    k = 1.0 / p[Q0]
    c = 2.0 * p[Q0 + 1] * np.sqrt(k * m_rod * m_cage / (m_rod + m_cage))
    f_spring = k * (x[Y] - x[S0]) + c * (x[VY] - x[S0 + 1])
    a_rod = (f_act - f_spring) / m_rod
    a_cage = (f_spring - force) / m_cage
    return force + p[Q0 + 3] * (a_rod - a_cage), a_rod, a_cage


@nb.njit(cache=True, inline="always")
def mechanics(x, v, a, p, dx):
    """The cage's states move with its velocity and acceleration (with the rod when rigid)."""
    dx[S0] = v
    dx[S0 + 1] = a
    return 0.0


def _block(value) -> tuple[float, ...]:
    name = "terms.structural-compliance."
    return (
        value(name + "compliance_m_n"),
        value(name + "damping_ratio"),
        value("actuator.piston_mass"),
        value("actuator.rod_mass_beyond_load_cell"),
    )


TERM = Term(
    id="structural-compliance",
    description=(
        "structural compliance between the actuator rod and the inner cage (rod, joint, "
        "frame): the cage rides on a spring-damper behind the rod, a mode that rings at "
        "reversals; stroke and position part, the load cell reads the spring"
    ),
    sheet_entries=(),
    params=(
        Param(
            "compliance_m_n",
            "m/N",
            0.0,
            1e-8,
            0.0,
            "compliance of the rod-cage joint (1/stiffness)",
        ),
        Param(
            "damping_ratio",
            "1",
            0.0,
            1.0,
            0.05,
            "damping of the rod-cage mode as a share of critical",
        ),
    ),
    states=("cage_position", "cage_velocity"),
    outputs=(),
    n_params=4,
    block=_block,
)
