"""Which sheet values calibration may fit, their bounds, and their scaling to order one.

Parameters are named by the sheet's own ``section.key`` (``mechanics.friction_constant``),
``components.NAME.key`` for a number of a component's recipe (the nitrogen pre-charge
``components.blisk-a.resonator_precharge_pa``, which the sheet sets per component), or
``terms.ID.key`` for a model term's own parameter (:mod:`lfwbatch.sim.terms`), and hold SI
values. The optimiser sees ``x = value / scale``, so every parameter is of order one
whatever its unit (a leakage of 1e-11 m^3/s/Pa and a mass of 480 kg alike): the scale is
the prior's magnitude, or, for a prior of zero (a term's parameter off by default, the
position feedback's gain error), the larger magnitude of its bounds. The identifiability
rules read a parameter's size in these units: |x| where the prior is not zero, 1 (its
bound) where it is, so "off by 15 %" is 15 % of the bound there
(:func:`lfwbatch.calibrate.identifiability.assess`, ``zero_prior``).

Bounds: an entry may carry ``bounds = [low, high]`` in its own unit; a term's parameter has
its term's (:class:`lfwbatch.sim.terms.Param`); otherwise :data:`DEFAULT_BOUNDS` (a factor
of 2 either way of the prior), wide enough for the "tens of percent" a real machine
departs from its sheet and narrow enough to keep the model in its physical range (a
halved bulk modulus still runs).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from lfwbatch.errors import LfwError, MachineSheetError
from lfwbatch.machine import Machine
from lfwbatch.sim.terms import get_term, param

#: The sheet's assumed entries that the model reads (lfwbatch/machine/lf60.toml says which),
#: with what they are: the default candidates. Pre-charges are added per component welded.
CANDIDATES: dict[str, str] = {
    "mechanics.inner_cage_tooling_mass": "cage and tooling mass",
    "mechanics.friction_constant": "guide friction",
    "fluid.bulk_modulus": "oil bulk modulus",
    "pilot.flow_constant": "pilot valve flow gain",
    "pilot.natural_frequency": "pilot spool natural frequency",
    "pilot.damping_ratio": "pilot spool damping",
    "pilot.delay": "pilot transport delay",
    "third_stage.flow_constant": "3rd-stage flow gain",
    "third_stage.leakage": "3rd-stage spool leakage",
    "fourth_stage.flow_constant": "4th-stage flow gain (valves A and B)",
    "fourth_stage.leakage": "4th-stage cross-piston leakage",
    "actuator.cross_piston_leakage": "actuator cross-piston leakage",
    "resonator.cross_piston_leakage": "resonator cross-piston leakage",
    "weld.mu_max": "weld friction, peak coefficient",
    "weld.v0": "weld friction, velocity of the peak",
    "weld.mu_floor": "weld friction, floor coefficient",
    "weld.falling_slope": "weld friction, falling slope",
}
#: Model terms' own parameters calibration knows, fitted on request (``--params
#: +NAME`` adds one to the default set). They are no sheet entries (a term's parameter is
#: 0 until a sheet names it) but errors every machine has: the position transducer is the
#: controller's feedback, so its gain error scales the whole motion, and without it the
#: fit made up for the moved plant's -0.079 % with a bulk modulus 0.35 % stiff. Not in the
#: default set, measured on the moved plant (docs/calibrate.md, "Benchmark"): with it the
#: bulk modulus lands on the truth and the acceleration's error falls by 17-19 %, but the
#: gain itself ends at about half the truth with an interval that misses it (the recorded
#: channels' own calibration errors, which no model entry holds, pull it), the pilot
#: group takes another path (damping 14 % off) and the fit took 2136 model runs, not 990.
TERM_CANDIDATES: dict[str, str] = {
    "terms.sensor-gain.position_gain": "cage position feedback, gain error",
}
#: ``--params`` entries starting with this are added to the default set.
ADD = "+"
PRECHARGE_KEY = "resonator_precharge_pa"
#: ``components.*.KEY`` in ``--params`` means KEY of every component welded.
WILDCARD = "components.*."
#: Default bounds as factors of the prior (low, high).
DEFAULT_BOUNDS = (0.5, 2.0)
#: SI unit of a component number from its name's suffix (the recipe's naming rule).
_SUFFIX_UNITS = (
    ("_pa", "Pa"),
    ("_m2", "m^2"),
    ("_hz", "Hz"),
    ("_n", "N"),
    ("_s", "s"),
    ("_m", "m"),
)


@dataclass(frozen=True)
class Parameter:
    """One fitted value: ``prior``, ``lower``, ``upper`` [SI, ``unit``]; ``to_own`` converts
    an SI value to the entry's own unit (the unit its sheet entry quotes)."""

    name: str
    prior: float
    lower: float
    upper: float
    unit: str
    own_unit: str
    to_own: float
    label: str = ""

    @property
    def scale(self) -> float:
        """The SI value of x = 1 (:func:`scale_of`)."""
        return scale_of(self.prior, self.lower, self.upper)

    def x(self, value: float) -> float:
        return value / self.scale

    def value(self, x: float) -> float:
        return float(x) * self.scale


def scale_of(prior: float, lower: float, upper: float) -> float:
    """The SI value of x = 1: the prior's magnitude, or the bounds' for a zero prior."""
    return abs(prior) if prior != 0 else max(abs(lower), abs(upper))


