"""The nightly run over a synthetic archive: from scratch, then incrementally (issue 14).

Targets: from scratch >= 1,000 welds of 6 s per minute on this 2-core machine (simulation,
validation, diagnosis, writing); peak memory <= 1.5 GB, independent of the archive's size;
an incremental night with no new welds in under 5 s for a 10,000-file archive.

Makes (once, kept in --out) a fault-free archive of N blisk-a welds plus a limits database
from 10 more, then runs `lfwbatch nightly` as fresh processes, side by side in one run:
(a) from scratch on N welds, (b) with 20 new welds, (c) with none, (d) with none on an
archive of 10,000 files (the N welds plus copies under other names: every file is in the
ledger, so (d) measures the fast path of listing and the ledger, not processing), and
(e) the prediction and the morning page over 20 times (a)'s results (every result file
linked 20 times under other names), first from the part files (writing the partitions'
caches), then from the caches after 20 new welds' parts in one partition;
peak memory (max RSS of the run's processes) of (a) at N/2 and N welds, and the host's speed
before and after (the simulation alone, 20 welds in one process). Then (a)'s CPU
seconds per weld by stage, from the workers' lines in the state folder's nightly.log, and
what the rest of the run's CPU went to (start-up, scheduling, ledger, prediction, page).
The trees are compiled to bytecode first, as an install is (:func:`compile_bytecode`).

    python benchmarks/nightly.py [--n 500] [--jobs 2] [--out DIR] [--repeat 3]

(a) runs ``--repeat`` times, from scratch each, one after the other; the best of them is
the machine's speed (the host is shared: other work only ever slows a run, by up to a fifth
within minutes), printed with the median and the slowest. The CPU per stage is the best
run's.

With ``--base TREE`` (another checkout, e.g. ``git worktree add /tmp/base REV``) it runs
only (a) from scratch on the N welds, this tree and TREE alternately, ``--rounds`` times
each (2), and prints both trees' wall times and welds per minute, and their CPU seconds
per weld by stage side by side (the best of the rounds per stage), so that a change is
compared at one load.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "lfwbatch.cli"]


def cli(*args: str, tree: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], check=True, capture_output=True, text=True, cwd=tree)


def compile_bytecode(tree: Path) -> None:
    """Compile ``tree``'s package to bytecode, as installing it does (``pip install``
    writes the ``.pyc`` files): with PYTHONDONTWRITEBYTECODE set (this machine sets it) a
    checkout that was never compiled compiles every module again in every process, 0.15 s
    of CPU each, which an installed package never pays."""
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree / "lfwbatch")],
                   check=True, capture_output=True)  # fmt: skip


def prepare(root: Path, n: int, jobs: int) -> tuple[Path, Path, Path]:
    """(archive of n welds, 20 more welds, limits database): the archives made once, the
    limits built again by every run (they must have been built with this tree's model)."""
    archive, extra, db = root / "archive", root / "extra", root / "limits"  # never changed
    if not (root / "ready").exists():
        shutil.rmtree(root / "synth", ignore_errors=True)
        for name, count, seed in (("archive", n, 101), ("extra", 20, 102), ("train", 10, 103)):
            cli("synth", str(root / "synth" / name), "--case", "nominal", "--n", str(count),
                "--seed", str(seed), "--component", "blisk-a", "--jobs", str(jobs))  # fmt: skip
        for name, dest in (("archive", archive), ("extra", extra)):
            shutil.rmtree(dest, ignore_errors=True)
            shutil.copytree(root / "synth" / name / "welds", dest)
        (root / "ready").write_text("")
    shutil.rmtree(db, ignore_errors=True)
    cli("limits", "build", str(root / "synth" / "train" / "welds"), "--out", str(db),
        "--jobs", str(jobs))  # fmt: skip
    return archive, extra, db


#: The simulation alone, in one fresh process of this tree: the host's speed at the time.
HOST_PROBE = """
import sys, time
from lfwbatch.api import simulate
from lfwbatch.batch.options import SimulateOptions
from lfwbatch.batch.simulate import model_for
from lfwbatch.io.recording import load_recording
welds = [load_recording(p).weld for p in sys.argv[1:]]
model = model_for(SimulateOptions())
simulate(welds[0], model)
t0 = time.process_time()
for w in welds:
    simulate(w, model)
print((time.process_time() - t0) / len(welds))
"""


def host_speed(archive: Path, n: int = 20) -> float:
    """CPU seconds [s] per weld of the simulation alone on ``n`` of the archive's welds:
    printed before and after the runs, so that runs at other hours can be set side by side
    (the shared host's speed moves by tens of percent within an hour)."""
    files = [str(p) for p in sorted(archive.glob("*.parquet"))[:n]]
    done = subprocess.run(
        [sys.executable, "-c", HOST_PROBE, *files], check=True, capture_output=True, text=True,
        cwd=ROOT,
    )  # fmt: skip
    return float(done.stdout.split()[-1])


#: The prediction and the morning page of a state folder, in one fresh process of this tree.
PAGE_PROBE = """
import sys, time
from lfwbatch.batch.options import SimulateOptions
from lfwbatch.nightly.run import update_prediction, write_morning_page
from lfwbatch.nightly.weld import NightlyOptions
t0 = time.perf_counter()
update_prediction(sys.argv[1], NightlyOptions(sys.argv[1], SimulateOptions()))
t1 = time.perf_counter()
write_morning_page(sys.argv[1])
print(t1 - t0, time.perf_counter() - t1)
"""


def page_times(state: Path) -> tuple[float, float]:
    """(prediction, morning page) wall seconds [s] of ``state`` in a fresh process."""
    done = subprocess.run(
        [sys.executable, "-c", PAGE_PROBE, str(state)], check=True, capture_output=True,
        text=True, cwd=ROOT,
    )  # fmt: skip
    prediction, page = (float(v) for v in done.stdout.split()[-2:])
    return prediction, page


def results_grown(state: Path, big: Path, copies: int) -> Path:
    """A copy of ``state`` (ledger, last run) whose every result file is there ``copies``
    times over, under other names: the results tables of ``copies`` times the welds."""
    shutil.rmtree(big, ignore_errors=True)
    big.mkdir()
    for name in ("ledger.parquet", "last_run.json"):
        shutil.copy2(state / name, big / name)
    for part in (state / "results").rglob("*.parquet"):
        dest = big / part.relative_to(state).parent
        dest.mkdir(parents=True, exist_ok=True)
        for k in range(copies):
            os.link(part, dest / f"{part.stem}-{k:02d}.parquet")
    return big


def night(
    archive: Path, state: Path, db: Path, jobs: int, tree: Path = ROOT
) -> tuple[float, float, float, dict]:
    """(wall [s], CPU [s], peak RSS [MiB] of the run's processes, --json) of one run of
    the checkout ``tree``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    args = ["nightly", str(archive), "--state", str(state), "--limits", str(db)]
    done = cli(*args, "--jobs", str(jobs), "--json", tree=tree)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return wall, cpu, after.ru_maxrss / 1024, json.loads(done.stdout.splitlines()[-1])


def out_welds(root: Path) -> int:
    """Welds with results in the benchmark's main state folder."""
    return sum(1 for _ in (root / "state" / "results" / "flow").rglob("*.parquet"))


def stages(log: Path) -> tuple[int, dict[str, float], int]:
    """(welds, CPU seconds per stage summed over them, welds with a fault report) of a state
    folder's nightly.log."""
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    total: dict[str, float] = {}
    for line in lines:
        for name, cpu in line.get("cpu_s", {}).items():
            total[name] = total.get(name, 0.0) + cpu
    reports = sum(1 for line in lines if "report" in line.get("cpu_s", {}))
    return len(lines), total, reports


def row(label: str, wall: float, cpu: float, welds: int, rss: float, target: str) -> None:
    rate = f"{60 * welds / wall:9.0f}" if welds else f"{'':9s}"
    print(f"{label:52s} {wall:8.1f} s {cpu:8.1f} s {rate} {rss:8.0f} {target:>22s}", flush=True)


def side_by_side(archive: Path, root: Path, jobs: int, base: Path, rounds: int = 2) -> None:
    """From scratch on ``archive`` with this tree and ``base`` alternately, ``rounds`` times
    each: the runs' wall times and welds per minute, and CPU seconds per weld by stage, the
    best of each tree's runs. Each tree diagnoses against limits it built itself (limits
    name the model version they were built with), after a night over the 20 extra welds
    (untimed: what the limits build left to compile is compiled there)."""
    best: dict[str, dict[str, float]] = {"this": {}, "base": {}}
    cpu: dict[str, list[float]] = {"this": [], "base": []}
    walls: dict[str, list[float]] = {"this": [], "base": []}
    trees = (("this", ROOT), ("base", base))
    dbs = {}
    for name, tree in trees:
        dbs[name] = root / f"limits-{name}"
        shutil.rmtree(dbs[name], ignore_errors=True)
        cli("limits", "build", str(root / "synth" / "train" / "welds"), "--out", str(dbs[name]),
            "--jobs", str(jobs), tree=tree)  # fmt: skip
        shutil.rmtree(root / f"state-{name}", ignore_errors=True)
        night(root / "extra", root / f"state-{name}", dbs[name], jobs, tree)
    for _ in range(rounds):
        for name, tree in trees:
            state = root / f"state-{name}"
            shutil.rmtree(state, ignore_errors=True)
            w, c, _, _ = night(archive, state, dbs[name], jobs, tree)
            welds, total, _ = stages(state / "nightly.log")
            cpu[name].append(c)
            walls[name].append(w)
            for stage, seconds in total.items():
                per = seconds / welds
                best[name][stage] = min(best[name].get(stage, per), per)
    print(f"from scratch, {welds} welds, this tree vs {base}, alternately, {rounds} times each; "
          f"load {os.getloadavg()[0]:.2f} after")  # fmt: skip
    for name in ("this", "base"):
        rates = ", ".join(f"{w:.1f} s ({60 * welds / w:.0f}/min)" for w in walls[name])
        print(f"    wall [s], {name}: {rates}")
    print(f"    best wall, this / base: {min(walls['this']) / min(walls['base']):.3f}")
    print(f"    {'stage':10s} {'this':>8s} {'base':>8s} {'this/base':>9s}   CPU per weld [s]")
    names = sorted(best["base"], key=lambda k: -best["base"][k])
    for stage in [*names, "all"]:
        mine = sum(best["this"].values()) if stage == "all" else best["this"].get(stage, 0.0)
        theirs = sum(best["base"].values()) if stage == "all" else best["base"][stage]
        print(f"    {stage:10s} {mine:8.3f} {theirs:8.3f} {mine / theirs:9.2f}")
    runs = {name: ", ".join(f"{c:.1f}" for c in values) for name, values in cpu.items()}
    print(f"    whole runs' CPU [s]: this {runs['this']}; base {runs['base']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500, help="welds in the archive")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="work folder (kept, reused)")
    ap.add_argument("--base", type=Path, default=None, help="checkout to compare side by side")
    ap.add_argument("--rounds", type=int, default=2, help="runs of each tree with --base")
    ap.add_argument("--repeat", type=int, default=3, help="runs of (a), from scratch each")
    args = ap.parse_args()
    if args.rounds < 1 or args.repeat < 1:
        ap.error("--rounds and --repeat must be 1 or more")
    root = args.out or Path(tempfile.mkdtemp(prefix="lfw-nightly-"))
    for tree in (ROOT, args.base) if args.base else (ROOT,):
        compile_bytecode(tree)
    archive, extra, db = prepare(root, args.n, args.jobs)
    print(f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f} before; {args.n} welds of 6 s")
    before = host_speed(archive)
    print(f"host speed: the simulation alone {before:.4f} s of CPU per weld (20 welds)")
    print(
        f"{'run':52s} {'wall':>10s} {'CPU':>10s} {'welds/min':>9s} {'RSS MiB':>8s} {'target':>22s}"
    )
    half, grown = root / "half", root / "grown"  # links to the archive's files
    for folder, files in ((half, sorted(archive.glob("*.parquet"))[: args.n // 2]),
                          (grown, sorted(archive.glob("*.parquet")))):  # fmt: skip
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir()
        for f in files:
            os.link(f, folder / f.name)
    if args.base:
        side_by_side(grown, root, args.jobs, args.base.resolve(), args.rounds)
        return
    for state in (root / "state-half", root / "state"):
        shutil.rmtree(state, ignore_errors=True)
    w, c, rss_half, _ = night(half, root / "state-half", db, args.jobs)
    row(f"(a') from scratch, {args.n // 2} welds", w, c, args.n // 2, rss_half, "")
    runs, rss = [], 0.0  # (wall, CPU, (welds, CPU per stage)) of each (a) run; peak RSS
    for k in range(args.repeat):
        shutil.rmtree(root / "state", ignore_errors=True)
        w, c, rss_k, out = night(grown, root / "state", db, args.jobs)
        rss = max(rss, rss_k)
        label = f"(a) from scratch, {args.n} welds" + (f", run {k + 1}" if args.repeat > 1 else "")
        row(label, w, c, args.n, rss_k, ">= 1000 welds/min")
        if out["done"]["processed"] != args.n:  # a failed weld is not a weld processed
            print(f"    NOT A VALID RUN: {out['done']} (see {root / 'state' / 'nightly.log'})")
        runs.append((w, c, stages(root / "state" / "nightly.log")))
    walls = sorted(r[0] for r in runs)
    if args.repeat > 1:
        median = statistics.median(walls)
        print(f"    (a) over {args.repeat} runs: best {60 * args.n / walls[0]:.0f} welds/min "
              f"(the machine's speed: other work on the shared host only slows a run), "
              f"median {60 * args.n / median:.0f}, slowest {60 * args.n / walls[-1]:.0f}")  # fmt: skip
    _, scratch_cpu, (welds, cpu, reports) = min(runs, key=lambda r: r[0])  # the best run's
    print(f"{'peak memory: ' + f'{rss_half:.0f} MiB at {args.n // 2}, {rss:.0f} MiB at {args.n}':52s}"
          f"{'':>50s}{'<= 1.5 GB, flat':>22s}")  # fmt: skip
    for f in sorted(extra.glob("*.parquet")):
        os.link(f, grown / f.name)
    w, c, rss, _ = night(grown, root / "state", db, args.jobs)
    row("(b) incremental, 20 new welds", w, c, 20, rss, "")
    w, c, rss, _ = night(grown, root / "state", db, args.jobs)
    row("(c) incremental, no new welds", w, c, 0, rss, "")
    big = root / "big"
    if not big.exists():
        big.mkdir()
        files = sorted(archive.glob("*.parquet"))
        for k in range(10_000):
            src = files[k % len(files)]
            os.link(src, big / f"{src.stem}-{k:05d}.parquet")
        night(big, root / "state-big", db, args.jobs)  # ledger every file (copies: hashed once)
    w, c, rss, out = night(big, root / "state-big", db, args.jobs)
    row(f"(d) no new welds, {out['files']} files", w, c, 0, rss, "< 5 s")
    grown_results = results_grown(root / "state", root / "state-results", 20)
    parts = sum(1 for _ in (grown_results / "results").rglob("*.parquet"))
    cold = page_times(grown_results)  # reads every part file, writes the partitions' caches
    newest = max((grown_results / "results" / "validation").glob("component=*/date=*"))
    for table in ("validation", "diagnosis", "flow"):  # a night's 20 new welds in one partition
        folder = grown_results / "results" / table / newest.parent.name / newest.name
        for k, part in enumerate(sorted(folder.glob("*.parquet"))[:20]):
            shutil.copy2(part, folder / f"new-{k:02d}.parquet")
    warm = page_times(grown_results)
    print(
        f"(e) prediction + page over 20 x {out_welds(root)} welds' results ({parts} part "
        f"files, copies): {cold[0]:.1f} + {cold[1]:.1f} s from the part files, "
        f"{warm[0]:.1f} + {warm[1]:.1f} s from the caches with 20 new welds"
    )
    per_weld = sum(cpu.values()) / welds
    print(f"(a) CPU per weld by stage [s], {welds} welds (workers' process time):")
    for name, seconds in sorted(cpu.items(), key=lambda kv: -kv[1]):
        print(f"    {name:10s} {seconds / welds:7.3f} s  {seconds / sum(cpu.values()):6.1%}")
    print(
        f"    {'all':10s} {per_weld:7.3f} s; rest of the run's CPU (start-up, scheduling, "
        f"ledger, prediction, page): {scratch_cpu - per_weld * welds:.1f} s"
    )
    if reports:
        print(f"    fault reports: {reports}, {cpu['report'] / reports:.2f} s of CPU each "
              "(a night pays this for every weld it finds faulty)")  # fmt: skip
    cores = os.cpu_count() or 1
    print(f"    floor on {cores} cores at this CPU per weld: {60 * cores / per_weld:.0f} welds/min")
    print(f"host speed after: the simulation alone {host_speed(archive):.4f} s per weld "
          f"(before: {before:.4f})")  # fmt: skip


if __name__ == "__main__":
    main()
