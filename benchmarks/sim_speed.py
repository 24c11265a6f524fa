"""Speed of the simulation core against solve_ivp, measured in one run (issue 3, item 7).

    python benchmarks/sim_speed.py            # about 2-3 minutes on one core

(a) weld-seconds per wall-second of the compiled runner on a full nominal blisk-a weld
    (component recipe, outputs at the archive's 2048 Hz), after the compilation warm-up,
    whose time is printed too; best of several runs (the machine may be shared);
(b) the fastest solve_ivp configuration (LSODA, BDF, Radau; rtol swept with atol scaled
    alike) whose outputs are at least as accurate as (a)'s over a short window, with the
    model's own functions run as pure Python (a subprocess with NUMBA_DISABLE_JIT=1, so the
    right-hand side is the same equations), scaled to weld-seconds per wall-second;
(c) (a)'s accuracy over that window (contact and ramp up) against Radau at rtol 1e-9:
    the worst channel's RMS error as a share of its standard deviation;
(d) the marginal cost of one more weld through ``simulate_file`` (read, simulate, write)
    on a synthetic weld file of the model's own outputs;
(e) the model as a value (issue 10): (a) on another tree's code in a subprocess, side by
    side (``--base DIR``, e.g. ``git worktree add /tmp/base e854532``); (a) with one physics
    term added (``spool-lap`` at 0.5 % overlap: the term's cost as a share of the core's);
    ``Model.with_params`` + a trace-driven simulation of the 6 s weld, warm (no recompile).

    python benchmarks/sim_speed.py --base /tmp/base --model-only   # (a) and (e), 2-4 min
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from lfwbatch.machine import load_machine  # noqa: E402
from lfwbatch.sim import params as P  # noqa: E402
from lfwbatch.sim.inputs import SetPoints  # noqa: E402
from lfwbatch.sim.model import OUTPUTS, THESIS_MODEL  # noqa: E402
from lfwbatch.sim.reference import reference_run  # noqa: E402
from lfwbatch.sim.run import DEFAULT_SUBSTEPS, run_inputs, setpoint_inputs  # noqa: E402
from lfwbatch.sim.value import load_model  # noqa: E402

COMPONENT = "blisk-a"
RATE_HZ = 2048.0  # the archive's sample rate (contract)
WINDOW_S = 0.1  # (b), (c): contact 0.03 s, then 0.07 s of ramp up
CONTACT_S = 0.03
METHODS = ("LSODA", "BDF", "Radau")
RTOLS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
BASELINE_BUDGET_S = 100.0  # wall time allowed for the whole solve_ivp sweep
TARGETS = {"core_x": 200.0, "ratio": 1000.0, "accuracy": 5e-3, "end_to_end_x": 100.0,
           "term_cost": 0.20, "with_params_s": 0.5}  # fmt: skip


def recipe(machine, contact_s: float | None = None) -> SetPoints:
    """The component's nominal weld cycle (full durations; optionally a shorter contact)."""
    c = machine.component(COMPONENT)
    return SetPoints(
        c.frequency_hz, c.amplitude_m, c.contact_s if contact_s is None else contact_s,
        c.ramp_up_s, c.conditioning_s + c.burnoff_s, c.ramp_down_s, c.forging_s,
        c.seating_force_n, c.friction_force_n, c.forge_force_n, machine.forge.response_time_constant,
    )  # fmt: skip


def parameters(machine) -> np.ndarray:
    c = machine.component(COMPONENT)
    return P.pack(machine, c, c.amplitude_m, c.frequency_hz, c.forge_force_n)


def grid(duration_s: float) -> np.ndarray:
    return np.arange(int(round(duration_s * RATE_HZ))) / RATE_HZ


def worst_error(out: np.ndarray, ref: np.ndarray) -> tuple[float, str]:
    """Worst channel's RMS error as a share of its standard deviation, and that channel."""
    errs = np.sqrt(np.mean((out - ref) ** 2, axis=0)) / np.std(ref, axis=0)
    i = int(np.argmax(errs))
    return float(errs[i]), OUTPUTS[i]


