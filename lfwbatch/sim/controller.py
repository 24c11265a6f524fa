"""The digital outer controller, one sample at a time: APC -> PID in position control,
load control in forging, and the weld model's amplitude tracker (all explicit state).

Shared by the compiled runner and the reference solver so both apply the same controller.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.apc import apc_step, delayed
from lfwbatch.sim.pid import load_control, position_pid
from lfwbatch.sim.weld import track_amplitude

# controller state vector entries
W0, W1, INTEG, E_PREV, LOAD_INTEG, DRIVE, MODE, X_OLD, CLIMBING, PEAK, X_MAX = range(11)
N_CONTROLLER = 11
HISTORY = 1024  # ring-buffer length for the APC's quarter-period delay [samples]


@nb.njit(cache=True)
def controller_initial(p: np.ndarray) -> np.ndarray:
    """Controller state at the start of a weld: APC weights from R and phi_r (Table 4)."""
    cs = np.zeros(N_CONTROLLER)
    cs[W0] = p[P.APC_GAIN] * np.cos(p[P.APC_PHASE_RAD])
    cs[W1] = -p[P.APC_GAIN] * np.sin(p[P.APC_PHASE_RAD])
    return cs


@nb.njit(cache=True)
def control(
    k: int,
    cs: np.ndarray,
    cmd_hist: np.ndarray,
    pos_hist: np.ndarray,
    cmd: float,
    mode: int,
    pos: float,
    force: float,
    p: np.ndarray,
) -> float:
    """Controller sample ``k``: update ``cs`` and the histories, return the servo drive."""
    head = k % HISTORY
    cmd_hist[head] = cmd
    pos_hist[head] = pos
    if mode == 0:
        lag = p[P.CTRL_RATE_HZ] / (4.0 * p[P.FREQ_SET_HZ])
        ready = k > lag + 1.0
        cmd_q = delayed(cmd_hist, head, lag) if ready else 0.0
        pos_q = delayed(pos_hist, head, lag) if ready else 0.0
        freeze = p[P.APC_FREEZE] * p[P.AMP_SET_M]
        adapt = cmd * cmd + cmd_q * cmd_q > freeze * freeze
        cs[W0], cs[W1], ref = apc_step(cs[W0], cs[W1], cmd, cmd_q, pos, pos_q, adapt, p)
        cs[DRIVE], cs[INTEG], cs[E_PREV] = position_pid(ref, pos, cs[INTEG], cs[E_PREV], p)
        cs[MODE] = 0.0
    else:
        if cs[MODE] == 0.0:  # bumpless switch: load integrator starts at the last drive
            cs[LOAD_INTEG] = cs[DRIVE]
            cs[MODE] = 1.0
        cs[DRIVE], cs[LOAD_INTEG] = load_control(force, cs[LOAD_INTEG], p)
    return cs[DRIVE]


@nb.njit(cache=True)
def track(cs: np.ndarray, pos: float, p: np.ndarray) -> None:
    """Update the weld model's displacement-amplitude tracker after a sample (Appendix 1)."""
    cs[X_OLD], climbing, cs[PEAK], cs[X_MAX] = track_amplitude(
        pos, cs[X_OLD], cs[CLIMBING] > 0.5, cs[PEAK], cs[X_MAX], p[P.AMP_TRACKER_M]
    )
    cs[CLIMBING] = 1.0 if climbing else 0.0
