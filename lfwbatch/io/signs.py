"""Channel signs checked against kinematics, energy and the contract's own definitions.

A sensor mounted the other way round, or an export whose sign convention differs from the
contract's, gives a channel the model cannot be compared with: every weld then reads as a
fault of the machine ("unknown fault pattern: in-plane force"). Over the full-amplitude
hold (conditioning and burn-off, a sinusoid of the command's frequency) six relations
hold whatever the machine's parameters, each as the sign of a correlation:

- ``position_m`` follows ``command_position_m`` (the position loop tracks it; the APC's
  phase correction is a few degrees), and ``stroke_m`` moves with it (the rod is rigid;
  the model's convention);
- ``acceleration_m_s2`` is against the command (a sinusoid's a = -w^2 x);
- ``force_n`` (F of thesis eq 45, the load on the axis) takes energy from the motion: its
  mean power with the command's velocity is positive, since the weld's friction and the
  guides dissipate it (the resonator's spring force, in phase with position, adds none);
- the actuator gives that energy: A(``actuator_p1_pa`` - ``actuator_p2_pa``) times the
  velocity is positive;
- ``resonator_load_n`` is A1(``resonator_p1_pa`` - ``resonator_p2_pa``) (the contract).

On the synthetic plant the correlations are +1.00, +1.00, -0.99, +0.47 to +0.54, +0.96 to
+0.99 and +1.00 on healthy welds and welds with each fault FC1-FC4 (2026-12-24, 11 welds).
A correlation of the wrong sign beyond :data:`REVERSED_CORRELATION` is an error
(``reversed_channel``) that names the channel and the fix: ``sign = -1`` in the channel
map, or the C1 and C2 columns swapped. A channel without enough finite samples over the
hold is not judged here (the NaN and flat-channel checks speak for it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfwbatch.io.channel_map import ChannelMap, describe_column
from lfwbatch.io.phases import WeldPhases
from lfwbatch.io.problems import Problems
from lfwbatch.io.weld import Weld

#: A correlation of the wrong sign beyond this size is a reversed channel [1] (healthy
#: welds of the synthetic plant: 0.47 at the least, the force's power).
REVERSED_CORRELATION = 0.25
#: Fewer finite samples than this over the hold leave a relation unjudged.
MIN_SAMPLES = 64


@dataclass(frozen=True)
class Relation:
    """``channel`` (or the difference ``channel`` - ``minus``) against ``reference``:
    ``sign`` is the correlation's sign when both read as the contract says; ``velocity``
    takes the reference's time derivative (a power, not a position)."""

    channel: str
    reference: str
    sign: int
    why: str
    fix: str
    minus: str = ""
    velocity: bool = False
    reference_minus: str = ""


_MAP_SIGN = "set sign = -1 for {c} in the channel map (--channels; docs/channel-map.md)"
_SWAPPED = (
    "swap the C1 and C2 columns ({c} and {m}) in the channel map, or, if the transducers "
    "are wired the other way round, give both sign = -1 (--channels; docs/channel-map.md)"
)

RELATIONS: tuple[Relation, ...] = (
    Relation("position_m", "command_position_m", +1,
             "the position loop makes the axis follow its command", _MAP_SIGN),
    Relation("stroke_m", "command_position_m", +1,
             "the actuator rod moves with the axis", _MAP_SIGN),
    Relation("acceleration_m_s2", "command_position_m", -1,
             "a sinusoid's acceleration is against its position", _MAP_SIGN),
    Relation("force_n", "command_position_m", +1,
             "the load on the axis takes energy from the motion (the weld's friction "
             "dissipates it): its mean power with the velocity is positive", _MAP_SIGN,
             velocity=True),
    Relation("actuator_p1_pa", "command_position_m", +1,
             "the actuator drives the motion: A(P1 - P2) times the velocity is positive",
             _SWAPPED, minus="actuator_p2_pa", velocity=True),
    Relation("resonator_load_n", "resonator_p1_pa", +1,
             "the contract defines resonator_load_n as A1(P1 - P2)",
             "if the load reads the other way round, " + _MAP_SIGN + "; if the resonator's "
             "C1 and C2 pressure columns are swapped, swap them there",
             reference_minus="resonator_p2_pa"),
)  # fmt: skip


def _series(weld: Weld, name: str, minus: str) -> np.ndarray | None:
    if not weld.has(name) or (minus and not weld.has(minus)):
        return None
    return weld[name] - weld[minus] if minus else weld[name]


def correlation(weld: Weld, relation: Relation, span: tuple[float, float]) -> float | None:
    """The correlation [1] of ``relation``'s channel with its reference over ``span`` [s],
    or None when either lacks :data:`MIN_SAMPLES` finite samples there or does not vary."""
    x = _series(weld, relation.channel, relation.minus)
    ref = _series(weld, relation.reference, relation.reference_minus)
    if x is None or ref is None:
        return None
    if relation.velocity:
        ref = np.gradient(ref, weld.time_s)
    inside = (weld.time_s >= span[0]) & (weld.time_s < span[1]) & np.isfinite(x) & np.isfinite(ref)
    if inside.sum() < MIN_SAMPLES:
        return None
    a, b = x[inside] - x[inside].mean(), ref[inside] - ref[inside].mean()
    norm = float(np.sqrt(np.dot(a, a) * np.dot(b, b)))
    return float(np.dot(a, b) / norm) if norm > 0 else None


def check_signs(
    weld: Weld, phases: WeldPhases, problems: Problems, cmap: ChannelMap | None = None
) -> None:
    """Add a ``reversed_channel`` error to ``problems`` for every :data:`RELATIONS` entry
    whose correlation over the hold has the wrong sign beyond :data:`REVERSED_CORRELATION`."""
    span = (phases.span("conditioning")[0], phases.span("ramp_down")[0])
    for rel in RELATIONS:
        r = correlation(weld, rel, span)
        if r is None or r * rel.sign > -REVERSED_CORRELATION:
            continue
        against = (
            f"{rel.reference} - {rel.reference_minus}" if rel.reference_minus else rel.reference
        )
        against = f"the velocity of {against}" if rel.velocity else against
        what = f"{rel.channel} - {rel.minus}" if rel.minus else rel.channel
        problems.add(
            "reversed_channel",
            f"{what} reads with the opposite sign: its correlation with {against} over the "
            f"hold ({span[0]:.3g} to {span[1]:.3g} s) is {r:+.2f}, but {rel.why} (a sensor "
            "mounted the other way round, swapped columns, or an export with another sign "
            "convention)",
            rel.fix.format(c=rel.channel, m=rel.minus),
            where=describe_column(rel.channel, cmap),
        )
