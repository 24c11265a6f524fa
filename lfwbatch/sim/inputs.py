"""Input profiles for the model at the controller rate.

Trace-driven runs take the recording's own command and forge force (thesis 5.2.1: the model
is run with each weld's inputs); set-point runs (the synthetic plant) build them from a
recipe: contact (command 0, forge force rising to the seating force), a linear ramp of the
sinusoid's amplitude (phase 0 at the start of ramp up), the hold, a linear ramp down, then
forging in load control (sheet header "Weld cycle").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfwbatch.dsp.spline import natural_cubic_spline
from lfwbatch.errors import SimulationError


@dataclass(frozen=True)
class ControllerInputs:
    """Inputs per controller sample and where the outputs are wanted."""

    command_m: np.ndarray
    forge_force_n: np.ndarray
    mode: np.ndarray  # int8, 0 position control, 1 load control
    supply_pa: np.ndarray
    aux: np.ndarray  # (n, n_aux) per-sample disturbances defined by the composition
    out_k: np.ndarray  # int64: controller sample at or before each output time
    out_w: np.ndarray  # blend weight towards sample out_k + 1


def output_grid(time_s: np.ndarray, rate_hz: float) -> tuple[int, np.ndarray, np.ndarray]:
    """Controller samples needed to cover ``time_s`` [s] and the blend of each output time."""
    pos = time_s * rate_hz
    k = np.floor(pos + 1e-9).astype(np.int64)
    w = pos - k
    w[np.abs(w) < 1e-9] = 0.0
    n = int(k[-1]) + (2 if w[-1] > 0 else 1)
    return n, k, w


def resample_trace(
    time_s: np.ndarray, values: np.ndarray, t_ctrl: np.ndarray, name: str, smooth: bool
) -> np.ndarray:
    """A recorded input on the controller grid (cubic where ``smooth``, else linear)."""
    if not np.all(np.isfinite(values)):
        raise SimulationError(
            f"input channel {name!r} has NaN samples; run with --repair or fix the recording"
        )
    if smooth:
        return natural_cubic_spline(time_s, values, t_ctrl)
    return np.interp(t_ctrl, time_s, values)


def step_mode(time_s: np.ndarray, mode: np.ndarray, t_ctrl: np.ndarray) -> np.ndarray:
    """A recorded control mode held from each sample to the next (zero-order hold).

    The controller sample i takes the last recorded sample j with time_s[j] <= t_ctrl[i]
    (within 1e-12 s); found from where each recorded sample's hold starts on the controller
    grid, a search of the shorter array in the longer one."""
    starts = np.searchsorted(t_ctrl + 1e-12, time_s, side="left")
    held = np.cumsum(np.bincount(starts, minlength=t_ctrl.size + 1)[: t_ctrl.size]) - 1
    return (np.nan_to_num(mode[np.clip(held, 0, len(mode) - 1)]) > 0.5).astype(np.int8)


@dataclass(frozen=True)
class SetPoints:
    """A weld recipe as the controller sees it (durations [s], forces [N], set points)."""

    frequency_hz: float
    amplitude_m: float
    contact_s: float
    ramp_up_s: float
    hold_s: float  # conditioning + burn-off
    ramp_down_s: float
    forging_s: float
    seating_force_n: float
    friction_force_n: float
    forge_force_n: float
    forge_time_constant_s: float

    @property
    def duration_s(self) -> float:
        return self.contact_s + self.ramp_up_s + self.hold_s + self.ramp_down_s + self.forging_s

    def boundaries(self) -> dict[str, float]:
        """Start time [s] of ramp up, hold, ramp down and forging."""
        t_ru = self.contact_s
        t_hold = t_ru + self.ramp_up_s
        t_rd = t_hold + self.hold_s
        return {
            "ramp_up": t_ru,
            "hold": t_hold,
            "ramp_down": t_rd,
            "forging": t_rd + self.ramp_down_s,
        }


def setpoint_profiles(sp: SetPoints, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(command [m], forge force set-point response [N], mode) at times ``t`` [s]."""
    b = sp.boundaries()
    envelope = np.interp(
        t,
        [0.0, b["ramp_up"], b["hold"], b["ramp_down"], b["forging"], t[-1] + 1.0],
        [0.0, 0.0, 1.0, 1.0, 0.0, 0.0],
    )
    phase = 2.0 * np.pi * sp.frequency_hz * (t - b["ramp_up"])
    command = sp.amplitude_m * envelope * np.sin(phase)
    target = np.interp(
        t,
        [0.0, 0.5 * sp.contact_s, b["ramp_up"], b["hold"], b["ramp_down"], b["forging"], t[-1] + 1],
        [0.0, sp.seating_force_n, sp.seating_force_n, sp.friction_force_n, sp.friction_force_n,
         sp.forge_force_n, sp.forge_force_n],
    )  # fmt: skip
    forge = first_order(target, t, sp.forge_time_constant_s)
    mode = (t >= b["forging"]).astype(np.int8)
    return command, forge, mode


def first_order(target: np.ndarray, t: np.ndarray, tau_s: float) -> np.ndarray:
    """Discrete first-order lag (time constant ``tau_s`` [s]) of ``target`` on the uniform grid ``t``."""
    a = np.exp(-(t[1] - t[0]) / tau_s) if len(t) > 1 else 0.0
    from scipy.signal import lfilter  # set-point runs only: keeps scipy.signal off diagnose's path

    out, _ = lfilter([1.0 - a], [1.0, -a], target, zi=[a * target[0]])
    return out