def rows(result) -> np.ndarray:
    return np.column_stack([result.channels[name] for name in OUTPUTS])


def core_speed(machine, repeats: int = 7, model=None) -> dict:
    """(a): the full nominal weld, first run (compile) then ``repeats`` timed runs; with
    ``model`` (a :class:`lfwbatch.sim.value.Model`) its composition and parameters."""
    sp = recipe(machine)
    t = grid(sp.duration_s)
    comp, p = THESIS_MODEL, parameters(machine)
    if model is not None:
        c = machine.component(COMPONENT)
        comp = model.composition
        p = model.vector(c, c.amplitude_m, c.frequency_hz, c.forge_force_n)
    t0 = time.perf_counter()
    inputs = setpoint_inputs(sp, machine, t)
    prep_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = run_inputs(comp, p, np.zeros(0), inputs, t)
    warmup = time.perf_counter() - t0
    if not res.ok:
        raise SystemExit(f"nominal weld failed: {res.reason}")
    walls, cpus, preps = [], [], [prep_first]
    for _ in range(repeats):
        t0 = time.perf_counter()
        inputs = setpoint_inputs(sp, machine, t)
        t1, c1 = time.perf_counter(), time.process_time()
        run_inputs(comp, p, np.zeros(0), inputs, t)
        walls.append(time.perf_counter() - t1)
        cpus.append(time.process_time() - c1)
        preps.append(t1 - t0)
    n_samples = len(inputs.command_m)
    return {
        "duration_s": sp.duration_s, "warmup_s": warmup, "best_s": min(walls),
        "median_s": float(np.median(walls)), "prep_s": min(preps),
        "x": sp.duration_s / min(walls), "x_median": sp.duration_s / float(np.median(walls)),
        "us_per_sample": min(walls) / n_samples * 1e6, "samples": n_samples,
        "cpu_x": sp.duration_s / min(cpus),
    }  # fmt: skip


def window_inputs(machine):
    t = grid(WINDOW_S)
    return t, setpoint_inputs(recipe(machine, CONTACT_S), machine, t)


def baseline_worker(args: argparse.Namespace) -> None:
    """(b), in a subprocess with NUMBA_DISABLE_JIT=1: sweep solve_ivp configurations, each
    method from loose to tight rtol until one reaches ``--target``; one JSON line each."""
    machine = load_machine()
    p = parameters(machine)
    _, inputs = window_inputs(machine)
    ref = np.load(args.reference)
    start = time.perf_counter()
    for method in METHODS:
        for rtol in RTOLS:
            if time.perf_counter() - start > BASELINE_BUDGET_S:
                print(json.dumps({"method": method, "rtol": rtol, "skipped": True}), flush=True)
                break
            t0 = time.perf_counter()
            out = reference_run(THESIS_MODEL, p, np.zeros(0), inputs, method, rtol, rtol)
            wall = time.perf_counter() - t0
            err, channel = worst_error(out, ref)
            line = {
                "method": method,
                "rtol": rtol,
                "wall_s": wall,
                "error": err,
                "channel": channel,
            }
            print(json.dumps(line), flush=True)
            if err <= args.target:
                break


def baseline(reference: np.ndarray, target: float) -> list[dict]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "reference.npy"
        np.save(path, reference)
        env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
        cmd = [sys.executable, __file__, "--baseline-worker", str(path), "--target", repr(target)]
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        raise SystemExit(f"baseline worker failed:\n{done.stderr}")
    return [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]


