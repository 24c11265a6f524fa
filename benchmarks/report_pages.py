"""Size and drawing time of the fault report of a batch: summary page and per-weld pages.

Issue 9 item 8: a fault report of 11 welds was one 12.9 MB page of 165 inline plots. Now
`diagnose --report FILE.html` writes a small summary page and one self-contained page per
weld. This builds a batch like that one (11 welds of 15 signals, limits learnt from 8
fault-free synthetic welds, no simulator: tests/limits/synthetic.py), writes the report
and prints each figure beside its target, with the machine's load.

    python benchmarks/report_pages.py [--welds 11]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "report"))

from test_report_diagnosis import MODEL, SHEET, view, weld_15  # noqa: E402

from lfwbatch.limits import (  # noqa: E402
    LimitSettings,
    build_limits,
    diagnose_residuals,
    open_limits,
    summarise,
)
from lfwbatch.report.diagnosis import pages_folder, write_diagnosis_report  # noqa: E402
from tests.limits import synthetic as sy  # noqa: E402

MB = 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--welds", type=int, default=11)
    args = parser.parse_args()
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        rng = np.random.default_rng(7)
        train = [sy.weld_residuals(*weld_15(rng, i), i) for i in range(8)]
        db = Path(tmp) / "db"
        settings = LimitSettings()
        build_limits(db, [summarise(w, settings) for w in train], component="blisk-a",
                     sheet_sha256=SHEET, model_sha256=MODEL)  # fmt: skip
        limits = open_limits(db).component_limits("blisk-a", sheet_sha256=SHEET, model_sha256=MODEL)
        views = []
        for k in range(args.welds):
            t, phases, r = weld_15(rng, 100 + k)
            if k % 3 == 0:
                sy.fc2(t, phases, r)
            d = diagnose_residuals(r, t, phases, limits)
            views.append(view(f"LF60-1-20261201-{k:08d}", t, phases, r, d))
        cpu0, t0 = time.process_time(), time.perf_counter()
        summary = write_diagnosis_report(views, Path(tmp) / "today.html")
        wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        pages = sorted(pages_folder(summary).glob("*.html"))
        sizes = [p.stat().st_size for p in pages]
        plots = sum(len(v.diagnosis.signals) for v in views)
        rows = [
            ("summary page", f"{summary.stat().st_size / 1e3:.0f} kB", "< 100 kB"),
            ("largest weld page", f"{max(sizes) / MB:.2f} MB", "< 2 MB"),
            ("mean weld page", f"{np.mean(sizes) / MB:.2f} MB", ""),
            ("all pages together (the old single page)", f"{sum(sizes) / MB:.1f} MB", ""),
            ("pages written", f"{len(pages)} for {args.welds} welds, {plots} plots", "1 per weld"),
            ("drawing time", f"{wall:.1f} s wall, {cpu:.1f} s CPU", ""),
        ]
    print(f"fault report of {args.welds} welds x 15 signals (1-min load {load:.1f} on "
          f"{os.cpu_count()} cores)")  # fmt: skip
    width = max(len(r[0]) for r in rows)
    for name, measured, target in rows:
        print(f"  {name:<{width}}  {measured:<32} {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
