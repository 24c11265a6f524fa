"""One synthetic weld: plan it, run the plant in closed loop, record it, say what was in it.

A :class:`WeldSpec` fixes everything about a weld (component, machine, ids, time, effects,
faults, wear and a seed); :func:`simulate` runs the plant and returns its clean outputs on
the recording's time base, :func:`generate_weld` adds the recording chain and returns the
contract :class:`~lfwbatch.io.weld.Weld` and its truth. The seed is split into independent
streams (weld variation, faults, sensor noise), so the same spec with another effect or
fault has the same variation and the same noise: footprints compare sample by sample.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfwbatch.channels import CONTRACT_VERSION, REQUIRED_CHANNELS, SYNTH_GENERATOR
from lfwbatch.errors import SimulationError
from lfwbatch.io.weld import Weld
from lfwbatch.machine import Machine
from lfwbatch.sim import params as P
from lfwbatch.sim.inputs import ControllerInputs, output_grid
from lfwbatch.sim.run import run_inputs, setpoint_inputs
from lfwbatch.sim.terms.supply_drop import supply_drop_target
from lfwbatch.synth import effects as E
from lfwbatch.synth import variation as V
from lfwbatch.synth.faults import plan_faults
from lfwbatch.synth.moved import plant_spread
from lfwbatch.synth.plant import PLANT
from lfwbatch.synth.sensors import record
from lfwbatch.synth.wear import RATE_A, RATE_B, wear_values

TRUTH_VERSION = 1


@dataclass(frozen=True)
class WeldSpec:
    """Everything that determines one synthetic weld.

    ``effects``: (effect name, magnitude) pairs; ``faults``: (fault name, magnitude, onset
    [s] or None); ``wear``: valve wear state of the wear trend (None: new valves);
    ``moved``: (sheet key, true SI value) pairs of a moved plant (:mod:`lfwbatch.synth.moved`);
    ``entropy``: the weld's seed; ``duration_scale`` shortens the phases but the ramps.
    ``case``, ``index`` and ``start_temperature_c`` go to the truth and the thermal channels.
    """

    case: str
    index: int
    component: str
    machine_id: str
    weld_id: str
    started_at: str
    entropy: tuple[int, ...]
    blisk_serial: str | None = None
    blade_index: int | None = None
    effects: tuple[tuple[str, float], ...] = ()
    faults: tuple[tuple[str, float, float | None], ...] = ()
    wear: float | None = None
    start_temperature_c: float = 45.0
    duration_scale: float = 1.0
    moved: tuple[tuple[str, float], ...] = ()

    def streams(self) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
        """Independent generators for (weld variation, faults, sensor noise)."""
        children = np.random.SeedSequence(list(self.entropy)).spawn(3)
        return tuple(np.random.default_rng(c) for c in children)  # type: ignore[return-value]


@dataclass
class Simulated:
    """A simulated weld before the recording chain: clean channels on ``time_s`` and what
    went into the plant."""

    spec: WeldSpec
    time_s: np.ndarray
    clean: dict[str, np.ndarray]
    plan: V.WeldPlan
    spread: V.MachineSpread
    ep: np.ndarray
    inputs: ControllerInputs
    fault_truth: list[dict[str, Any]] = field(default_factory=list)


def plant_vector(
    spec: WeldSpec, spread: V.MachineSpread, sheet: dict[str, float] | None = None
) -> dict[str, float]:
    """The ep entries of ``spec``: the sheet's physics terms (:func:`E.sheet_values`), the
    machine's spread, its effects and its wear."""
    values = E.merge(dict(sheet or {}), spread.ep_values)
    for name, magnitude in spec.effects:
        E.merge(values, E.effect(name).values(magnitude))
    if spec.wear is not None:
        E.merge(values, wear_values(spec.component, spec.wear))
    return values


