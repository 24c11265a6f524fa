"""Draw the footprint of every plant effect and fault of ``lfwbatch synth`` (docs/synth.md).

Run from the repository root: ``python docs/make_synth_plots.py``. For one blisk-a weld
(seed 7) it simulates the plant without and with each effect and each fault, writes
``docs/synth-<subject>.png`` (the footprint channel with and without, and the change beside
3x the sensor noise) and prints the footprint table of docs/synth.md.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lfwbatch.machine import load_machine  # noqa: E402
from lfwbatch.synth.cases import case_specs  # noqa: E402
from lfwbatch.synth.effects import EFFECTS  # noqa: E402
from lfwbatch.synth.faults import FAULTS  # noqa: E402
from lfwbatch.synth.footprint import footprint, span, with_derived  # noqa: E402
from lfwbatch.synth.generate import simulate  # noqa: E402

HERE = Path(__file__).parent
UNITS = {"_m": ("mm", 1e3), "_n": ("kN", 1e-3), "_pa": ("bar", 1e-5), "_m_s2": ("m/s²", 1.0)}


def unit(channel: str) -> tuple[str, float]:
    for suffix in ("_m_s2", "_pa", "_n", "_m"):
        if channel.endswith(suffix) or (suffix == "_n" and channel == "force_balance"):
            return UNITS[suffix]
    if channel == "stroke_minus_position":
        return UNITS["_m"]
    return "1", 1.0


def zoom(sim, window: str, base, other, channel: str) -> tuple[float, float]:
    """A few cycles where the change is largest."""
    t = sim.time_s
    t0, t1 = span(sim, window)
    d = np.abs(other[channel] - base[channel])
    d[(t < t0) | (t >= t1)] = 0.0
    centre = float(t[int(np.argmax(d))])
    width = 0.6 if window == "forging" else 0.08
    return max(centre - width / 2, t0), min(centre + width / 2, t1)


def plot(subject: str, title: str, window: str, channel: str, base_sim, sim, machine) -> None:
    fp = footprint(base_sim, sim, machine, window)
    base = with_derived(base_sim.clean, machine)
    other = with_derived(sim.clean, machine)
    label, k = unit(channel)
    t = sim.time_s
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(8, 5.2), constrained_layout=True)
    z0, z1 = zoom(sim, window, base, other, channel)
    w = (t >= z0) & (t <= z1)
    ax0.plot(t[w], base[channel][w] * k, color="0.55", lw=1.2, label="without")
    ax0.plot(t[w], other[channel][w] * k, color="C3", lw=0.9, label="with")
    ax0.set_ylabel(f"{channel} [{label}]")
    ax0.set_title(f"{title}: {channel}, zoomed", fontsize=10)
    ax0.legend(fontsize=8, loc="upper right")
    t0, t1 = span(sim, window)
    w = (t >= t0 - 0.1) & (t < t1 + 0.1)
    ax1.plot(t[w], (other[channel] - base[channel])[w] * k, color="C3", lw=0.6)
    noise = 3 * fp.noise[channel] * k
    ax1.axhspan(-noise, noise, color="C0", alpha=0.2, label="±3 × sensor noise")
    ax1.axvspan(t0, t1, color="0.9", zorder=-1)
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel(f"change [{label}]")
    ax1.set_title(
        f"change: rms {fp.change[channel] * k:.3g} {label} = {fp.above_noise(channel):.1f} × noise"
        f" = {100 * fp.of_scale(channel):.1f} % of the oscillation std ({window})",
        fontsize=9,
    )
    ax1.legend(fontsize=8, loc="upper right")
    fig.savefig(HERE / f"synth-{subject}.png", dpi=90)
    plt.close(fig)
    most = fp.most_affected()
    print(
        f"| {subject} | {channel} | {fp.change[channel] * k:.3g} {label} | "
        f"{fp.above_noise(channel):.1f} | {100 * fp.of_scale(channel):.1f} % | "
        f"{most} ({fp.above_noise(most):.1f}, {100 * fp.of_scale(most):.1f} %) | "
        f"{fp.above_noise('servo_drive'):.0f} |"
    )


def main() -> None:
    machine = load_machine()
    spec = case_specs("nominal", machine, n=1, seed=7, component="blisk-a")[0]
    base = simulate(spec, machine)
    print("| subject | footprint channel | rms change | × noise | of osc. std | most affected "
          "(× noise, of std) | servo_drive × quantisation |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for e in EFFECTS.values():
        sim = simulate(dataclasses.replace(spec, effects=((e.name, 1.0),)), machine)
        plot(f"effect-{e.name}", e.name, "oscillation", e.footprint, base, sim, machine)
    for f in FAULTS.values():
        sim = simulate(dataclasses.replace(spec, faults=((f.name, 1.0, None),)), machine)
        plot(f.name, f"{f.name.upper()} {f.title}", f.window, f.footprint, base, sim, machine)


if __name__ == "__main__":
    main()
