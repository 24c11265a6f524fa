"""Regenerate docs/demo-validation-report.png and docs/demo-diagnosis-report.png from a
demo run: the validation report and the fault page of the demo's first faulty weld,
rendered in headless Chromium.

    lfwbatch demo lfwbatch-demo && python docs/make_demo_screenshots.py lfwbatch-demo
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from lfwbatch.io.store import atomic_write_bytes
from lfwbatch.report.browser import inspect_page
from lfwbatch.report.diagnosis import pages_folder

DOCS = Path(__file__).resolve().parent


def main(demo: Path) -> int:
    shot = inspect_page(demo / "validation" / "validation.html", width=1400, height=1800)
    atomic_write_bytes(DOCS / "demo-validation-report.png", shot.screenshot_png)
    records = [json.loads(line) for line in (demo / "diagnosis.jsonl").read_text().splitlines()]
    faulty = next(r for r in records if r["status"] == "fault")
    pages = sorted(pages_folder(demo / "diagnosis.html").glob("*.html"))
    page = next(p for p in pages if faulty["weld_id"] in p.read_text())
    shot = inspect_page(page, width=1400, height=1800)
    atomic_write_bytes(DOCS / "demo-diagnosis-report.png", shot.screenshot_png)
    print(f"validation report and {page.name} ({faulty['weld_id']}, {faulty['fault_case']})")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "lfwbatch-demo")))
