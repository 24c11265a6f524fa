"""The synthetic archive's cases: which welds a case makes, on which components, when.

A case is a list of :class:`~lfwbatch.synth.generate.WeldSpec`. The root seed is split with
``SeedSequence.spawn``: one stream for the case (schedule, ids, the mixed case's choices)
and one per weld, so every weld is fixed by (seed, its index) whatever the number of jobs.
Welds run in production order: blocks of one component, blades of a blisk in a row, in
day shifts (06:00-22:00 local UK time, with its UTC offset) a few minutes apart.
"""

from __future__ import annotations

from datetime import date, datetime, timedelta, timezone

import numpy as np

from lfwbatch.errors import LfwError
from lfwbatch.machine import Machine
from lfwbatch.synth.effects import EFFECTS
from lfwbatch.synth.faults import FAULTS
from lfwbatch.synth.generate import WeldSpec
from lfwbatch.synth.moved import CASE as MOVED_CASE
from lfwbatch.synth.moved import moved_values
from lfwbatch.synth.wear import wear_schedule

DEFAULT_MACHINE_ID = "LF60-1"
BLADES_PER_BLISK = 24
#: Wear state of the last weld of a wear trend at magnitude 1 (the hold goes unstable
#: at about 0.8-1.0 on the sheet's components; see lfwbatch.synth.instability).
WEAR_END = 1.3
WEAR_TREND_COMPONENT = "blisk-a"
#: FC3 over a sequence: the first weld at half the magnitude, the last at 1.5 x.
FC3_GROWTH = (0.5, 1.5)
#: The mixed case: per weld up to this many effects, and a fault with this probability.
MIXED_MAX_EFFECTS = 2
MIXED_FAULT_PROBABILITY = 0.35
MIXED_MAGNITUDE = (0.6, 1.4)
SHIFT_HOURS = (6, 22)
WELD_GAP_MIN = (4.0, 9.0)
BLISK_CHANGE_MIN = (30.0, 60.0)
FIRST_DAY = date(2024, 1, 8)

CASES: dict[str, str] = {
    "nominal": "fault-free welds, no plant effect (machine spread and weld variation only)",
    **{f.name: f"{f.title}: {f.summary}" for f in FAULTS.values()},
    "wear-trend": "blisks on one machine whose valve A wears faster than B: the A/B flow "
    "mismatch grows until the load-control hold goes unstable",
    **{f"effect-{e.name}": e.summary for e in EFFECTS.values()},
    "mixed": "random plant effects and faults across components",
    MOVED_CASE: "fault-free welds on a plant whose assumed parameters (masses, pre-charges, "
    "flow gain, pilot, bulk modulus, leakage, friction) are moved 10-30 % from the sheet; "
    "true values in truth/case.json",
}


def _check_case(case: str) -> None:
    if case not in CASES:
        raise LfwError(f"unknown case {case!r}; valid: {', '.join(CASES)} (see --list)")


def uk_offset(moment: datetime) -> timedelta:
    """UTC offset of UK local time (BST from the last Sunday of March to the last Sunday of
    October, 01:00 UTC) for a naive UTC ``moment``."""

    def last_sunday(month: int) -> datetime:
        d = date(moment.year, month, 31)
        return datetime(d.year, d.month, d.day - (d.weekday() + 1) % 7, 1)

    return timedelta(hours=1) if last_sunday(3) <= moment < last_sunday(10) else timedelta(0)


