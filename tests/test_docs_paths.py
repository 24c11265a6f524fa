"""Every file or folder of the repository that the README or docs/ names exists.

A document that cites ``docs/model.md`` or ``lfwbatch/sim/rk4.py`` after it was renamed
misleads the next reader; this test names each such reference with its document and line.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: First path segments that name something in the repository (not output folders like OUT/).
TOP = ("lfwbatch/", "tests/", "benchmarks/", "docs/", "scripts/", "pipelines/", ".ci/")
CODE_SPAN = re.compile(r"`([^`\s]+)`")
LINK = re.compile(r"\]\(([^)\s#]+)(?:#[^)]*)?\)")


def _references(doc: Path):
    """(line number, path text, base folder) of each repository path ``doc`` names."""
    for number, line in enumerate(doc.read_text().splitlines(), start=1):
        for match in CODE_SPAN.finditer(line):
            text = match.group(1).split("::")[0]
            text = re.sub(r":\d+(-\d+)?$", "", text)  # file.py:120
            if text.startswith(TOP) and not re.search(r"[{}*<>=]|\.\.\.", text):
                yield number, text, ROOT
        for match in LINK.finditer(line):
            target = match.group(1)
            if "://" not in target and not target.startswith("mailto:"):
                yield number, target, doc.parent


@pytest.mark.parametrize("doc", DOCUMENTS, ids=lambda d: str(d.relative_to(ROOT)))
def test_named_paths_exist(doc):
    missing = [
        f"{doc.relative_to(ROOT)}:{number}: {text}"
        for number, text, base in _references(doc)
        if not (base / text).exists()
    ]
    assert not missing, "documents name files that do not exist:\n" + "\n".join(missing)


def test_a_missing_path_is_found(tmp_path):
    doc = tmp_path / "x.md"
    doc.write_text("See `lfwbatch/sim/no_such_module.py` and [this](nowhere.md).\n")
    found = [(text, base) for _, text, base in _references(doc)]
    assert ("lfwbatch/sim/no_such_module.py", ROOT) in found
    assert not (tmp_path / "nowhere.md").exists() and ("nowhere.md", tmp_path) in found


def test_documents_cited_by_the_code_exist():
    """Docstrings and scripts that send a reader to ``docs/...`` send them somewhere real."""
    cited = re.compile(r"docs/[\w.-]+\.(?:md|png)")
    missing = [
        f"{path.relative_to(ROOT)}: {m.group(0)}"
        for folder in ("lfwbatch", "benchmarks", "scripts", "tests")
        for path in sorted((ROOT / folder).rglob("*.py"))
        if path != Path(__file__).resolve()
        for m in cited.finditer(path.read_text())
        if not (ROOT / m.group(0)).exists()
    ]
    assert not missing, "code cites documents that do not exist:\n" + "\n".join(missing)
