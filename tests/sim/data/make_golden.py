"""Record the thesis model's output for one synthetic weld as the packaged-sheet baseline.

    python tests/sim/data/make_golden.py      # writes tests/sim/data/golden_blisk_a.json

Run once on the code before the model became a value (commit e854532, where the two runs
were ``run_inputs(THESIS_MODEL, P.pack(...), ...)`` and ``simulate_weld(weld, machine)``;
the same runs are spelt with the model value below); tests/sim/test_golden.py checks that
the packaged sheet still gives these outputs bit for bit (sha256 of every channel's float64 bytes, plus a few
samples per channel so a failure shows how far off it is). Two runs: set-point driven
(the synthetic plant's path) and trace driven (``lfwbatch simulate``'s path, on a
recording made of the first run's outputs).

The trace run was re-recorded on 2026-12-17, when the command's natural cubic spline moved
from ``scipy.interpolate.CubicSpline`` to :mod:`lfwbatch.dsp.spline` (to keep scipy's import
off the diagnosis path): side by side, every output channel moved by at most 1.3e-14 of its
largest value (rounding); the set-point run, which uses no spline, is unchanged.

Both runs were re-recorded on 2026-12-25, when the nitrogen pressures became states
integrated from eq (42)'s time derivative instead of eq (42) evaluated at every right-hand
side (:mod:`lfwbatch.sim.resonator`): side by side, every output channel of both runs moved
by at most 5.4e-6 of its standard deviation (the resonator pressures; the spools and the
position by under 2e-8), against the runner's 5e-3 tolerance to a Radau reference
(tests/sim/test_reference.py); tests/sim/test_physics.py checks the invariant itself.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from lfwbatch.channels import REQUIRED_CHANNELS
from lfwbatch.io.weld import Weld
from lfwbatch.sim.inputs import SetPoints
from lfwbatch.sim.run import run_inputs, setpoint_inputs, simulate_weld
from lfwbatch.sim.value import load_model

RATE_HZ = 2048.0
OUT = Path(__file__).with_name("golden_blisk_a.json")


def recipe(machine) -> SetPoints:
    """blisk-a with a short contact, hold and forging (1.45 s)."""
    c = machine.component("blisk-a")
    return SetPoints(
        c.frequency_hz, c.amplitude_m, 0.05, c.ramp_up_s, 0.5, c.ramp_down_s, 0.4,
        c.seating_force_n, c.friction_force_n, c.forge_force_n, machine.forge.response_time_constant,
    )  # fmt: skip


def recording(machine, t: np.ndarray, channels: dict[str, np.ndarray], forging_s: float) -> Weld:
    """A contract weld made of the model's own outputs (what the trace-driven run reads)."""
    rec = {k: np.asarray(channels[k], dtype=np.float64) for k in REQUIRED_CHANNELS}
    rec["control_mode"] = (t >= forging_s).astype(np.float64)
    meta = {
        "schema_version": 1, "weld_id": "GOLDEN_0001", "component": "blisk-a",
        "machine_id": "LF60-G", "started_at": "2026-12-01T08:00:00+00:00",
        "frequency_hz": 50.0, "amplitude_m": 1.5e-3, "sample_rate_hz": RATE_HZ,
    }  # fmt: skip
    return Weld(t, rec, meta, RATE_HZ)


def digest(channels: dict[str, np.ndarray]) -> dict[str, dict]:
    out = {}
    for name in sorted(channels):
        v = np.ascontiguousarray(channels[name], dtype=np.float64)
        out[name] = {
            "sha256": hashlib.sha256(v.tobytes()).hexdigest(),
            "samples": [float(v[i]) for i in range(0, len(v), len(v) // 8)],
        }
    return out


def runs() -> dict[str, dict[str, dict]]:
    """Digests of the two runs with the packaged sheet."""
    model = load_model()
    m = model.machine
    c = m.component("blisk-a")
    sp = recipe(m)
    t = np.arange(int(sp.duration_s * RATE_HZ)) / RATE_HZ
    p = model.vector(c, c.amplitude_m, c.frequency_hz, c.forge_force_n)
    setpoint = run_inputs(model.composition, p, np.zeros(0), setpoint_inputs(sp, m, t), t)
    assert setpoint.ok, setpoint.reason
    weld = recording(m, t, setpoint.channels, sp.boundaries()["forging"])
    trace = simulate_weld(weld, model)
    assert trace.ok, trace.reason
    return {"setpoint": digest(setpoint.channels), "trace": digest(trace.channels)}


def main() -> None:
    OUT.write_text(json.dumps(runs(), indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