def simulate(spec: WeldSpec, machine: Machine, substeps: int | None = None) -> Simulated:
    """Run the plant for ``spec`` and return its clean outputs at the record rate."""
    var_rng, fault_rng, _ = spec.streams()
    spread = V.machine_spread(machine, spec.machine_id)
    if spec.moved:
        machine = machine.with_values(dict(spec.moved))
        spread = plant_spread(spread)
    component = machine.component(spec.component)
    plan = V.plan_weld(machine, component, var_rng, spec.duration_scale)
    sp = plan.set_points
    rate = machine.sensors.record_rate
    time_s = np.arange(int(np.floor(sp.duration_s * rate)) + 1) / rate
    fs = machine.controller.sample_rate
    n_ctrl = output_grid(time_s, fs)[0]
    t_ctrl = np.arange(n_ctrl) / fs
    faults = {name: (magnitude, onset) for name, magnitude, onset in spec.faults}
    fi = plan_faults(faults, spec.component, plan.phases(), t_ctrl, fault_rng)
    p = P.pack(machine, component, sp.amplitude_m, sp.frequency_hz, sp.forge_force_n)
    p = V.apply_friction(spread.apply(p), plan.friction_factors)
    values = plant_vector(spec, spread, E.sheet_values(machine))
    E.merge(values, fi.ep_values)
    ep = E.with_values(E.base_vector(machine), values)
    inputs = setpoint_inputs(
        sp, machine, time_s, supply_pa=spread.supply_pa + fi.supply_delta_pa, aux=fi.aux
    )
    fz = V.forge_ripple(inputs.forge_force_n, fs, machine.forge.ripple, var_rng)
    inputs = dataclasses.replace(inputs, forge_force_n=fz)
    kwargs = {} if substeps is None else {"substeps": substeps}
    result = run_inputs(PLANT, p, ep, inputs, time_s, **kwargs)
    if not result.ok:
        raise SimulationError(
            f"the synthetic plant failed for weld {spec.weld_id} ({spec.case} #{spec.index}): "
            f"{result.reason}; lower the effect or fault magnitudes"
        )
    clean = dict(result.channels)
    clean["supply_pressure_pa"] = manifold_pressure(time_s, clean, p, ep)
    clean["upset_m"] = V.upset(time_s, plan, component)
    clean["control_mode"] = inputs.mode[inputs.out_k].astype(np.float64)
    clean["valve_a_temp_c"], clean["valve_b_temp_c"] = V.valve_temperatures(
        time_s, machine, spread, spec.start_temperature_c, plan
    )
    return Simulated(spec, time_s, clean, plan, spread, ep, inputs, fi.truth)


def manifold_pressure(
    time_s: np.ndarray, clean: dict[str, np.ndarray], p: np.ndarray, ep: np.ndarray
) -> np.ndarray:
    """Supply pressure at the valve manifold [Pa]: the supply input less the supply-line drop.

    The plant integrates the drop as a state; it is rebuilt here from the recorded valve
    flows with the same law (:func:`lfwbatch.sim.terms.supply_drop.supply_drop_target`) and lag
    (exact for inputs linear between samples), since a composition's outputs are fixed.
    """
    supply = clean["supply_pressure_pa"]
    if ep[E.SUPPLY_DROP_PA_S2_M6] <= 0.0:
        return supply
    q1 = clean["valve_a_q1_m3_s"] + clean["valve_b_q1_m3_s"]
    q2 = clean["valve_a_q2_m3_s"] + clean["valve_b_q2_m3_s"]
    target = supply_drop_target.py_func(q1, q2, ep[E.SUPPLY_DROP_PA_S2_M6])
    dt = float(time_s[1] - time_s[0])
    tau = ep[E.SUPPLY_DROP_TAU_S]
    a = np.exp(-dt / tau)
    b0 = 1.0 - tau * (1.0 - a) / dt
    drop = np.empty_like(target)
    drop[0] = 0.0  # the plant starts with no drop
    for i in range(1, len(target)):
        drop[i] = a * drop[i - 1] + b0 * target[i] + (1.0 - a - b0) * target[i - 1]
    return supply - drop