def end_to_end(machine, repeats: int = 4) -> dict | None:
    """(d): simulate_file on a weld file of the model's own outputs (read, simulate, write)."""
    try:
        from lfwbatch.batch.simulate import SimulateOptions, simulate_file
        from lfwbatch.channels import REQUIRED_CHANNELS
        from lfwbatch.io.recording import write_weld
        from lfwbatch.io.weld import Weld
    except ImportError:
        return None
    sp = recipe(machine)
    t = grid(sp.duration_s)
    res = run_inputs(
        THESIS_MODEL, parameters(machine), np.zeros(0), setpoint_inputs(sp, machine, t), t
    )
    channels = {k: res.channels[k] for k in REQUIRED_CHANNELS}
    channels["control_mode"] = (t >= sp.boundaries()["forging"]).astype(float)
    c = machine.component(COMPONENT)
    meta = {
        "schema_version": 1, "weld_id": "BENCH_0001", "component": COMPONENT,
        "machine_id": "LF60-BENCH", "started_at": "2026-12-01T08:00:00+00:00",
        "frequency_hz": c.frequency_hz, "amplitude_m": c.amplitude_m, "sample_rate_hz": RATE_HZ,
    }  # fmt: skip
    walls, sims = [], []
    with tempfile.TemporaryDirectory() as tmp:
        path = write_weld(Weld(t, channels, meta, RATE_HZ), Path(tmp) / "bench.parquet")
        options = SimulateOptions(reuse=False)
        for i in range(repeats + 1):
            t0 = time.perf_counter()
            row = simulate_file(str(path), str(Path(tmp) / "out"), options)
            wall = time.perf_counter() - t0
            if row["status"] != "ok":
                raise SystemExit(f"simulate_file: {row['status']} {row['reason']}")
            if i:  # the first one loads the sheet and compiles what the pipeline adds
                walls.append(wall)
                sims.append(row["sim_wall_s"])
    return {"best_s": min(walls), "x": sp.duration_s / min(walls), "sim_s": min(sims)}


BASE_CORE = """
import json, sys, time
sys.path.insert(0, {root!r})
import numpy as np
from lfwbatch.machine import load_machine
from lfwbatch.sim import params as P
from lfwbatch.sim.inputs import SetPoints
from lfwbatch.sim.model import THESIS_MODEL
from lfwbatch.sim.run import run_inputs, setpoint_inputs
m = load_machine()
c = m.component({component!r})
sp = SetPoints(c.frequency_hz, c.amplitude_m, c.contact_s, c.ramp_up_s,
               c.conditioning_s + c.burnoff_s, c.ramp_down_s, c.forging_s, c.seating_force_n,
               c.friction_force_n, c.forge_force_n, m.forge.response_time_constant)
t = np.arange(int(round(sp.duration_s * {rate!r}))) / {rate!r}
p = P.pack(m, c, c.amplitude_m, c.frequency_hz, c.forge_force_n)
inputs = setpoint_inputs(sp, m, t)
run_inputs(THESIS_MODEL, p, np.zeros(0), inputs, t)
walls, cpus = [], []
for _ in range({repeats}):
    t1, c1 = time.perf_counter(), time.process_time()
    run_inputs(THESIS_MODEL, p, np.zeros(0), inputs, t)
    walls.append(time.perf_counter() - t1)
    cpus.append(time.process_time() - c1)
print(json.dumps({{"x": sp.duration_s / min(walls), "cpu_x": sp.duration_s / min(cpus)}}))
"""