def _schedule(
    n: int, blisk_starts: set[int], rng: np.random.Generator, blisks_per_day: float | None = None
) -> list[datetime]:
    """Start times (aware, UK local) of ``n`` welds in day shifts.

    With ``blisks_per_day``, blisk number ``b`` is welded on working day
    ``floor(b / blisks_per_day)`` (Monday to Friday), so a trend spans weeks; otherwise welds
    follow each other through the shifts."""
    first = FIRST_DAY + timedelta(days=int(rng.integers(0, 300)))
    local = datetime.combine(first, datetime.min.time())
    local = local.replace(hour=SHIFT_HOURS[0]) + timedelta(minutes=float(rng.uniform(5, 40)))
    out = []
    blisk = 0
    for i in range(n):
        if i > 0:
            gap = BLISK_CHANGE_MIN if i in blisk_starts else WELD_GAP_MIN
            local += timedelta(minutes=float(rng.uniform(*gap)))
        if i > 0 and i in blisk_starts and blisks_per_day:
            blisk += 1
            day = _working_day(first, int(blisk // blisks_per_day))
            if day > local.date():
                local = datetime.combine(day, datetime.min.time()).replace(hour=SHIFT_HOURS[0])
                local += timedelta(minutes=float(rng.uniform(5, 40)))
        if local.hour >= SHIFT_HOURS[1] or local.hour < SHIFT_HOURS[0]:
            day = local.date() + timedelta(days=1 if local.hour >= SHIFT_HOURS[1] else 0)
            local = datetime.combine(day, datetime.min.time()).replace(hour=SHIFT_HOURS[0])
            local += timedelta(minutes=float(rng.uniform(5, 40)))
        offset = uk_offset(local - timedelta(hours=1))  # offset from the local time (close)
        out.append(local.replace(tzinfo=timezone(offset), microsecond=0))
    return out


def _working_day(first: date, k: int) -> date:
    """The ``k``-th working day (Monday to Friday) from ``first`` (k = 0: ``first``)."""
    day = first
    while k > 0:
        day += timedelta(days=1)
        if day.weekday() < 5:
            k -= 1
    return day


def _start_temperature(moment: datetime, machine: Machine, rng: np.random.Generator) -> float:
    """Valve body temperature at the start of a weld [degC]: warming through the shift."""
    hours = moment.hour + moment.minute / 60.0 - SHIFT_HOURS[0]
    base = machine.thermal.valve_temperature - 3.0
    return float(base + 10.0 * (1.0 - np.exp(-max(hours, 0.0) / 1.5)) + rng.normal(0.0, 0.3))


def _components(case: str, n: int, machine: Machine, component: str | None) -> list[str]:
    if component is not None:
        machine.component(component)  # raises with the valid names
        return [component] * n
    if case == "wear-trend":
        name = (
            WEAR_TREND_COMPONENT
            if WEAR_TREND_COMPONENT in machine.components
            else next(iter(machine.components))
        )
        return [name] * n
    names = list(machine.components)
    block = -(-n // len(names))
    return [names[min(i // block, len(names) - 1)] for i in range(n)]


def _content(
    case: str, i: int, n: int, magnitude: float, onset_s: float | None, rng: np.random.Generator
) -> tuple[tuple, tuple, float | None]:
    """(effects, faults, wear) of weld ``i`` of ``n`` in ``case``."""
    if case in ("nominal", MOVED_CASE):
        return (), (), None
    if case.startswith("effect-"):
        return ((case.removeprefix("effect-"), magnitude),), (), None
    if case in FAULTS:
        m = magnitude
        if case == "fc3" and n > 1:
            m *= FC3_GROWTH[0] + (FC3_GROWTH[1] - FC3_GROWTH[0]) * i / (n - 1)
        return (), ((case, m, onset_s),), None
    if case == "wear-trend":
        return (), (), wear_schedule(i / (n - 1) if n > 1 else 1.0, magnitude * WEAR_END)
    # mixed
    k = int(rng.integers(0, MIXED_MAX_EFFECTS + 1))
    names = sorted(rng.choice(list(EFFECTS), size=k, replace=False)) if k else []
    effects = tuple((str(e), float(magnitude * rng.uniform(*MIXED_MAGNITUDE))) for e in names)
    faults: tuple = ()
    if rng.uniform() < MIXED_FAULT_PROBABILITY:
        f = str(rng.choice(list(FAULTS)))
        faults = ((f, float(magnitude * rng.uniform(*MIXED_MAGNITUDE)), onset_s),)
    return effects, faults, None


def case_specs(
    case: str,
    machine: Machine,
    *,
    n: int = 1,
    seed: int = 0,
    component: str | None = None,
    machine_id: str = DEFAULT_MACHINE_ID,
    magnitude: float = 1.0,
    onset_s: float | None = None,
    duration_scale: float = 1.0,
    blades_per_blisk: int = BLADES_PER_BLISK,
    blisks_per_day: float | None = None,
) -> list[WeldSpec]:
    """The ``n`` welds of ``case`` for root ``seed`` (see module docstring); with
    ``blisks_per_day`` the welds spread over working days at that production rate."""
    _check_case(case)
    if n < 1:
        raise LfwError(f"--n must be at least 1, got {n}")
    if not magnitude > 0:
        raise LfwError(f"--magnitude must be > 0, got {magnitude}")
    if not 0 < duration_scale <= 1:
        raise LfwError(f"duration_scale must be in (0, 1], got {duration_scale}")
    if blisks_per_day is not None and not blisks_per_day > 0:
        raise LfwError(f"--blisks-per-day must be > 0, got {blisks_per_day}")
    if blades_per_blisk < 1:
        raise LfwError(f"blades_per_blisk must be at least 1, got {blades_per_blisk}")
    if not machine_id or any(c in machine_id for c in "/\\") or ".." in machine_id:
        raise LfwError(f"--machine-id {machine_id!r} must be a plain name such as LF60-1")
    root = np.random.SeedSequence(seed)
    children = root.spawn(n + 1)
    rng = np.random.default_rng(children[0])
    comps = _components(case, n, machine, component)
    production = [machine.component(c).weld_kind == "production" for c in comps]
    blade = [0] * n
    serial: list[str | None] = [None] * n
    starts: set[int] = set()
    for i in range(n):
        new = i == 0 or comps[i] != comps[i - 1] or blade[i - 1] + 1 >= blades_per_blisk
        if new:
            starts.add(i)
        if production[i]:
            blade[i] = 0 if new or not production[i - 1] else blade[i - 1] + 1
            serial[i] = f"B{int(rng.integers(0, 10**6)):06d}" if new else serial[i - 1]
    moments = _schedule(n, starts, rng, blisks_per_day)
    moved = tuple(sorted(moved_values(machine, seed).items())) if case == MOVED_CASE else ()
    used: set[str] = set()
    specs = []
    for i in range(n):
        while True:
            weld_id = f"{machine_id}-{moments[i]:%Y%m%d}-{int(rng.integers(0, 10**8)):08d}"
            if weld_id not in used:
                used.add(weld_id)
                break
        effects, faults, wear = _content(case, i, n, magnitude, onset_s, rng)
        specs.append(
            WeldSpec(
                case=case,
                index=i,
                component=comps[i],
                machine_id=machine_id,
                weld_id=weld_id,
                started_at=moments[i].isoformat(),
                entropy=tuple(int(x) for x in children[i + 1].generate_state(4)),
                blisk_serial=serial[i],
                blade_index=blade[i] if production[i] else None,
                effects=effects,
                faults=faults,
                wear=wear,
                start_temperature_c=_start_temperature(moments[i], machine, rng),
                duration_scale=duration_scale,
                moved=moved,
            )
        )
    return specs
