"""Write a machine sheet back as TOML in the format it was read in.

A sheet read from a file keeps its text (:attr:`lfwbatch.machine.Machine.text`); an edited
copy is that text with the changed entries' lines replaced, new per-valve entries and
sub-tables inserted after their section, and new ``[terms.ID]`` tables appended, so a
``diff`` against the original shows exactly what changed (comments and layout stay). A
sheet built without text is written in the packaged sheet's layout (one inline table per
entry).
"""

from __future__ import annotations

import json
import re
import tomllib
from typing import Any

from lfwbatch.machine.sheet import Machine

_HEADER = re.compile(r"^\s*\[([^\[\]]+)\]\s*(#.*)?$")
_ENTRY = re.compile(r"^\s*([A-Za-z0-9_-]+)\s*=\s*\{")
_NUMBER = re.compile(r"^(\s*([A-Za-z0-9_-]+)\s*=\s*)[-+0-9.eE_]+(\s*(#.*)?)$")
_PLAIN = ("meta", "components")  # tables of plain values: only a component's numbers change


def _scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to a machine sheet")


def entry_line(key: str, entry: dict[str, Any]) -> str:
    """``key = { value = ..., unit = ..., ... }`` (the sheet's one-line entry form)."""
    return f"{key} = {{ " + ", ".join(f"{k} = {_scalar(v)}" for k, v in entry.items()) + " }"


def _is_entry(v: Any) -> bool:
    return isinstance(v, dict) and "value" in v


def _tables(raw: dict[str, Any]) -> dict[tuple[str, ...], dict[str, Any]]:
    """Every table of entries in ``raw`` by its path (sections, per-valve, terms)."""
    out: dict[tuple[str, ...], dict[str, Any]] = {}

    def walk(path: tuple[str, ...], table: dict[str, Any]) -> None:
        out[path] = {k: v for k, v in table.items() if _is_entry(v)}
        for k, v in table.items():
            if isinstance(v, dict) and not _is_entry(v):
                walk((*path, k), v)

    for name, table in raw.items():
        if name not in _PLAIN and isinstance(table, dict):
            walk((name,), table)
    out.pop(("terms",), None)
    return out


def dump(raw: dict[str, Any]) -> str:
    """A parsed sheet as TOML text in the packaged sheet's layout."""
    lines: list[str] = []
    for name, table in raw.items():
        if name == "components":
            for comp, rec in table.items():
                lines += ["", f"[components.{comp}]"]
                lines += [f"{k} = {_scalar(v)}" for k, v in rec.items()]
        elif name == "meta":
            lines += ["[meta]"] + [f"{k} = {_scalar(v)}" for k, v in table.items()]
    body: list[str] = []
    for path, entries in _tables(raw).items():
        body += ["", f"[{'.'.join(path)}]"] + [entry_line(k, e) for k, e in entries.items()]
    meta_end = lines.index("") if "" in lines else len(lines)
    return "\n".join(lines[:meta_end] + body + lines[meta_end:]) + "\n"


def sheet_text(machine: Machine) -> str:
    """``machine`` as sheet text: its original text edited where its values differ."""
    if not machine.text:
        return dump(machine.raw)
    old_raw = tomllib.loads(machine.text)
    old, new = _tables(old_raw), _tables(machine.raw)
    old_plain = old_raw.get("components", {})
    out: list[str] = []
    ends: dict[tuple[str, ...], int] = {}  # a table's last line in ``out`` (+1)
    seen: dict[tuple[str, ...], set[str]] = {}
    table: tuple[str, ...] | None = None
    for line in machine.text.splitlines():
        header, entry = _HEADER.match(line), _ENTRY.match(line)
        if header:
            table = tuple(header.group(1).strip().split("."))
            out.append(line)
            ends[table] = len(out)
            continue
        number = _NUMBER.match(line)
        if number and table is not None and len(table) == 2 and table[0] == "components":
            out.append(_component_number(line, number, machine.raw, old_plain, table[1]))
            continue
        if entry and table in new:
            key = entry.group(1)
            value = new[table].get(key)
            if value is None:
                continue
            seen.setdefault(table, set()).add(key)
            same = value == old.get(table, {}).get(key)
            out.append(line if same else entry_line(key, value))
            ends[table] = len(out)
            continue
        out.append(line)
    inserts: list[tuple[int, list[str]]] = []
    appended: list[str] = []
    for path, entries in new.items():
        missing = [entry_line(k, e) for k, e in entries.items() if k not in seen.get(path, ())]
        if path[0] == "terms" and path not in ends:  # a new term table, even an empty one
            appended += ["", f"[{'.'.join(path)}]", *missing]
        elif not missing:
            continue
        elif path in ends:
            inserts.append((ends[path], missing))
        else:  # a new per-valve table: after its section's block
            parent = max(v for k, v in ends.items() if k[0] == path[0])
            inserts.append((parent, ["", f"[{'.'.join(path)}]", *missing]))
    for at, lines in sorted(inserts, key=lambda item: -item[0]):
        out[at:at] = lines
    return "\n".join(out + appended) + "\n"


def _component_number(
    line: str, number: re.Match, raw: dict[str, Any], old: dict[str, Any], component: str
) -> str:
    """A component's ``key = number`` line, its number replaced where ``raw`` holds another
    (``Machine.with_values({"components.NAME.key": x})``), its comment kept."""
    key = number.group(2)
    value = raw.get("components", {}).get(component, {}).get(key)
    if value is None or value == old.get(component, {}).get(key):
        return line
    return f"{number.group(1)}{_scalar(value)}{number.group(3)}"
