"""The machine parameter sheet (default: the packaged LF60 sheet)."""

from lfwbatch.machine.sheet import Component, Machine, load_machine, parse_sheet

__all__ = ["Component", "Machine", "load_machine", "parse_sheet"]
