"""Regenerate docs/validation-report.png: the validation report of a synthetic archive
(arrays from tests/report/validation_data.py, no simulator) rendered in headless Chromium.

Run from anywhere: ``python docs/make_screenshots.py`` (needs Debian's ``chromium``).
"""

from __future__ import annotations

import io
import sys
import tempfile
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "report"))

from validation_data import synthetic_validation  # noqa: E402

from lfwbatch.io.store import atomic_write_bytes  # noqa: E402
from lfwbatch.report import write_validation_report  # noqa: E402
from lfwbatch.report.browser import inspect_page  # noqa: E402

OUT = ROOT / "docs" / "validation-report.png"


def main() -> int:
    table, examples = synthetic_validation(n_welds=12)
    signals = table["signal"].n_unique()
    with tempfile.TemporaryDirectory() as tmp:
        report = write_validation_report(
            table,
            examples,
            Path(tmp) / "validation.html",
            title="lfwbatch model validation (synthetic archive)",
            machine_note="12 synthetic welds: the model is the recording with a per-weld "
            "amplitude and phase error; for the README, not a result.",
        )
        page = inspect_page(report, width=1400, height=2200)
    problems = page.problems(tables={"summary-table": signals}, images=3 * signals)
    if problems:
        print("\n".join(problems), file=sys.stderr)
        return 1
    shot = Image.open(io.BytesIO(page.screenshot_png)).convert("RGB")
    buf = io.BytesIO()
    shot.quantize(colors=128, method=Image.Quantize.FASTOCTREE).save(
        buf, format="PNG", optimize=True
    )
    atomic_write_bytes(OUT, buf.getvalue())
    print(f"wrote {OUT} ({len(buf.getvalue()) // 1024} KiB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
