"""False alarms on healthy welds as real archives hold them (issue 15), and what the
duplicate check costs.

Makes a synthetic archive with the plant (`lfwbatch synth`: 10 fault-free blisk-a welds to
learn limits from, N held-out ones) unless --out holds it, builds the limits, then
diagnoses every held-out weld as recorded and in five hostile variants, in the same run:

- ``frequency_hz`` 60 instead of the weld's ~50 Hz, and x10;
- ``amplitude_m`` in mm (x1000);
- resampled to 4096 Hz and to 10 kHz (linear interpolation: the archive's rate doubled,
  and a rate that is no multiple of it).

Target: no variant diagnosed otherwise than the weld as recorded (the hostile input adds
no false alarm); a variant the tool refuses with a message (10 kHz is no whole multiple of
the limits' 2048 Hz: docs/archives.md) is counted as refused, not as a changed verdict. The
as-recorded false-alarm rate is printed beside it (limits from only
10 welds: benchmarks/fdi.py measures it properly, from 20). Also times the
duplicate check (`lfwbatch.io.duplicates.find_duplicates`, which reads every file's bytes)
against the batch's simulation time per weld. Prints measured figures beside targets.

    python benchmarks/archives.py [--out DIR] [--held-out N]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import tempfile
import time
from pathlib import Path

from lfwbatch.batch.diagnose import DiagnoseOptions, diagnose_file
from lfwbatch.batch.limits import build_from_archive, model_hash
from lfwbatch.batch.simulate import SimulateOptions, read_for
from lfwbatch.io.duplicates import find_duplicates
from lfwbatch.io.gate import read_usable
from lfwbatch.io.recording import find_weld_files, write_weld
from lfwbatch.io.repair import resample_weld
from lfwbatch.synth.archive import synthesize

VARIANTS = {
    "as recorded": lambda w: w,
    "frequency_hz 60": lambda w: _meta(w, frequency_hz=60.0),
    "frequency_hz x10": lambda w: _meta(w, frequency_hz=10 * w.metadata["frequency_hz"]),
    "amplitude_m in mm": lambda w: _meta(w, amplitude_m=1e3 * w.metadata["amplitude_m"]),
    "resampled to 4096 Hz": lambda w: resample_weld(w, 4096.0),
    "resampled to 10 kHz": lambda w: resample_weld(w, 10_000.0),
}


def _meta(weld, **changes):
    return dataclasses.replace(weld, metadata={**weld.metadata, **changes})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--held-out", type=int, default=4)
    args = parser.parse_args()
    root = args.out or Path(tempfile.mkdtemp(prefix="lfw-archives-"))
    options = SimulateOptions()
    db = root / f"db-{model_hash(options)}"
    t0 = time.perf_counter()
    if not (db / "manifest.json").exists():
        synthesize(root / "train", "nominal", n=10, seed=51, component="blisk-a", jobs=2)
        build_from_archive(find_weld_files([root / "train" / "welds"]), db, options, jobs=2)
    held = root / f"held-{args.held_out}"
    if not held.exists():
        synthesize(held, "nominal", n=args.held_out, seed=52, component="blisk-a", jobs=2)
    print(f"archive and limits ready in {time.perf_counter() - t0:.0f} s (root {root})")
    diag = DiagnoseOptions(str(db), options)
    alarms = {name: 0 for name in VARIANTS}
    changed = {name: 0 for name in VARIANTS}
    refused = {name: 0 for name in VARIANTS}
    cpu0, wall0 = time.process_time(), time.perf_counter()
    n_diag = 0
    for path in find_weld_files([held / "welds"]):
        weld = read_usable(path)
        # the file as exported, before the gate measured anything
        weld = dataclasses.replace(weld, processing=())
        verdict = None
        for i, (name, make) in enumerate(VARIANTS.items()):
            variant = write_weld(make(weld), root / "variants" / f"{path.stem}-{i}.parquet")
            rec = diagnose_file(str(variant), diag)["record"]
            n_diag += 1
            mine = (rec["status"], rec.get("fault_case"))
            verdict = verdict or mine
            if rec["status"] == "failed":
                refused[name] += 1
                print(f"  {name}: {path.stem} refused: {rec['error'][:100]}")
                continue
            changed[name] += mine != verdict
            if rec["status"] != "healthy":
                alarms[name] += 1
                print(f"  {name}: {path.stem} {rec['status']} {rec.get('fault_case')} "
                      f"{rec.get('error') or rec['diagnosis'][:80]}")  # fmt: skip
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    originals = find_weld_files([root / "train" / "welds"])
    for k in (1, 2):  # two copies of each, in other folders
        (root / f"copies{k}").mkdir(exist_ok=True)
        for f in originals:
            if not (root / f"copies{k}" / f.name).exists():
                shutil.copy(f, root / f"copies{k}" / f.name)
    files = originals + find_weld_files([root / "copies1", root / "copies2"])
    t1 = time.perf_counter()
    dups = find_duplicates(files, options.read)
    dup_s = (time.perf_counter() - t1) / len(files)
    t2 = time.perf_counter()
    for f in files[:3]:
        read_for(f, options)
    read_s = (time.perf_counter() - t2) / 3
    print(f"\nload: {os.getloadavg()[0]:.1f} (1 min) on {os.cpu_count()} cores; "
          f"{n_diag} diagnoses in {wall:.0f} s wall, {cpu:.0f} s CPU")  # fmt: skip
    print(f"{'figure':<44} {'measured':>14} {'target':>8}")
    held_n = args.held_out
    for name, n in changed.items():
        if name != "as recorded":
            print(f"{'verdict changed by ' + name:<44} {f'{n} of {held_n}':>14} {'0':>8}")
            if refused[name]:
                print(f"{'  refused with a message':<44} {f'{refused[name]} of {held_n}':>14}")
    for name, n in alarms.items():
        print(f"{'alarms on healthy welds, ' + name:<44} {f'{n} of {held_n}':>14} {'fdi.py':>8}")
    copies = len(dups.copies)
    print(f"{'duplicate check per file (vs reading it)':<44} "
          f"{f'{dup_s * 1e3:.1f} ms ({read_s * 1e3:.0f})':>14} {'< read':>8}")  # fmt: skip
    print(f"{'copies found among 30 files (10 distinct)':<44} {copies:>14} {'20':>8}")


if __name__ == "__main__":
    main()
