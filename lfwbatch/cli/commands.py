"""Where every command group is registered on the root app."""

from __future__ import annotations

import importlib

import typer

from lfwbatch.cli.help import ManCommand

#: (module under lfwbatch.cli, kind, name): kind "command" adds the module's ``command``
#: function; kind "group" adds the module's Typer ``app`` as a sub-command group.
COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("check", "command", "check"),
    ("simulate", "command", "simulate"),
    ("validate", "command", "validate"),
    ("limits", "group", "limits"),
    ("diagnose", "command", "diagnose"),
    ("predict", "command", "predict"),
    ("calibrate", "command", "calibrate"),
    ("discover", "command", "discover"),
    ("demo", "command", "demo"),
    ("synth", "command", "synth"),
    ("nightly", "command", "nightly"),
)


def register(app: typer.Typer) -> None:
    for module, kind, name in COMMANDS:
        mod = importlib.import_module(f"lfwbatch.cli.{module}")
        if kind == "group":
            app.add_typer(mod.app, name=name)
        else:
            app.command(name=name, cls=ManCommand)(mod.command)
