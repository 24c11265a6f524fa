"""The signature each physics term leaves: where its change of the outputs sits.

    python benchmarks/term_signatures.py          # about a minute once compiled

Each term of :mod:`lfwbatch.sim.terms` is set to the size of the synthetic plant's matching
effect (``lfwbatch/synth/effects.py``; synthetic-plant values, not a real machine's) and run
on a short blisk-a recipe beside the thesis model. The difference of every output channel
is split by phase (contact, ramp up, hold, ramp down, forging) and by kind: a constant
offset, the part at the weld frequency (the fundamental) and the rest (harmonics and high
band), each as energy normalised by the channel's variance in the thesis run. Printed per
term: its three largest (signal, phase, kind) cells with their share of the term's total.
"""

from __future__ import annotations

import numpy as np

from lfwbatch.cli.output import print_table
from lfwbatch.machine import load_machine
from lfwbatch.sim.inputs import SetPoints
from lfwbatch.sim.model import OUTPUTS
from lfwbatch.sim.run import run_inputs, setpoint_inputs
from lfwbatch.sim.value import load_model

RATE_HZ = 2048.0
#: Each term's parameters at the synthetic plant's effect size (SI).
SIZES = {
    "seal-friction": {"terms.seal-friction.coulomb_n": 4.5e3,
                      "terms.seal-friction.viscous_n_s_m": 3.0e3},
    "sensor-offset": {"terms.sensor-offset.resonator_x1_m": 1.2e-4,
                      "terms.sensor-offset.resonator_x2_m": -0.8e-4},
    "actuator-leakage": {"actuator.cross_port_bleed": 4.0e-7},
    "resonator-piston-friction": {"terms.resonator-piston-friction.nitrogen_coulomb_n": 800.0,
                                  "terms.resonator-piston-friction.piston_coulomb_n": 1.0e3},
    "weld-friction-hysteresis": {"terms.weld-friction-hysteresis.lag_s": 2.5e-4},
    "spool-friction": {"third_stage.viscous_friction": 60.0,
                       "fourth_stage.viscous_friction": 3.0e3},
    "pressure-sensor-lag": {"terms.pressure-sensor-lag.tau_s": 2.5e-4},
    "structural-compliance": {"terms.structural-compliance.compliance_m_n": 2.5e-10},
    "spool-lap": {"fourth_stage.overlap": 0.15},
    "valve-hysteresis": {"third_stage.hysteresis": 0.4},
    "flow-force": {"fourth_stage.flow_force_per_land_1": 4.0e-4,
                   "fourth_stage.flow_force_per_land_2": 4.0e-4},
    "supply-drop": {"supply.supply_pressure_drop": 15e5},
}  # fmt: skip


def recipe(machine) -> SetPoints:
    c = machine.component("blisk-a")
    return SetPoints(
        c.frequency_hz, c.amplitude_m, 0.1, c.ramp_up_s, 0.4, c.ramp_down_s, 0.3,
        c.seating_force_n, c.friction_force_n, c.forge_force_n, machine.forge.response_time_constant,
    )  # fmt: skip


def run(model, sp, machine, t):
    c = machine.component("blisk-a")
    p = model.vector(c, c.amplitude_m, c.frequency_hz, c.forge_force_n)
    result = run_inputs(model.composition, p, np.zeros(0), setpoint_inputs(sp, machine, t), t)
    assert result.ok, result.reason
    return result


def cells(diff, base, t, sp) -> dict[tuple[str, str, str], float]:
    """Energy of ``diff`` per (signal, phase, kind), normalised by each signal's variance."""
    b = sp.boundaries()
    edges = [0.0, b["ramp_up"], b["hold"], b["ramp_down"], b["forging"], t[-1] + 1.0]
    phases = ("contact", "ramp_up", "hold", "ramp_down", "forging")
    w = 2 * np.pi * sp.frequency_hz
    out = {}
    for name in OUTPUTS:
        var = float(np.var(base[name])) or 1.0
        for phase, lo, hi in zip(phases, edges[:-1], edges[1:], strict=True):
            k = (t >= lo) & (t < hi)
            d = diff[name][k]
            tk = t[k]
            basis = np.column_stack([np.ones_like(tk), np.sin(w * tk), np.cos(w * tk)])
            coef, *_ = np.linalg.lstsq(basis, d, rcond=None)
            offset = basis[:, :1] @ coef[:1]
            fundamental = basis[:, 1:] @ coef[1:]
            rest = d - offset - fundamental
            for kind, part in (("offset", offset), ("fundamental", fundamental), ("rest", rest)):
                out[name, phase, kind] = float(np.sum(part**2)) / var / len(t)
    return out


def main() -> None:
    machine = load_machine()
    sp = recipe(machine)
    t = np.arange(int(sp.duration_s * RATE_HZ)) / RATE_HZ
    base_model = load_model()
    base = run(base_model, sp, machine, t).channels
    rows = []
    for term_id, values in SIZES.items():
        got = run(base_model.with_params(values), sp, machine, t).channels
        diff = {n: got[n] - base[n] for n in OUTPUTS}
        energy = cells(diff, base, t, sp)
        total = sum(energy.values()) or 1.0
        top = sorted(energy, key=energy.get, reverse=True)[:3]
        rows.append((term_id, "; ".join(f"{s} {ph} {k} {energy[s, ph, k] / total:.0%}"
                                        for s, ph, k in top), f"{total:.2e}"))  # fmt: skip
    print("signatures at the synthetic plant's effect sizes (blisk-a, short recipe)")
    print_table(["term", "largest cells (signal phase kind share)", "energy / var"], rows)


if __name__ == "__main__":
    main()