def metadata(spec: WeldSpec, machine: Machine, plan: V.WeldPlan) -> dict[str, Any]:
    """The contract metadata of a synthetic weld (neutral: nothing names its case)."""
    sp = plan.set_points
    component = machine.component(spec.component)
    md: dict[str, Any] = {
        "schema_version": CONTRACT_VERSION,
        "weld_id": spec.weld_id,
        "component": spec.component,
        "machine_id": spec.machine_id,
        "started_at": spec.started_at,
        "frequency_hz": float(sp.frequency_hz),
        "amplitude_m": float(sp.amplitude_m),
        "friction_force_n": float(sp.friction_force_n),
        "forge_force_n": float(sp.forge_force_n),
        "weld_kind": component.weld_kind,
        "sample_rate_hz": float(machine.sensors.record_rate),
        "generator": SYNTH_GENERATOR,
    }
    if spec.blisk_serial is not None:
        md["blisk_serial"] = spec.blisk_serial
    if spec.blade_index is not None:
        md["blade_index"] = int(spec.blade_index)
    return md


def observed(sim: Simulated) -> dict[str, float]:
    """Quantities of the clean plant outputs that the truth reports (what a fault did)."""
    t, c = sim.time_s, sim.clean
    f0, f1 = sim.plan.phases()["forging"]
    late = t >= f0 + 0.4 * (f1 - f0)
    forging = t >= f0 + 0.1
    osc = (t >= sim.plan.phases()["ramp_up"][0]) & (t < f0)
    mismatch = c["valve_b_q1_m3_s"] - c["valve_a_q1_m3_s"]
    return {
        "hold_force_oscillation_rms_n": float(np.std(c["force_n"][late])),
        "hold_position_oscillation_rms_m": float(np.std(c["position_m"][forging])),
        "flow_mismatch_rms_m3_s": float(np.sqrt(np.mean(mismatch[osc] ** 2))),
        "flow_mismatch_mean_m3_s": float(np.mean(mismatch[osc])),
        "supply_min_pa": float(np.min(c["supply_pressure_pa"])),
        "supply_max_pa": float(np.max(c["supply_pressure_pa"])),
    }


def truth(sim: Simulated) -> dict[str, Any]:
    """What was put into the weld: case, phases, set points, variation, machine spread,
    effects (with their plant parameters), faults (magnitude, onset, end, events), wear."""
    spec, plan = sim.spec, sim.plan
    effects = []
    for name, magnitude in spec.effects:
        effects.append(
            {
                "name": name,
                "magnitude": float(magnitude),
                "parameters": E.effect(name).values(magnitude),
                "start_s": 0.0,
                "end_s": float(sim.time_s[-1]),
            }
        )
    wear = None
    if spec.wear is not None:
        wear = {
            "state": float(spec.wear),
            "valve_a": float(RATE_A * spec.wear),
            "valve_b": float(RATE_B * spec.wear),
            "parameters": wear_values(spec.component, spec.wear),
        }
    return {
        "truth_version": TRUTH_VERSION,
        "weld_id": spec.weld_id,
        "case": spec.case,
        "index": spec.index,
        "component": spec.component,
        "machine_id": spec.machine_id,
        "entropy": list(spec.entropy),
        "phases": {k: [float(a), float(b)] for k, (a, b) in plan.phases().items()},
        "set_points": {k: float(v) for k, v in dataclasses.asdict(plan.set_points).items()},
        "burnoff_rate_m_s": float(plan.burnoff_rate_m_s),
        "friction_factors": plan.friction_factors,
        "machine": sim.spread.to_dict(),
        "plant_parameters": {n: float(sim.ep[i]) for i, n in enumerate(E.EP_NAMES)},
        "effects": effects,
        "faults": sim.fault_truth,
        "wear": wear,
        "moved_parameters": dict(spec.moved),
        "observed": observed(sim),
    }


def generate_weld(
    spec: WeldSpec, machine: Machine, substeps: int | None = None
) -> tuple[Weld, dict[str, Any]]:
    """The recorded weld of ``spec`` (contract channels, noise, quantisation) and its truth."""
    sim = simulate(spec, machine, substeps)
    noise_rng = spec.streams()[2]
    recorded = record(sim.clean, machine, sim.spread.calibration, noise_rng)
    channels = {k: recorded[k] for k in REQUIRED_CHANNELS}
    for k in ("upset_m", "supply_pressure_pa", "control_mode", "valve_a_temp_c", "valve_b_temp_c"):
        channels[k] = recorded[k]
    md = metadata(spec, machine, sim.plan)
    weld = Weld(sim.time_s, channels, md, float(machine.sensors.record_rate), source="synth")
    return weld, truth(sim)
