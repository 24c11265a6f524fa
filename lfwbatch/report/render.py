"""Rendering of self-contained HTML reports from the shared Jinja2 base template.

Every report extends ``templates/base.html``, which embeds the shared stylesheet and the
small script (sortable tables) and declares a Content-Security-Policy that allows no
fetch at all: images only as ``data:`` URIs, the one stylesheet and script by hash. A
report therefore opens offline, and markup smuggled into a string could not load or run
anything. Autoescaping is on for every template: strings from recordings (weld ids,
components, notes) are untrusted and always escaped.
"""

from __future__ import annotations

import base64
import hashlib
import math
from datetime import UTC, datetime
from functools import cache
from importlib import resources
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from jinja2 import Environment, PackageLoader, StrictUndefined
from markupsafe import Markup

from lfwbatch.io.store import atomic_write_text


@cache
def environment() -> Environment:
    """The report templates' Jinja2 environment (autoescape on, undefined names are errors)."""
    env = Environment(
        loader=PackageLoader("lfwbatch.report", "templates"),
        autoescape=True,
        undefined=StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["pct"] = pct
    env.filters["num"] = num
    env.filters["sortkey"] = sortkey
    return env


@cache
def asset_text(name: str) -> str:
    """The text of a packaged asset (``lfwbatch/report/assets/NAME``)."""
    return (resources.files("lfwbatch.report") / "assets" / name).read_text(encoding="utf-8")


def _csp_hash(text: str) -> str:
    digest = hashlib.sha256(text.encode("utf-8")).digest()
    return f"'sha256-{base64.b64encode(digest).decode('ascii')}'"


def _lfwbatch_version() -> str:
    try:
        return version("lfwbatch")
    except PackageNotFoundError:
        return "unknown"


def render_html(template: str, **context: Any) -> str:
    """Render report ``template`` (which extends ``base.html``) with ``context``.

    The base template needs ``title``; it adds ``css``, ``js``, ``csp``, ``version`` and
    ``generated_at`` itself.
    """
    css, js = asset_text("report.css"), asset_text("report.js")
    csp = (
        "default-src 'none'; img-src data:; "
        f"style-src {_csp_hash(css)}; script-src {_csp_hash(js)}; "
        "base-uri 'none'; form-action 'none'"
    )
    page = {
        "css": Markup(css),
        "js": Markup(js),
        "csp": csp,
        "version": _lfwbatch_version(),
        "generated_at": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        **context,
    }
    return environment().get_template(template).render(**page)


def write_html(template: str, path: str | Path, **context: Any) -> Path:
    """Render ``template`` and write it to ``path`` atomically; returns the path."""
    return atomic_write_text(path, render_html(template, **context))


# --- filters ------------------------------------------------------------------------------


def _finite(value: Any) -> float | None:
    if value is None:
        return None
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def pct(value: Any, digits: int = 1) -> str:
    """A fraction as a percentage (``0.071 → "7.1 %"``); "–" when missing."""
    v = _finite(value)
    return "–" if v is None else f"{100.0 * v:.{digits}f} %"


def num(value: Any, digits: int = 3) -> str:
    """A number with ``digits`` significant digits; "–" when missing."""
    v = _finite(value)
    return "–" if v is None else f"{v:.{digits}g}"


def sortkey(value: Any) -> str:
    """A table cell's ``data-sort`` value: the number, or empty (sorted last) when missing."""
    v = _finite(value)
    return "" if v is None else repr(v)
