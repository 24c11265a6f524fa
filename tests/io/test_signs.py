"""A channel read with the opposite sign is refused by the gate, naming it and the channel
map's fix, and the fix makes the weld usable (a field review: a load cell mounted the other
way round passed check and every weld read "unknown fault pattern: in-plane force")."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lfwbatch.errors import RecordingError
from lfwbatch.io.channel_map import load_channel_map
from lfwbatch.io.check import check_paths
from lfwbatch.io.gate import inspect_weld, read_usable
from lfwbatch.io.options import ReadOptions
from lfwbatch.io.recording import write_weld
from tests.weldfactory import make_weld


def _negated(weld, name):
    return dataclasses.replace(weld, channels={**weld.channels, name: -weld[name]})


def _swapped(weld, a, b):
    return dataclasses.replace(weld, channels={**weld.channels, a: weld[b], b: weld[a]})


@pytest.mark.parametrize(
    ("weld", "channel", "why"),
    [
        (_negated(make_weld(), "force_n"), "force_n", "takes energy from the motion"),
        (_negated(make_weld(), "position_m"), "position_m", "follow its command"),
        (_negated(make_weld(), "stroke_m"), "stroke_m", "moves with the axis"),
        (_negated(make_weld(), "acceleration_m_s2"), "acceleration_m_s2", "against its position"),
        (_negated(make_weld(), "resonator_load_n"), "resonator_load_n", "A1(P1 - P2)"),
        (_swapped(make_weld(), "actuator_p1_pa", "actuator_p2_pa"), "actuator_p1_pa",
         "the actuator drives the motion"),
    ],
    ids=["load cell", "position", "stroke", "accelerometer", "resonator load", "swapped P1/P2"],
)  # fmt: skip
def test_a_channel_with_the_opposite_sign_is_refused_naming_it(tmp_path, weld, channel, why):
    path = write_weld(weld, tmp_path / "w.parquet")
    (report,) = check_paths([path])
    assert [p.kind for p in report.errors] == ["reversed_channel"]
    problem = report.errors[0]
    assert problem.message.startswith(channel) and why in problem.message
    assert problem.where == f"column {channel}"
    assert "sign = -1" in problem.fix and "channel map" in problem.fix
    with pytest.raises(RecordingError, match="reads with the opposite sign"):
        read_usable(path)


def test_a_healthy_weld_has_no_sign_problem(tmp_path):
    for seed in range(4):
        found = inspect_weld(write_weld(make_weld(seed=seed), tmp_path / f"{seed}.parquet"))
        assert found.usable and not found.problems.items


def test_the_channel_maps_sign_makes_a_reversed_load_cell_usable(tmp_path):
    """The fix the message gives works: ``sign = -1`` reads the column the contract's way."""
    weld = make_weld()
    path = write_weld(_negated(weld, "force_n"), tmp_path / "w.csv")
    assert not inspect_weld(path).usable
    cmap = tmp_path / "map.toml"
    cmap.write_text('[channels]\nforce_n = { column = "force_n", unit = "N", sign = -1 }\n')
    read = read_usable(path, ReadOptions(channel_map=load_channel_map(cmap)))
    np.testing.assert_allclose(read["force_n"], weld["force_n"], rtol=1e-9, atol=1e-6)
