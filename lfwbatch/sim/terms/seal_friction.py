"""Actuator seal friction: Coulomb (smoothed), viscous and Stribeck friction on the piston.

Table 5 gives the actuator's Coulomb friction as 0 and eq (44) lumps guide and seal friction
into one tanh of the velocity in m/s. Real piston and rod seals drag on the piston with

    F = -(F_c + F_s * exp(-(v/v_s)^2)) * tanh(v/v_c) - b * v

(F_c the Coulomb force, F_s the extra breakaway force of the Stribeck effect that fades
above the Stribeck velocity v_s, b the viscous coefficient of the oil film). The sign
function is smoothed by tanh(v/v_c): ``velocity_scale_m_s`` = 2 mm/s by default, well below
the weld's velocities (~0.5 m/s) and wide enough that the friction's slope F_c/v_c on the
moving mass (a time constant m*v_c/F_c of ~0.3 ms at a few kN) stays above the
integrator's step (1/8192 s). The seals sit between the oil and the rod, so the load cell in
the rod does not see this force: it shows in the force balance (P1-P2)*A - F_load = m*a,
not in ``force_n``. The sheet's ``actuator.coulomb_friction`` (Table 5) is the thesis
equations' own sharp (1 mm/s) Coulomb entry; use one or the other.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from lfwbatch.sim.model import VY
from lfwbatch.sim.terms.base import Q0, Param, Term


@nb.njit(cache=True, inline="always")
def force(x, p):
    """The seals' friction force on the piston along +y [N] (opposes the velocity)."""
    v = x[VY]
    fc = p[Q0]
    if p[Q0 + 2] != 0.0:
        fc += p[Q0 + 2] * np.exp(-((v / p[Q0 + 3]) ** 2))
    return -(fc * np.tanh(v / p[Q0 + 4]) + p[Q0 + 1] * v)


def _block(value) -> tuple[float, ...]:
    return tuple(value(f"terms.seal-friction.{prm.name}") for prm in TERM.params)


TERM = Term(
    id="seal-friction",
    description=(
        "actuator piston and rod seal friction: a Coulomb drag that reverses with the "
        "velocity (plus a Stribeck breakaway at low speed) and a viscous drag in proportion "
        "to it; the load cell does not see it"
    ),
    sheet_entries=(),
    params=(
        Param("coulomb_n", "N", 0.0, 5e4, 0.0, "Coulomb friction force of the seals"),
        Param("viscous_n_s_m", "N s/m", 0.0, 1e5, 0.0, "viscous friction of the seals"),
        Param("stribeck_n", "N", 0.0, 5e4, 0.0, "breakaway force above Coulomb at rest"),
        Param(
            "stribeck_velocity_m_s",
            "m/s",
            1e-3,
            1.0,
            0.02,
            "velocity over which the breakaway force fades",
        ),
        Param(
            "velocity_scale_m_s",
            "m/s",
            1e-4,
            0.1,
            2e-3,
            "velocity scale of the smoothed sign (tanh) of the Coulomb friction",
        ),
    ),
    states=(),
    outputs=(),
    n_params=5,
    block=_block,
)
