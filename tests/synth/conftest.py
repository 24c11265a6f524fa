"""Shared set-ups for the synthetic-archive tests: the sheet and short weld specs."""

from __future__ import annotations

import dataclasses

import pytest

from lfwbatch.machine import load_machine
from lfwbatch.synth.cases import case_specs
from lfwbatch.synth.generate import WeldSpec
from tests.cli.conftest import invoke as cli_invoke

#: Phases other than the ramps at this fraction of the recipe's (welds of about 2.4 s).
SHORT = 0.35


@pytest.fixture(scope="session")
def machine():
    return load_machine()


@pytest.fixture(scope="session")
def short_spec(machine) -> WeldSpec:
    """One short fault-free blisk-a weld spec (seed 7)."""
    return case_specs("nominal", machine, n=1, seed=7, component="blisk-a", duration_scale=SHORT)[0]


def with_effect(spec: WeldSpec, name: str, magnitude: float = 1.0) -> WeldSpec:
    return dataclasses.replace(spec, effects=((name, magnitude),))


def with_fault(spec: WeldSpec, name: str, magnitude: float = 1.0) -> WeldSpec:
    return dataclasses.replace(spec, faults=((name, magnitude, None),))


@pytest.fixture(name="invoke")
def invoke_fixture():
    """Run ``lfwbatch ARGS...`` in-process: (exit code, stdout, stderr)."""
    return cli_invoke
