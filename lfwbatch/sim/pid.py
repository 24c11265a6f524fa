"""Digital outer loops at the controller rate: the position PID (thesis eq 1, Table 4) and the
forging load control (sheet [controller] load_*), both with clamped integrators."""

from __future__ import annotations

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.hydraulics import clip


@nb.njit(cache=True, inline="always")
def position_pid(
    reference: float, position: float, integ: float, e_prev: float, p: np.ndarray
) -> tuple[float, float, float]:
    """u[k] = kp*e + ki*sum(e) + kd*(e[k]-e[k-1]), e normalised by the full-scale error.

    Returns (servo drive in [-1, 1], new integrator, e[k])."""
    e = (reference - position) / p[P.POS_FULL_SCALE_M]
    integ = clip(integ + p[P.KI_SAMPLE] * e, p[P.INTEG_LIMIT])
    u = p[P.KP] * e + integ + p[P.KD_SAMPLE] * (e - e_prev)
    return clip(u, p[P.DRIVE_LIMIT]), integ, e


@nb.njit(cache=True, inline="always")
def load_control(force: float, integ: float, p: np.ndarray) -> tuple[float, float]:
    """Forging hold at the commanded in-plane load: ef = (F_cmd - F)/F_forge_set.

    Returns (servo drive, new integrator)."""
    ef = (p[P.LOAD_COMMAND_N] - force) / p[P.FORGE_SET_N]
    integ = clip(integ + p[P.LOAD_KI_SAMPLE] * ef, p[P.INTEG_LIMIT])
    return clip(p[P.LOAD_KP] * ef + integ, p[P.DRIVE_LIMIT]), integ