def _entry(machine: Machine, name: str) -> tuple[float, str, str, float, list | None]:
    """(SI value, SI unit, own unit, own/SI factor, bounds in own unit) of ``name``."""
    section, _, key = name.partition(".")
    if section == "terms":  # a term's parameter: the sheet's entry if it names it
        term_id, _, field = key.partition(".")
        try:
            prm = param(get_term(term_id), field)
        except MachineSheetError:
            raise KeyError(name) from None
        entry = machine.raw.get("terms", {}).get(term_id, {}).get(field)
        if not isinstance(entry, dict):
            return prm.default, prm.unit, prm.unit, 1.0, [prm.low, prm.high]
        si, unit, own_unit, factor, bounds = _own(entry)
        return si, unit, own_unit, factor, bounds or [prm.low * factor, prm.high * factor]
    if section == "components":
        comp, _, field = key.rpartition(".")
        table = machine.raw.get("components", {}).get(comp)
        value = None if not isinstance(table, dict) else table.get(field)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise KeyError(name)
        unit = next((u for suffix, u in _SUFFIX_UNITS if field.endswith(suffix)), "1")
        return float(value), unit, unit, 1.0, None
    entry = machine.raw.get(section, {}).get(key)
    if section in ("meta", "components") or not isinstance(entry, dict):
        raise KeyError(name)
    return _own(entry)


def _own(entry: dict) -> tuple[float, str, str, float, list | None]:
    """(SI value, SI unit, own unit, own/SI factor, bounds in own unit) of a sheet entry."""
    si = float(entry["value_si"] if "value_si" in entry else entry["value"])
    own = float(entry["value"])
    factor = own / si if si != 0 and "value_si" in entry else 1.0
    return si, entry.get("unit_si", entry["unit"]), entry["unit"], factor, entry.get("bounds")


def expand(names: Iterable[str], components: Collection[str]) -> list[str]:
    """``names`` with ``components.*.KEY`` replaced by KEY of each of ``components``."""
    out: list[str] = []
    for name in names:
        if name.startswith(WILDCARD):
            out += [f"components.{c}.{name[len(WILDCARD) :]}" for c in sorted(components)]
        else:
            out.append(name)
    return list(dict.fromkeys(out))


def default_names(components: Collection[str]) -> list[str]:
    """The default candidates for welds of ``components``."""
    return expand([*CANDIDATES, WILDCARD + PRECHARGE_KEY], components)


def requested(names: Sequence[str] | None, components: Collection[str]) -> list[str]:
    """The names ``--params`` asks for: the default set for None; else the plain names,
    or the default set where every name is given as ``+NAME``, with those added."""
    if names is None:
        return default_names(components)
    plain = [n for n in names if not n.startswith(ADD)]
    extra = [n[len(ADD) :] for n in names if n.startswith(ADD)]
    base = default_names(components) if extra and not plain else plain
    return expand([*base, *extra], components)


def resolve(machine: Machine, names: Iterable[str], components: Collection[str]) -> list[Parameter]:
    """The :class:`Parameter` of each name (a miss names the valid choices, all at once).

    A pre-charge of a component that none of the welds is of cannot be informed by them
    and is refused, as is a zero prior without bounds (it cannot be scaled: give the entry
    a value or bounds).
    """
    params, unknown, problems, sheet = [], [], [], []
    for name in expand(names, components):
        try:
            si, unit, own_unit, factor, bounds = _entry(machine, name)
        except KeyError:
            unknown.append(name)
            continue
        if name.startswith("components."):
            comp = name.split(".")[1]
            if comp not in components:
                problems.append(f"{name}: no weld of component {comp!r} in the set")
                continue
        if not math.isfinite(si) or (si == 0 and bounds is None):
            sheet.append(
                f"{name}: prior is {si}; a zero prior cannot be scaled without bounds "
                "(give the entry bounds = [low, high])"
            )
            continue
        lower, upper = sorted(si * f for f in DEFAULT_BOUNDS)
        if bounds is not None:
            ok = isinstance(bounds, list) and len(bounds) == 2
            ok = ok and all(isinstance(b, int | float) and not isinstance(b, bool) for b in bounds)
            if not ok or not bounds[0] < si * factor < bounds[1]:
                sheet.append(
                    f"{name}: bounds = {bounds!r} must be [low, high] in {own_unit} with low < "
                    f"{si * factor:g} (the value) < high; correct them in the sheet"
                )
                continue
            lower, upper = bounds[0] / factor, bounds[1] / factor
        label = {**CANDIDATES, **TERM_CANDIDATES}.get(
            name, "nitrogen pre-charge" if PRECHARGE_KEY in name else ""
        )
        params.append(Parameter(name, si, lower, upper, unit, own_unit, factor, label))
    if unknown:
        problems.append(
            f"unknown parameter(s) {', '.join(unknown)}: name a number of the machine sheet as "
            f"section.key, components.NAME.key (components.*.KEY for every component) or "
            f"terms.ID.key ({', '.join(TERM_CANDIDATES)}); +NAME adds NAME to the defaults, "
            f"which are {', '.join(CANDIDATES)}, {WILDCARD}{PRECHARGE_KEY}"
        )
    messages = ["--params: " + "; ".join(problems)] if problems else []
    if sheet:  # the sheet's entries, not the names asked for (the default set has no --params)
        messages.append(f"machine sheet {machine.source}: " + "; ".join(sheet))
    if messages:
        raise (LfwError if problems else MachineSheetError)("; ".join(messages))
    return params


def x_bounds(params: list[Parameter]) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the scaled vector."""
    return (
        np.array([p.x(p.lower) for p in params]),
        np.array([p.x(p.upper) for p in params]),
    )
