"""Write the calibrated machine sheet: the input sheet with the fitted values changed.

The input sheet's text is kept line for line (comments, order, every section and key), and
only the lines of changed entries are rewritten, so ``diff`` shows exactly what calibration
did. A changed entry keeps its unit, takes the new value in its own unit (and ``value_si``
where it has one), ``source = "calibrated from N welds on DATE"`` and ``ci95 = [low, high]``
in its own unit; a stand-in (fitted in the stead of a held value, not identifiable by
itself) says so in its ``source`` and names what it stands in for in ``stands_in_for``.
A component's number (the pre-charge) is a plain value in its recipe: it
is changed in place, its interval goes to the recipe's ``ci95 = {key = [low, high]}`` and
the recipe's ``source`` says what was calibrated. A model term's parameter
(``terms.ID.key``) that the input sheet does not name gets its ``[terms.ID]`` table (before
the components) and entry added, with the same ``source`` and ``ci95``: the term is then on
in every command that reads the sheet. Where an entry is not written on one line
the whole sheet is written from its parsed form instead (same sections and keys, comments
lost). The result is parsed back and checked before it is written (atomically).
"""

from __future__ import annotations

import json
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from lfwbatch.calibrate.parameters import Parameter
from lfwbatch.errors import MachineSheetError
from lfwbatch.io.store import atomic_write_text
from lfwbatch.machine import Machine
from lfwbatch.machine.sheet import DEFAULT_SHEET, parse_sheet

#: How the ``source`` of an entry this module wrote begins.
CALIBRATED_FROM = "calibrated from"


@dataclass(frozen=True)
class Change:
    """A fitted value [SI] with its 95 % interval [SI]; ``stands_in_for`` names the held
    values it was fitted in the stead of (then not identifiable by itself, its interval
    the welds' given them)."""

    parameter: Parameter
    value: float
    ci95: tuple[float, float]
    stands_in_for: tuple[str, ...] = ()
    #: The fitted parameters it trades off with along a curved valley (not identifiable).
    trades_with: tuple[str, ...] = ()

    def source(self, note: str) -> str:
        """The entry's ``source``: ``note`` ("calibrated from N welds on DATE"), and for a
        stand-in what it stands in for, for a point of a valley what it trades off with, so
        that the sheet does not read as certain."""
        if self.stands_in_for:
            note = (
                f"{note}, standing in for {', '.join(self.stands_in_for)} (held at the prior): "
                "not identifiable by itself, its value carries the combination the welds tell"
            )
        if self.trades_with:
            note = (
                f"{note}; trades off with {', '.join(self.trades_with)} along a curved valley "
                "(the welds fit as well 10 % away): not identifiable, one point of the valley"
            )
        return note


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_toml(v)}" for k, v in value.items()) + " }"
    raise MachineSheetError(f"cannot write {value!r} to a sheet")


def _key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def _short(v: float) -> float:
    return float(f"{v:.6g}")


def sheet_text(machine: Machine) -> str:
    """The text the machine was loaded from."""
    if machine.source == DEFAULT_SHEET:
        return resources.files("lfwbatch.machine").joinpath(DEFAULT_SHEET).read_text("utf-8")
    try:
        return Path(machine.source).read_text("utf-8")
    except OSError as exc:
        raise MachineSheetError(f"cannot read machine sheet {machine.source}: {exc}") from None


def _table_key(name: str) -> tuple[str, str]:
    """(sheet table, key) of a parameter that is not a component's number: ``fluid``,
    ``bulk_modulus``; ``terms.sensor-gain``, ``position_gain``."""
    table, _, key = name.rpartition(".")
    return table, key


def _sheet_entry(raw: dict[str, Any], p: Parameter) -> dict[str, Any]:
    """The entry of ``p`` in ``raw``; a term's parameter the sheet lacks is created."""
    table, key = _table_key(p.name)
    section, _, term_id = table.partition(".")
    if section != "terms":
        return raw[table][key]
    return (
        raw.setdefault("terms", {})
        .setdefault(term_id, {})
        .setdefault(key, {"value": p.prior, "unit": p.own_unit})
    )


def _read_back(machine: Machine, name: str) -> float:
    """The SI value of parameter ``name`` in ``machine``."""
    table, key = _table_key(name)
    section, _, rest = table.partition(".")
    if section == "components":
        return float(getattr(machine.component(rest), key))
    if section == "terms":
        return float(machine.terms[rest][key])
    return float(getattr(getattr(machine, table), key))


