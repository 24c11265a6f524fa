"""``--help`` that reads like a man page, for every command and group.

Typer's help shows each option's Python type as a tag (``<bool>``, ``<list[Path]>``,
``{paths}...``) and, in its rich mode, lets a docstring's hard line breaks reach the
terminal. Here every command is a :class:`ManCommand` and every group a :class:`ManGroup`
(plain, click-style layout: ``rich_markup_mode=None``):

- an option shows its metavar (``--limits DB``, ``--jobs N``, ``--resample HZ``), a flag
  shows none; an argument shows its metavar (``WELD...``), in the usage line too;
- a paragraph of a docstring is one paragraph: its line breaks are joined and the text
  is wrapped to the terminal, never broken where the source happened to break;
- a paragraph that starts with ``Example:`` is printed as written, the command on its own
  indented line, so it can be copied (tests/cli/test_help.py runs each through the parser);
- the command list gives each command's first sentence, whole.

A parameter without a metavar shows its name in capitals (``--seed SEED``), never a type.
"""

from __future__ import annotations

import inspect
import re
from typing import Any

from typer.core import TyperCommand, TyperGroup

#: How a paragraph holding example commands starts.
EXAMPLE = "Example:"


def examples(help_text: str | None) -> list[str]:
    """The example commands of a docstring (each line of each ``Example:`` paragraph)."""
    out = []
    for para in inspect.cleandoc(help_text or "").split("\n\n"):
        if para.startswith(EXAMPLE):
            out += [line.strip() for line in para[len(EXAMPLE) :].splitlines() if line.strip()]
    return out


def first_sentence(help_text: str | None) -> str:
    """The first sentence of a docstring, on one line (the command list's entry)."""
    para = " ".join(inspect.cleandoc(help_text or "").split("\n\n")[0].split())
    match = re.search(r"[.:](\s|$)", para)
    return para[: match.start()] + "." if match else para


def _write_help_text(help_text: str | None, formatter: Any) -> None:
    text = inspect.cleandoc(help_text or "").partition("\f")[0]
    for para in (p for p in text.split("\n\n") if p.strip()):
        formatter.write_paragraph()
        with formatter.indentation():
            if para.startswith(EXAMPLE):
                formatter.write_text(EXAMPLE)
                with formatter.indentation():
                    for line in examples(para):
                        formatter.write(f"{'':>{formatter.current_indent}}{line}\n")
            else:
                formatter.write_text(" ".join(para.split()))


def metavar(param: Any) -> str:
    """A parameter's metavar: the declared one, else its name in capitals; ``...`` when it
    takes several values (arguments)."""
    name = param.metavar or (param.name or "").upper()
    if param.param_type_name == "argument" and param.nargs != 1 and not name.endswith("..."):
        name += "..."
    return name


def _is_flag(param: Any) -> bool:
    return bool(getattr(param, "is_flag", False) or getattr(param, "count", False))


def _option_column(param: Any) -> str:
    opts = sorted(param.opts, key=lambda o: (o.startswith("--"), o))
    text = ", ".join(opts + list(param.secondary_opts))
    return text if _is_flag(param) else f"{text} {metavar(param)}"


class ManCommand(TyperCommand):
    """A command whose help reads like a man page (see the module docstring)."""

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for param in self.get_params(ctx):
            if param.param_type_name == "argument":
                name = metavar(param)
                pieces.append(name if param.required else f"[{name}]")
        return pieces

    def format_help_text(self, ctx: Any, formatter: Any) -> None:
        _write_help_text(self.help, formatter)

    def format_options(self, ctx: Any, formatter: Any) -> None:
        rows: dict[str, list[tuple[str, str]]] = {"Arguments": [], "Options": []}
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is None:
                continue
            if param.param_type_name == "argument":
                rows["Arguments"].append((metavar(param), record[1]))
            else:
                rows["Options"].append((_option_column(param), record[1]))
        for title, dl in rows.items():
            if dl:
                with formatter.section(title):
                    formatter.write_dl(dl)

    def get_short_help_str(self, limit: int = 45) -> str:
        return self.short_help or first_sentence(self.help)


class ManGroup(TyperGroup):
    """A command group whose help reads like a man page (see the module docstring)."""

    def format_help_text(self, ctx: Any, formatter: Any) -> None:
        _write_help_text(self.help, formatter)

    def get_short_help_str(self, limit: int = 45) -> str:
        return self.short_help or first_sentence(self.help)
