"""Reference solution: the same equations and controller, plant integrated by scipy's
``solve_ivp`` (Radau or BDF) at tight tolerance between controller samples.

Used by the accuracy test and the speed benchmark; far too slow for production. The plant's
right-hand side is the compiled one of the composition (the equations are not reduced);
the controller is :mod:`lfwbatch.sim.controller`, so the only difference from the runner
is the integrator.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from lfwbatch.sim import params as P
from lfwbatch.sim.controller import HISTORY, X_MAX, control, controller_initial, track
from lfwbatch.sim.inputs import ControllerInputs
from lfwbatch.sim.model import Composition


def state_scale(comp: Composition, x0: np.ndarray) -> np.ndarray:
    """Absolute tolerance scale per state: pressures in Pa, everything else in its own unit."""
    scale = np.full(x0.shape, 1e-3)
    scale[comp.pressure_states] = 1e7
    return scale


def reference_run(
    comp: Composition,
    p: np.ndarray,
    ep: np.ndarray,
    inputs: ControllerInputs,
    method: str = "Radau",
    rtol: float = 1e-9,
    atol_scale: float = 1e-9,
) -> np.ndarray:
    """Outputs (rows as the runner's ``out``) with the plant integrated by ``solve_ivp``."""
    fs = p[P.CTRL_RATE_HZ]
    n = len(inputs.command_m)
    x = comp.initial_state(p, ep)
    atol = state_scale(comp, x) * atol_scale
    cs = controller_initial(p)
    cmd_hist = np.zeros(HISTORY)
    pos_hist = np.zeros(HISTORY)
    out = np.full((len(inputs.out_k), len(comp.outputs)), np.nan)
    scratch = np.empty_like(x)
    row = np.empty(len(comp.outputs))
    samples: dict[int, np.ndarray] = {}
    wanted = set(inputs.out_k.tolist()) | set((inputs.out_k + 1).tolist())
    dt = 1.0 / fs
    for k in range(n):
        aux = inputs.aux[k]
        fz, ps, x_max = inputs.forge_force_n[k], inputs.supply_pa[k], cs[X_MAX]
        pos, force = comp.feedback(x, fz, x_max, p, ep, aux)
        u = control(k, cs, cmd_hist, pos_hist, inputs.command_m[k], inputs.mode[k], pos, force, p)
        if k in wanted:
            comp.measure(x, u, fz, x_max, ps, p, ep, aux, scratch, row)
            samples[k] = row.copy()
        if k == n - 1:
            break

        def f(_t, y, u=u, fz=fz, x_max=x_max, ps=ps, aux=aux):
            dy = np.empty_like(y)
            comp.rhs(y, u, fz, x_max, ps, p, ep, aux, dy)
            return dy

        sol = solve_ivp(f, (0.0, dt), x, method=method, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"reference solver failed at sample {k}: {sol.message}")
        x = sol.y[:, -1].copy()
        track(cs, comp.feedback(x, fz, cs[X_MAX], p, ep, aux)[0], p)
    for i, (k, w) in enumerate(zip(inputs.out_k, inputs.out_w, strict=True)):
        out[i] = (
            samples[int(k)] if w == 0.0 else (1 - w) * samples[int(k)] + w * samples[int(k) + 1]
        )
    return out
