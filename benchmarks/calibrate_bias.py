"""Where the calibration objective's minimum in the bulk modulus (or the position-feedback
gain) sits at the true values.

    python benchmarks/calibrate_bias.py --archive DIR    # a moved-plant archive
    python benchmarks/calibrate_bias.py --archive DIR --gain

On a ``moved-plant`` archive (``benchmarks/calibrate.py`` writes one), every weld is run at
the plant's true values with its own weld and guide friction (truth/WELD.json) and the
bulk modulus scaled by each factor of :data:`FACTORS`; the sum over the welds of the
calibration's objective (:func:`lfwbatch.calibrate.residual.residual_vector`) is printed
for three versions of the recordings:

1. as they are;
2. with the plant's sensor calibration (gain and offset of each recorded model output,
   truth/WELD.json) undone, so that only the plant's dynamics differ from the model's;
3. as 2, and each command divided by (1 + the plant's position-feedback gain), which
   undoes the feedback calibration the model has no entry for (the controller reads the
   cage a little off, so the cage moves that much more or less than commanded).

A minimum off 1 in 2 and at 1 in 3 makes the fit's bulk-modulus offset that gain's doing,
not the optimiser's (docs/calibrate.md, "Where and why the targets are missed").

With ``--gain`` the scan is over the model's position-feedback gain
(``terms.sensor-gain.position_gain``, :data:`GAINS`) instead, the bulk modulus true, in
versions 1 and 2 (version 3 would count the gain twice): where the recordings put the gain
when the model has it, and how far the recorded channels' calibration moves that.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path

import numpy as np

from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.calibrate.evaluate import model_at, prepared
from lfwbatch.calibrate.residual import plan_residuals, residual_vector
from lfwbatch.machine import load_machine
from lfwbatch.synth.moved import sheet_value

FACTORS = (0.994, 0.998, 1.0, 1.002, 1.0035, 1.005, 1.008)
KEY = "fluid.bulk_modulus"
GAINS = (-1.2e-3, -7.9e-4, -4e-4, 0.0, 4e-4)
GAIN = "terms.sensor-gain.position_gain"
#: truth/WELD.json friction factors and the sheet keys they scale.
FRICTION = {"mu_max": "weld.mu_max", "mu_v0": "weld.v0", "mu_falling": "weld.falling_slope",
            "mu_floor": "weld.mu_floor", "fric_c_n": "mechanics.friction_constant"}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--archive", type=Path, required=True)
    ap.add_argument("--gain", action="store_true", help="scan the position-feedback gain")
    args = ap.parse_args()
    folder = args.archive
    case = json.loads((folder / "truth" / "case.json").read_text())
    truth = {k: v["true"] for k, v in case["moved_parameters"].items()}
    machine, options = load_machine(), SimulateOptions()
    print(f"archive {folder}: {len(case['welds'])} welds; load average "
          + ", ".join(f"{x:.2f}" for x in os.getloadavg()))  # fmt: skip
    area = machine.resonator.piston_area
    runs = []
    for w in case["welds"]:
        own = json.loads((folder / "truth" / f"{w['weld_id']}.json").read_text())
        values = dict(truth)
        for factor, key in FRICTION.items():
            base = truth.get(key, sheet_value(machine, key))
            values[key] = base * own["friction_factors"][factor]
        prep = prepared(str(folder / w["file"]), options)
        weld = prep.weld
        channels = dict(weld.channels)
        for name, cal in own["machine"]["sensor_calibration"].items():
            if name in prep.plan.signals:
                channels[name] = (weld[name] - cal["offset"]) / (1.0 + cal["gain"])
        channels["resonator_load_n"] = area * (
            channels["resonator_p1_pa"] - channels["resonator_p2_pa"]
        )
        exact = dataclasses.replace(weld, channels=channels)
        gain = own["machine"]["plant_parameters"]["position_gain"]
        command = {**channels, "command_position_m": weld["command_position_m"] / (1.0 + gain)}
        plan = plan_residuals(exact, prep.phases, machine)  # the undone recordings' scales
        versions = (
            (weld, prep.plan),
            (exact, plan),
            (dataclasses.replace(weld, channels=command), plan),
        )
        runs.append((prep, values, versions))
    print(f"position-feedback gain of the plant: {gain:+.3e}")
    if args.gain:
        print(f"{GAIN}   objective: 1. as recorded   2. sensor calibration undone")
        scan = [(f"{g:+.2e}", {GAIN: g}, 2) for g in GAINS]
    else:
        print(f"{KEY} x   objective: 1. as recorded   2. sensor calibration undone   3. and "
              "the command")  # fmt: skip
        scan = [(f"{f:10.4f}", {KEY: truth[KEY] * f}, 3) for f in FACTORS]
    for label, change, n_versions in scan:
        sums = np.zeros(n_versions)
        for prep, values, versions in runs:
            v = {**values, **change}
            for i, (recorded, plan) in enumerate(versions[:n_versions]):
                run = model_at(recorded, machine, v, options, prep.forging_start_s)
                r = residual_vector(plan, run.channels)
                sums[i] += float(r @ r)
        print(f"{label}   " + "   ".join(f"{x:.6e}" for x in sums), flush=True)


if __name__ == "__main__":
    main()
