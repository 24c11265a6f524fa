"""The thesis's four LF60 faults (6.1.2), made by their physical causes inside the closed loop.

- FC1, a faulty relief valve: the supply pressure at the valve manifold dips periodically
  (relief-valve chatter) from the start of welding (ramp up) to the forging hold;
- FC2, worn in-plane valves: both 4th-stage spools worn to a small underlap with enlarged
  clearances (a higher flow gain), so the load-control loop near null loses its gain margin
  and the in-plane force oscillates in the forging hold (a limit cycle a few kN in size,
  bounded by the underlap);
- FC3, a loose wire on the servo-drive path to the valves: intermittent bursts of a
  low-frequency signal added to the valves' input in the forging hold; the load loop fights
  it (``servo_drive`` responds) and the axis moves by tens of um;
- FC4, a loose connection in the position feedback: short random spikes of a few tenths of
  a mm during oscillation; the position loop reacts, so the spike propagates through the
  drive, spools, pressures, force and acceleration.

Every fault has a magnitude (1 = the defaults of issue 4) and an onset; :func:`plan_faults`
turns them into the plant's inputs (supply pressure, ``aux`` columns, ``ep`` entries) and
the truth to record.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfwbatch.errors import LfwError
from lfwbatch.synth.plant import AUX_DRIVE, AUX_POSITION, N_AUX


@dataclass(frozen=True)
class Fault:
    """One fault of thesis 6.1.2: where it acts (``window``: ``oscillation`` = ramp up to the
    end of ramp down, or ``forging``) and the channel its footprint is measured on."""

    name: str
    title: str
    summary: str
    window: str
    footprint: str


FAULTS: dict[str, Fault] = {
    f.name: f
    for f in (
        Fault(
            "fc1",
            "start-up oscillation (faulty relief valve)",
            "supply pressure dips of 15 bar (relief-valve chatter, 8-15 Hz) from ramp up to forging",
            "oscillation",
            "position_m",
        ),
        Fault(
            "fc2",
            "force holding oscillation (worn in-plane valves)",
            "both 4th-stage spools worn to an underlap: a force limit cycle of a few kN in forging",
            "forging",
            "force_n",
        ),
        Fault(
            "fc3",
            "low-frequency holding oscillation (loose wire)",
            "bursts of a 3-6 Hz signal on the valve drive in forging: ~30 um of position",
            "forging",
            "position_m",
        ),
        Fault(
            "fc4",
            "random spike (loose connection)",
            "2-5 spikes of 0.2-0.4 mm, 2-5 ms, on the position feedback during oscillation",
            "oscillation",
            "position_m",
        ),
    )
}

#: FC1: peak supply-pressure dip at magnitude 1 [Pa] (issue 4: of the order of 10-20 bar).
FC1_DIP_PA = 15e5
FC1_FREQUENCY_HZ = (8.0, 15.0)
#: FC2: (underlap as a fraction of the 4th-stage half stroke at magnitude 1, flow-gain rise)
#: per component, from scans of the plant's load-control hold over 10 welds each
#: (docs/synth.md): the underlap bounds the limit cycle (a few kN), the flow-gain rise
#: (enlarged clearances) is the smallest that destabilises the hold in (nearly) every weld.
#: The plate's hold is the most robust: there FC2 shows in about 8 welds of 10.
#: Components not listed use ``blisk-a``'s.
FC2_WEAR: dict[str, tuple[float, float]] = {
    "blisk-a": (1.5e-4, 0.60),
    "blisk-b": (2e-4, 0.45),
    "blisk-c": (2e-4, 0.45),
    "cap": (2e-4, 0.45),
    "plate": (2e-4, 0.80),
}
#: FC3: valve-drive amplitude at magnitude 1 and 5 Hz [normalised drive], giving about
#: 30 um of position on blisk-a; scaled by 5 Hz / f so the position amplitude stays similar.
FC3_DRIVE = 3.3e-3
FC3_FREQUENCY_HZ = (3.0, 6.0)
FC3_BURSTS = (1, 3)
FC3_BURST_S = (0.3, 0.8)
#: FC4: spike height at magnitude 1 [m], width [s] and count per weld.
FC4_HEIGHT_M = (2e-4, 4e-4)
FC4_WIDTH_S = (2e-3, 5e-3)
FC4_COUNT = (2, 5)
EDGE_S = 0.02  # raised-cosine edges of the FC1 and FC3 envelopes [s]


def fault(name: str) -> Fault:
    """The fault named ``name``; a miss names the valid choices."""
    try:
        return FAULTS[name]
    except KeyError:
        raise LfwError(f"unknown fault {name!r}; valid: {', '.join(FAULTS)}") from None


def fc2_wear(component: str) -> tuple[float, float]:
    """(underlap fraction, flow-gain rise) of worn valves at magnitude 1 for ``component``."""
    return FC2_WEAR.get(component, FC2_WEAR["blisk-a"])


def fault_window(name: str, phases: Mapping[str, tuple[float, float]]) -> tuple[float, float]:
    """(start, end) [s] of the phase span where fault ``name`` acts."""
    if fault(name).window == "forging":
        return phases["forging"]
    return phases["ramp_up"][0], phases["ramp_down"][1]


def envelope(t: np.ndarray, start: float, end: float, edge_s: float = EDGE_S) -> np.ndarray:
    """1 on [start, end] with raised-cosine edges of ``edge_s`` [s] inside, 0 elsewhere."""
    rise = np.clip((t - start) / edge_s, 0.0, 1.0)
    fall = np.clip((end - t) / edge_s, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * np.minimum(rise, fall))


@dataclass
class FaultInputs:
    """What the faults of one weld put into the plant, and their truth."""

    supply_delta_pa: np.ndarray
    aux: np.ndarray
    ep_values: dict[str, float] = field(default_factory=dict)
    truth: list[dict[str, Any]] = field(default_factory=list)


def _fc1(t, start, end, magnitude, rng, out: FaultInputs) -> dict[str, Any]:
    f = rng.uniform(*FC1_FREQUENCY_HZ)
    phase = rng.uniform(0.0, 2.0 * np.pi)
    f_mod = rng.uniform(0.3, 1.0)  # slow modulation of the chatter's depth [Hz]
    depth = 0.85 + 0.15 * np.sin(2.0 * np.pi * f_mod * (t - start) + rng.uniform(0, 2 * np.pi))
    dip = FC1_DIP_PA * magnitude
    chatter = 0.5 - 0.5 * np.cos(2.0 * np.pi * f * (t - start) + phase)
    out.supply_delta_pa -= dip * depth * chatter * envelope(t, start, end)
    return {"dip_pa": dip, "chatter_frequency_hz": f}


def _fc2(component: str, magnitude: float, out: FaultInputs) -> dict[str, Any]:
    underlap, gain = fc2_wear(component)
    values = {
        "lap_a": -underlap * magnitude,
        "lap_b": -underlap * magnitude,
        "flow_gain_a": gain,
        "flow_gain_b": gain,
    }
    out.ep_values.update(values)
    return {"underlap_fraction": underlap * magnitude, "flow_gain_rise": gain}


def _fc3(t, start, end, magnitude, rng, out: FaultInputs) -> dict[str, Any]:
    f = rng.uniform(*FC3_FREQUENCY_HZ)
    amplitude = FC3_DRIVE * magnitude * 5.0 / f
    n = int(rng.integers(FC3_BURSTS[0], FC3_BURSTS[1] + 1))
    span = end - start
    bursts = []
    for i in range(n):  # one burst per equal slot of the window, placed at random in it
        lo = start + span * i / n
        length = min(rng.uniform(*FC3_BURST_S), span / n)
        b0 = lo + rng.uniform(0.0, span / n - length)
        bursts.append((b0, b0 + length))
    env = sum(envelope(t, b0, b1, min(EDGE_S * 3, (b1 - b0) / 3)) for b0, b1 in bursts)
    phase = rng.uniform(0.0, 2.0 * np.pi)
    out.aux[:, AUX_DRIVE] += amplitude * env * np.sin(2.0 * np.pi * f * t + phase)
    return {
        "drive_amplitude": amplitude,
        "frequency_hz": f,
        "bursts_s": [[float(a), float(b)] for a, b in bursts],
    }


def _fc4(t, start, end, magnitude, rng, out: FaultInputs) -> dict[str, Any]:
    n = int(rng.integers(FC4_COUNT[0], FC4_COUNT[1] + 1))
    times = np.sort(rng.uniform(start + 0.05, end - 0.05, n))
    spikes = []
    for t0 in times:
        height = rng.uniform(*FC4_HEIGHT_M) * magnitude * rng.choice((-1.0, 1.0))
        width = rng.uniform(*FC4_WIDTH_S)
        on = (t >= t0) & (t < t0 + width)
        out.aux[on, AUX_POSITION] += height
        spikes.append({"time_s": float(t0), "height_m": float(height), "width_s": float(width)})
    return {"spikes": spikes}


def plan_faults(
    faults: Mapping[str, tuple[float, float | None]],
    component: str,
    phases: Mapping[str, tuple[float, float]],
    t_ctrl: np.ndarray,
    rng: np.random.Generator,
) -> FaultInputs:
    """Plant inputs for ``faults`` (name -> (magnitude, onset [s] or None for the start of
    its window)) on the controller grid ``t_ctrl`` [s] of one weld with true ``phases``."""
    out = FaultInputs(np.zeros(len(t_ctrl)), np.zeros((len(t_ctrl), N_AUX)))
    for name in sorted(faults):
        magnitude, onset = faults[name]
        start, end = fault_window(name, phases)
        if onset is not None:
            if name != "fc2" and float(onset) >= end:  # fc2 spans the whole weld
                raise LfwError(
                    f"--onset {float(onset):g} s is past the end of {name}'s window in this weld "
                    f"({start:.3f}-{end:.3f} s): the weld would hold no fault; give an onset "
                    "before the window's end, or none (the window's start)"
                )
            start = min(max(float(onset), start), end)
        if name == "fc1":
            params = _fc1(t_ctrl, start, end, magnitude, rng, out)
        elif name == "fc2":
            params = _fc2(component, magnitude, out)
            start, end = 0.0, float(t_ctrl[-1])
        elif name == "fc3":
            params = _fc3(t_ctrl, start, end, magnitude, rng, out)
        elif name == "fc4":
            params = _fc4(t_ctrl, start, end, magnitude, rng, out)
        else:
            fault(name)  # raises with the valid names
        out.truth.append(
            {
                "name": name,
                "title": FAULTS[name].title,
                "magnitude": float(magnitude),
                "onset_s": float(start),
                "end_s": float(end),
                "parameters": params,
            }
        )
    return out
