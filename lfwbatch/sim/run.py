"""Public entry points: simulate a recorded weld (trace-driven) or a recipe (set points)."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from lfwbatch.io.weld import Weld
from lfwbatch.machine import Machine
from lfwbatch.sim import params as P
from lfwbatch.sim.inputs import (
    ControllerInputs,
    SetPoints,
    output_grid,
    resample_trace,
    setpoint_profiles,
    step_mode,
)
from lfwbatch.sim.integrate import STATUS_OK, STATUS_TEXT, runner
from lfwbatch.sim.model import Composition
from lfwbatch.sim.value import DEFAULT_SUBSTEPS, Model

__all__ = ["DEFAULT_SUBSTEPS", "SimResult", "run_inputs", "simulate_weld", "trace_inputs"]


@dataclass(frozen=True, eq=False)
class SimResult:
    """A model run on a time base: ``channels`` holds the composition's outputs (the
    contract's :data:`~lfwbatch.sim.model.OUTPUTS`, then its terms') plus the inputs
    ``command_position_m``, ``forge_force_n`` and ``supply_pressure_pa``."""

    time_s: np.ndarray
    channels: dict[str, np.ndarray]
    ok: bool
    reason: str = ""
    fail_time_s: float = float("nan")
    wall_time_s: float = 0.0
    notes: tuple[str, ...] = field(default=())
    model: Model | None = field(default=None, repr=False)  # set by simulate_weld


def trace_inputs(
    weld: Weld, machine: Machine, forging_start_s: float | None, measured_supply: bool
) -> ControllerInputs:
    """Controller-rate inputs from a recording: its command, forge force, control mode
    (recorded, or load control from ``forging_start_s`` on) and supply pressure (the sheet's,
    or the recorded one when ``measured_supply``)."""
    fs = machine.controller.sample_rate
    n, out_k, out_w = output_grid(weld.time_s, fs)
    t_ctrl = np.arange(n) / fs
    cmd = resample_trace(
        weld.time_s, weld["command_position_m"], t_ctrl, "command_position_m", True
    )
    fz = resample_trace(weld.time_s, weld["forge_force_n"], t_ctrl, "forge_force_n", False)
    if weld.has("control_mode"):
        mode = step_mode(weld.time_s, weld["control_mode"], t_ctrl)
    else:
        start = np.inf if forging_start_s is None else forging_start_s
        mode = (t_ctrl >= start).astype(np.int8)
    if measured_supply and weld.has("supply_pressure_pa"):
        ps = resample_trace(
            weld.time_s, weld["supply_pressure_pa"], t_ctrl, "supply_pressure_pa", False
        )
    else:
        ps = np.full(n, machine.supply.supply_pressure)
    return ControllerInputs(cmd, fz, mode, ps, np.zeros((n, 0)), out_k, out_w)


def run_inputs(
    comp: Composition,
    p: np.ndarray,
    ep: np.ndarray,
    inputs: ControllerInputs,
    time_s: np.ndarray,
    substeps: int = DEFAULT_SUBSTEPS,
) -> SimResult:
    """Run ``comp`` on prepared inputs and return its outputs on ``time_s``."""
    run = runner(comp)
    t0 = time.perf_counter()
    out, status, fail_t = run(
        p, ep, comp.initial_state(p, ep), inputs.command_m, inputs.forge_force_n, inputs.mode,
        inputs.supply_pa, inputs.aux, inputs.out_k, inputs.out_w, substeps,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    channels = {name: out[:, i] for i, name in enumerate(comp.outputs)}
    fs = p[P.CTRL_RATE_HZ]
    t_ctrl = np.arange(len(inputs.command_m)) / fs
    channels["command_position_m"] = np.interp(time_s, t_ctrl, inputs.command_m)
    channels["forge_force_n"] = np.interp(time_s, t_ctrl, inputs.forge_force_n)
    channels["supply_pressure_pa"] = np.interp(time_s, t_ctrl, inputs.supply_pa)
    ok = status == STATUS_OK
    reason = "" if ok else f"{STATUS_TEXT[status]} at t = {fail_t:.4f} s"
    return SimResult(time_s, channels, ok, reason, float(fail_t), wall)


def simulate_weld(weld: Weld, model: Model, *, forging_start_s: float | None = None) -> SimResult:
    """``model`` run beside a recording, on the recording's time base (its run options:
    ``model.substeps``, ``model.measured_supply``)."""
    inputs = trace_inputs(weld, model.machine, forging_start_s, model.measured_supply)
    p = model.weld_vector(weld)
    result = run_inputs(model.composition, p, np.zeros(0), inputs, weld.time_s, model.substeps)
    return dataclasses.replace(result, model=model)


def setpoint_inputs(
    sp: SetPoints,
    machine: Machine,
    time_s: np.ndarray,
    supply_pa: np.ndarray | None = None,
    aux: np.ndarray | None = None,
) -> ControllerInputs:
    """Controller-rate inputs generated from a recipe (for the synthetic plant)."""
    fs = machine.controller.sample_rate
    n, out_k, out_w = output_grid(time_s, fs)
    t_ctrl = np.arange(n) / fs
    cmd, fz, mode = setpoint_profiles(sp, t_ctrl)
    ps = np.full(n, machine.supply.supply_pressure) if supply_pa is None else supply_pa
    aux = np.zeros((n, 0)) if aux is None else aux
    return ControllerInputs(cmd, fz, mode, ps, aux, out_k, out_w)