def calibrated_raw(machine: Machine, changes: Sequence[Change], note: str) -> dict[str, Any]:
    """The parsed sheet with ``changes`` applied (see module docstring)."""
    raw = json.loads(json.dumps(machine.raw))
    for ch in changes:
        p = ch.parameter
        section, _, key = p.name.partition(".")
        low, high = (_short(v * p.to_own) for v in ch.ci95)
        if section == "components":
            comp, _, field = key.rpartition(".")
            table = raw["components"][comp]
            table[field] = ch.value
            table.setdefault("ci95", {})[field] = [low, high]
            table["source"] = f"{table['source']}; {field} {ch.source(note)}"
            continue
        entry = _sheet_entry(raw, p)
        entry["value"] = ch.value * p.to_own if "value_si" in entry else ch.value
        if "value_si" in entry:
            entry["value_si"] = ch.value
        entry["source"] = ch.source(note)
        entry["ci95"] = [low, high]
        entry.pop("stands_in_for", None)  # a value calibrated again says what it is now
        if ch.stands_in_for:
            entry["stands_in_for"] = list(ch.stands_in_for)
    return raw


def _section_spans(lines: list[str]) -> dict[str, tuple[int, int]]:
    """``{section name: (first line, end line)}`` of every ``[header]`` in ``lines``."""
    heads = [(i, m.group(1).strip()) for i, line in enumerate(lines)
             if (m := re.match(r"^\s*\[([^\[\]]+)\]\s*(#.*)?$", line))]  # fmt: skip
    out = {}
    for n, (i, name) in enumerate(heads):
        out[name] = (i + 1, heads[n + 1][0] if n + 1 < len(heads) else len(lines))
    return out


def _rewrite(text: str, raw: dict[str, Any], changes: Sequence[Change]) -> str | None:
    """``text`` with the changed lines replaced, or None where a line cannot be found."""
    lines = text.splitlines()
    spans = _section_spans(lines)
    edits: dict[tuple[str, str], str] = {}
    for ch in changes:
        section, _, key = ch.parameter.name.partition(".")
        if section == "components":
            comp, _, field = key.rpartition(".")
            name = f"components.{comp}"
            table = raw["components"][comp]
            for k in (field, "source", "ci95"):
                edits[(name, k)] = f"{_key(k)} = {_toml(table[k])}"
        else:
            table, entry = _table_key(ch.parameter.name)
            edits[(table, entry)] = f"{_key(entry)} = {_toml(_sheet_entry(raw, ch.parameter))}"
    for (name, key), new in edits.items():
        if name not in spans and name.startswith("terms."):
            at = _before_components(lines, spans)
            lines[at:at] = [f"[{name}]", ""]
            spans = _section_spans(lines)
        if name not in spans:
            return None
        a, b = spans[name]
        pattern = re.compile(rf"^\s*{re.escape(key)}\s*=")
        hits = [i for i in range(a, b) if pattern.match(lines[i])]
        if len(hits) > 1:
            return None
        if hits:
            if key != "ci95" and not _one_line(lines[hits[0]]):
                return None
            lines[hits[0]] = new
        elif key == "ci95" or name.startswith("terms."):
            # after the table's last entry: comments before the next header go with it
            entries = (i for i in range(a, b) if lines[i].strip() and not _comment(lines[i]))
            last = max(entries, default=a - 1)
            lines.insert(last + 1, new)
            spans = _section_spans(lines)
        else:
            return None
    return "\n".join(lines) + "\n"


def _before_components(lines: list[str], spans: dict[str, tuple[int, int]]) -> int:
    """Where a new table goes: before the first ``[components.NAME]`` header and the
    comment lines right above it (they describe the components), or at the end."""
    heads = [a - 1 for name, (a, _) in spans.items() if name.startswith("components.")]
    at = min(heads, default=len(lines))
    while at > 0 and _comment(lines[at - 1]):
        at -= 1
    return at


def _comment(line: str) -> bool:
    return line.lstrip().startswith("#")


def _one_line(line: str) -> bool:
    try:
        tomllib.loads(line)
    except tomllib.TOMLDecodeError:
        return False
    return True


def dump_raw(raw: dict[str, Any]) -> str:
    """A whole sheet from its parsed form: one line per entry, components last."""
    out = []
    for name, section in raw.items():
        if name == "components":
            continue
        out.append(f"[{name}]")
        out += [f"{_key(k)} = {_toml(v)}" for k, v in section.items()]
        out.append("")
    for comp, table in raw.get("components", {}).items():
        out.append(f"[components.{_key(comp)}]")
        out += [f"{_key(k)} = {_toml(v)}" for k, v in table.items()]
        out.append("")
    return "\n".join(out)


def write_calibrated(
    machine: Machine, changes: Sequence[Change], n_welds: int, day: str, path: str | Path
) -> Path:
    """Write the calibrated sheet to ``path`` (see module docstring); returns the path."""
    note = f"{CALIBRATED_FROM} {n_welds} welds on {day}"
    raw = calibrated_raw(machine, changes, note)
    text = _rewrite(sheet_text(machine), raw, changes) or dump_raw(raw)
    check = parse_sheet(tomllib.loads(text), source=str(path))
    for ch in changes:
        got = _read_back(check, ch.parameter.name)
        if abs(got - ch.value) > 1e-9 * abs(ch.value):
            raise MachineSheetError(
                f"internal: {ch.parameter.name} reads back as {got}, not {ch.value}"
            )
    return atomic_write_text(path, text)
