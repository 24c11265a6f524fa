"""Coulomb friction of the resonator's nitrogen pistons and of its main piston.

Thesis 4.2.5.2 leaves the resonator frictionless. Each nitrogen piston slides in its bore
on seals (eq 41 gains -F_n * tanh(v_n/v_c) on the 10 kg piston) and the main resonator
piston, which moves with the cage, drags on its own seals: an extra load on the cage,
F_r * tanh(v/v_c), that the load cell in the rod, ``force_n`` and the load controller all
see. The nitrogen pistons' friction damps the gas spring and shifts the resonator
pressures' phase; the main piston's adds a square-wave-like share to the force at each
reversal. The sign is smoothed with tanh(v/v_c), ``velocity_scale_m_s`` = 20 mm/s by
default: wide enough that on the light nitrogen pistons the friction's slope F_n/v_c keeps
a time constant (m*v_c/F_n ~ 0.25 ms at 800 N) above the integrator's step (1/8192 s), so
near rest they are damped instead of sticking.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.model import RES
from lfwbatch.sim.resonator import VN1, VN2
from lfwbatch.sim.terms.base import Q0, Param, Term


@nb.njit(cache=True, inline="always")
def load(x, v, x_max, fz, p):
    """The main resonator piston's seal friction on the cage [N], opposing +y motion."""
    return p[Q0 + 1] * np.tanh(v / p[Q0 + 2])


@nb.njit(cache=True, inline="always")
def mechanics(x, p, dx):
    """Each nitrogen piston's seal friction, added to its acceleration."""
    f = p[Q0]
    if f != 0.0:
        m2, vc = p[P.RES_M2_KG], p[Q0 + 2]
        dx[RES + VN1] -= f * np.tanh(x[RES + VN1] / vc) / m2
        dx[RES + VN2] -= f * np.tanh(x[RES + VN2] / vc) / m2
    return 0.0


def _block(value) -> tuple[float, ...]:
    return tuple(value(f"terms.resonator-piston-friction.{prm.name}") for prm in TERM.params)


TERM = Term(
    id="resonator-piston-friction",
    description=(
        "Coulomb friction of the resonator's nitrogen pistons in their bores (damps the "
        "gas springs) and of the main resonator piston's seals (an extra load on the cage "
        "that reverses with the motion)"
    ),
    sheet_entries=(),
    params=(
        Param("nitrogen_coulomb_n", "N", 0.0, 5e3, 0.0, "Coulomb friction of each nitrogen piston"),
        Param(
            "piston_coulomb_n",
            "N",
            0.0,
            2e4,
            0.0,
            "Coulomb friction of the main resonator piston (on the cage)",
        ),
        Param(
            "velocity_scale_m_s",
            "m/s",
            1e-3,
            0.2,
            2e-2,
            "velocity scale of the smoothed sign (tanh) of both frictions",
        ),
    ),
    states=(),
    outputs=(),
    n_params=3,
    block=_block,
)
