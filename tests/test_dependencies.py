"""Every package the code imports is a declared runtime dependency.

A fresh ``pip install -e .`` installs only ``[project] dependencies``; a module under
``lfwbatch/`` that imports anything else fails for a new user (click did, once: Typer
stopped depending on it, and the test extras still pulled it in, so no test noticed). An
optional extra's package may be imported only inside ``try: ... except ImportError``, where
the code says what to install.
"""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _dist_name(requirement: str) -> str:
    return re.sub(r"[-_.]+", "-", re.split(r"[\s<>=!~;\[]", requirement, maxsplit=1)[0]).lower()


def _declared() -> tuple[set[str], set[str]]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    runtime = {_dist_name(r) for r in project["dependencies"]}
    extras = {_dist_name(r) for reqs in project["optional-dependencies"].values() for r in reqs}
    return runtime, extras


def _guarded_lines(tree: ast.AST) -> set[int]:
    """Line numbers of the statements inside ``try`` blocks that catch ImportError."""
    lines: set[int] = set()
    for node in ast.walk(tree):
        if not isinstance(node, ast.Try):
            continue
        caught = {
            getattr(h.type, "id", None) or getattr(h.type, "attr", None) for h in node.handlers
        }
        if caught & {"ImportError", "ModuleNotFoundError"}:
            for stmt in node.body:
                lines.update(range(stmt.lineno, (stmt.end_lineno or stmt.lineno) + 1))
    return lines


def _imports(path: Path):
    """(top-level module, line, guarded) for every absolute import in ``path``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    guarded = _guarded_lines(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names = [node.module]
        else:
            continue
        for name in names:
            yield name.split(".")[0], node.lineno, node.lineno in guarded


def test_every_import_is_a_declared_dependency():
    runtime, extras = _declared()
    providers = metadata.packages_distributions()
    problems = []
    for path in sorted((ROOT / "lfwbatch").rglob("*.py")):
        for top, line, guarded in _imports(path):
            if top in sys.stdlib_module_names or top == "lfwbatch":
                continue
            dists = {_dist_name(d) for d in providers.get(top, [top])}
            where = f"{path.relative_to(ROOT)}:{line} imports {top}"
            if dists & runtime:
                continue
            if dists & extras and guarded:
                continue
            if dists & extras:
                problems.append(
                    f"{where}: an optional extra, imported without an ImportError guard"
                )
            else:
                problems.append(f"{where}: provided by no declared dependency")
    assert not problems, "\n".join(problems)


def test_the_checker_sees_an_undeclared_import(tmp_path):
    """The scan itself finds an import of a package that no dependency provides."""
    module = tmp_path / "m.py"
    module.write_text("def f():\n    import click\n    from typer._click import core\n")
    found = {top for top, _, _ in _imports(module)}
    assert found == {"click", "typer"}
    runtime, _ = _declared()
    assert "click" not in runtime