def base_core(root: str, repeats: int = 15) -> dict:
    """(e): (a)'s weld on the code of the tree ``root`` (through the API it has had since
    before the model became a value), in a subprocess that imports only that tree."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "NUMBA_CACHE_DIR")}
    env["PYTHONPATH"] = root
    code = BASE_CORE.format(
        root=str(Path(root).resolve()), component=COMPONENT, rate=RATE_HZ, repeats=repeats
    )
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=1200,
        cwd=root,
    )  # fmt: skip
    if done.returncode != 0:
        raise SystemExit(f"base tree {root} failed:\n{done.stderr}")
    return json.loads(done.stdout.splitlines()[-1])


def with_params_speed(machine, repeats: int = 7) -> dict:
    """(e): ``Model.with_params`` (valve B's 4th-stage flow constant, a new value each time)
    then a trace-driven simulation of the 6 s weld (a recording of the model's outputs),
    after a warm-up run; best and worst of ``repeats``."""
    from lfwbatch.channels import REQUIRED_CHANNELS
    from lfwbatch.io.weld import Weld
    from lfwbatch.sim.run import simulate_weld

    model = load_model()
    sp = recipe(machine)
    t = grid(sp.duration_s)
    res = run_inputs(
        THESIS_MODEL, parameters(machine), np.zeros(0), setpoint_inputs(sp, machine, t), t
    )
    channels = {k: res.channels[k] for k in REQUIRED_CHANNELS}
    channels["control_mode"] = (t >= sp.boundaries()["forging"]).astype(float)
    meta = {"weld_id": "BENCH_0002", "component": COMPONENT, "sample_rate_hz": RATE_HZ}
    weld = Weld(t, channels, meta, RATE_HZ)
    kv = model.value("fourth_stage.flow_constant")
    simulate_weld(weld, model.with_params({"fourth_stage.valve_b.flow_constant": kv}))
    walls = []
    for i in range(repeats):
        t0 = time.perf_counter()
        trial = model.with_params({"fourth_stage.valve_b.flow_constant": kv * (1.0 + 0.01 * i)})
        out = simulate_weld(weld, trial)
        walls.append(time.perf_counter() - t0)
        if not out.ok:
            raise SystemExit(f"with_params run failed: {out.reason}")
    return {"best_s": min(walls), "worst_s": max(walls), "duration_s": sp.duration_s}


def model_figures(machine, base: str | None) -> list[tuple[str, str, str]]:
    """(e)'s rows. Speeds are best of 15 in weld-seconds per CPU-second of the process
    (``time.process_time``), so that other work on a shared machine does not enter them;
    this tree and the base are measured alternately, twice each."""
    rows = []
    ours = [core_speed(machine, 15)]
    if base:
        theirs = [base_core(base)]
        ours.append(core_speed(machine, 15))
        theirs.append(base_core(base))
        mine, other = max(o["cpu_x"] for o in ours), max(b["cpu_x"] for b in theirs)
        rows.append(
            ("(e) core, this tree vs base", f"{mine:.0f}x vs {other:.0f}x per CPU-second "
             f"({mine / other - 1:+.1%}; wall: {max(o['x'] for o in ours):.0f}x vs "
             f"{max(b['x'] for b in theirs):.0f}x; base {base})", "no slower")
        )  # fmt: skip
    core = max(o["cpu_x"] for o in ours)
    lap = load_model().with_params({"fourth_stage.overlap": 0.5})
    termed = max(core_speed(machine, 15, model=lap)["cpu_x"] for _ in range(2))
    rows.append(
        ("(e) one term added (spool-lap)", f"{termed:.0f}x vs {core:.0f}x per CPU-second: "
         f"costs {1 - termed / core:.1%} of the core's speed", f"<= {TARGETS['term_cost']:.0%}")
    )  # fmt: skip
    w = with_params_speed(machine)
    rows.append(
        ("(e) with_params + simulate, 6 s", f"{w['best_s'] * 1e3:.0f} ms best, "
         f"{w['worst_s'] * 1e3:.0f} ms worst wall ({w['duration_s']:.1f} s weld, warm)",
         f"< {TARGETS['with_params_s']:g} s")
    )  # fmt: skip
    return rows


def print_table(table: list[tuple[str, str, str]]) -> None:
    width = max(len(r[0]) for r in table)
    print()
    print(f"{'figure':{width}s}  {'measured':70s}  target")
    for name, value, target in table:
        print(f"{name:{width}s}  {value:70s}  {target}")


def main(base: str | None = None, model_only: bool = False) -> None:
    t_start = time.perf_counter()
    machine = load_machine()
    print(
        f"sim_speed: {COMPONENT}, substeps {DEFAULT_SUBSTEPS}, outputs at {RATE_HZ:g} Hz",
        flush=True,
    )
    if model_only:
        print_table(model_figures(machine, base))
        print(f"\ntotal benchmark time {time.perf_counter() - t_start:.0f} s")
        return
    a = core_speed(machine)
    print(f"(a) done: {a['x']:.0f}x", flush=True)

    t, inputs = window_inputs(machine)
    p = parameters(machine)
    t0 = time.perf_counter()
    ref = reference_run(THESIS_MODEL, p, np.zeros(0), inputs, "Radau", 1e-9)
    ref_wall = time.perf_counter() - t0
    fast = rows(run_inputs(THESIS_MODEL, p, np.zeros(0), inputs, t))
    err, channel = worst_error(fast, ref)
    print(f"(c) done: {err:.2g} ({channel}); reference took {ref_wall:.0f} s", flush=True)

    tried = baseline(ref, err)
    passing = [r for r in tried if not r.get("skipped") and r["error"] <= err]
    best = min(passing, key=lambda r: r["wall_s"]) if passing else None
    print("(b) solve_ivp, pure-Python right-hand side, over the window:")
    for r in tried:
        if r.get("skipped"):
            print(f"    {r['method']:6s} rtol {r['rtol']:.0e}: skipped (time budget)")
            continue
        mark = "reaches (a)" if r["error"] <= err else ""
        print(
            f"    {r['method']:6s} rtol {r['rtol']:.0e}: {WINDOW_S / r['wall_s']:8.4f}x real time, "
            f"error {r['error']:.2g} ({r['channel']}) {mark}"
        )
    d = end_to_end(machine)

    ratio = a["x"] / (WINDOW_S / best["wall_s"]) if best else float("nan")
    b_x = WINDOW_S / best["wall_s"] if best else float("nan")
    b_name = f"{best['method']} rtol {best['rtol']:.0e}" if best else "none reached (a)"
    table = [
        ("(a) core, full weld", f"{a['x']:.0f}x real time ({a['duration_s']:.1f} s in "
         f"{a['best_s'] * 1e3:.1f} ms, {a['us_per_sample']:.2f} us/sample; median "
         f"{a['x_median']:.0f}x)", f">= {TARGETS['core_x']:.0f}x"),
        ("(a) warm-up (first run)", f"{a['warmup_s']:.1f} s (numba disk caches as found)", ""),
        ("(a) input profiles", f"{a['prep_s'] * 1e3:.1f} ms per weld", ""),
        ("(b) fastest solve_ivp", f"{b_x:.4f}x real time ({b_name})", ""),
        ("(a)/(b)", f"{ratio:.0f}x", f">= {TARGETS['ratio']:.0f}x"),
        ("(c) accuracy of (a)", f"{err:.2g} of std ({channel}), {WINDOW_S:g} s window vs "
         "Radau rtol 1e-9", f"<= {TARGETS['accuracy']:g}"),
    ]  # fmt: skip
    if d is not None:
        table.append(
            ("(d) end to end, one more weld", f"{d['x']:.0f}x real time ({d['best_s'] * 1e3:.0f} ms, "
             f"simulation {d['sim_s'] * 1e3:.0f} ms)", f">= {TARGETS['end_to_end_x']:.0f}x")
        )  # fmt: skip
    table += model_figures(machine, base)
    print_table(table)
    print(f"\ntotal benchmark time {time.perf_counter() - t_start:.0f} s")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-worker", dest="reference", help=argparse.SUPPRESS)
    parser.add_argument("--target", type=float, default=5e-3, help=argparse.SUPPRESS)
    parser.add_argument("--base", help="another tree's root: time its core beside this one")
    parser.add_argument("--model-only", action="store_true", help="only (a) and (e)")
    cli = parser.parse_args()
    if cli.reference:
        baseline_worker(cli)
    else:
        main(cli.base, cli.model_only)
