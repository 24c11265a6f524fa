"""The candidate physics: each entry a model term (:mod:`lfwbatch.sim.terms`) with what a
hydraulics engineer needs to recognise it.

A :class:`Candidate` names its effect id (the stable kebab-case id of the findings), the
term it switches on, the model parameters it fits (the sheet's ``section.key`` names or the
term's own ``terms.ID.key``, SI) with bounds and a probe value (the small value at which
its signature is computed), a plain-words explanation and what tells it apart from the
others. Its signature itself is never typed in: :mod:`lfwbatch.discover.explain` simulates
the term at its probe value. :func:`library` keeps the candidates whose term the registry
holds, so a new term slots in by adding its entry here.
"""

from __future__ import annotations

from dataclasses import dataclass

from lfwbatch.sim.terms import TERMS


@dataclass(frozen=True)
class Fitted:
    """One fitted parameter of a candidate: model name, SI unit, bounds and probe [SI];
    ``tied`` names take the same value (both lands of a spool)."""

    name: str
    unit: str
    low: float
    high: float
    probe: float
    tied: tuple[str, ...] = ()

    def values(self, v: float) -> dict[str, float]:
        """The model values [SI] this parameter at ``v`` sets."""
        return {n: float(v) for n in (self.name, *self.tied)}


@dataclass(frozen=True)
class Candidate:
    """A candidate physics effect (see module docstring); ``params[0]`` is its magnitude."""

    effect: str
    term: str
    params: tuple[Fitted, ...]
    explanation: str
    tells_apart: str
    #: Effect ids by the sign of the fitted magnitude (spool lap: overlap / underlap).
    by_sign: tuple[str, str] | None = None

    def effect_for(self, magnitude: float) -> str:
        """The effect id for a fitted ``magnitude`` (its sign where that names it)."""
        if self.by_sign is None:
            return self.effect
        return self.by_sign[0] if magnitude >= 0 else self.by_sign[1]


CANDIDATES: tuple[Candidate, ...] = (
    Candidate(
        "spool-underlap",
        "spool-lap",
        (Fitted("fourth_stage.overlap", "%", -3.0, 3.0, -0.3),),
        "the 4th-stage spools are not critically centred: an overlap leaves a dead band at "
        "null, an underlap lets oil through both lands near null (null leakage)",
        "acts only near spool null: at the direction reversals of the stroke, in the valve "
        "spool and actuator pressures, not at high velocity",
        by_sign=("spool-overlap", "spool-underlap"),
    ),
    Candidate(
        "valve-hysteresis",
        "valve-hysteresis",
        (Fitted("third_stage.hysteresis", "%", 0.0, 5.0, 0.3),),
        "the servo valves answer a reversal of their drive only after a play (hysteresis "
        "of the valve input)",
        "a phase lag of the spool behind the servo drive that does not grow with frequency, "
        "an amplitude-independent delay of the motion at reversals",
    ),
    Candidate(
        "flow-force",
        "flow-force",
        (
            Fitted(
                "fourth_stage.flow_force_per_land_1",
                "N/Pa",
                0.0,
                4e-3,
                2e-4,
                ("fourth_stage.flow_force_per_land_2",),
            ),  # fmt: skip
        ),
        "steady axial flow forces on the 4th-stage spools pull them towards closing, in "
        "proportion to opening and pressure drop",
        "the spool position falls short of its command most where opening and pressure "
        "drop are both large (high velocity), with the pressures nearly unchanged",
    ),
    Candidate(
        "supply-pressure-drop",
        "supply-drop",
        (
            Fitted("supply.supply_pressure_drop", "Pa", 0.0, 1.5e7, 5e5),
            Fitted("terms.supply-drop.time_constant", "s", 2e-4, 2e-2, 2e-3),
        ),
        "the supply pressure at the valves sags under the actuator's flow demand "
        "(accumulator and supply line)",
        "the actuator pressures lose their peaks at high velocity (high flow) on both "
        "sides alike; the supply channel dips at twice the weld frequency",
    ),
    Candidate(
        "seal-friction",
        "seal-friction",
        (
            Fitted("terms.seal-friction.coulomb_n", "N", 0.0, 5e4, 500.0),
            Fitted("terms.seal-friction.viscous_n_s_m", "N s/m", 0.0, 1e5, 500.0),
        ),
        "the actuator piston seals rub: a Coulomb force that flips with the direction of "
        "motion plus a viscous part",
        "a force step at every direction reversal of the stroke and a loss in phase with "
        "velocity: the actuator pressure difference exceeds what the load needs, the "
        "resonator and the cage positions barely change",
    ),
    Candidate(
        "sensor-offset",
        "sensor-offset",
        (
            Fitted("terms.sensor-offset.resonator_x1_m", "m", -5e-3, 5e-3, 2e-5),
            Fitted("terms.sensor-offset.resonator_x2_m", "m", -5e-3, 5e-3, 2e-5),
        ),
        "the nitrogen-piston position transducers read a constant zero error",
        "a constant offset of a position channel in every phase, with every other signal unchanged",
    ),
    Candidate(
        "actuator-leakage",
        "actuator-leakage",
        (Fitted("actuator.cross_port_bleed", "m^3/s/Pa^0.5", 0.0, 1e-5, 2e-8),),
        "oil bleeds across the actuator piston from one chamber to the other (a worn seal "
        "or a bleed orifice)",
        "more valve opening for the same motion: the spools and the servo drive grow in "
        "amplitude with the pressure difference, the motion itself is kept by the loop",
    ),
    Candidate(
        "resonator-piston-friction",
        "resonator-piston-friction",
        (
            Fitted("terms.resonator-piston-friction.piston_coulomb_n", "N", 0.0, 2e4, 100.0),
            Fitted("terms.resonator-piston-friction.nitrogen_coulomb_n", "N", 0.0, 5e3, 100.0),
        ),
        "the resonator's main piston and the nitrogen pistons rub in their bores "
        "(Coulomb friction)",
        "the weld force and the resonator load change at the direction reversals, the "
        "nitrogen-piston positions lag; the actuator side follows only through the load",
    ),
    Candidate(
        "weld-friction-hysteresis",
        "weld-friction-hysteresis",
        (Fitted("terms.weld-friction-hysteresis.lag_s", "s", 0.0, 5e-3, 5e-5),),
        "the weld's friction follows the sliding velocity with a lag (frictional memory), "
        "so it differs between acceleration and deceleration",
        "only while the parts rub (conditioning, burn-off): a phase error of the force at "
        "the weld frequency, nothing in contact or forging",
    ),
    Candidate(
        "spool-friction",
        "spool-friction",
        (
            Fitted("fourth_stage.viscous_friction", "N s/m", 0.0, 1e5, 100.0),
            Fitted("third_stage.viscous_friction", "N s/m", 0.0, 5e3, 5.0),
        ),
        "the valve spools (3rd and 4th stage) meet viscous friction, which slows them",
        "the spool positions lag their drive more as frequency and amplitude grow; the "
        "pressures and motion change only through the slower valve",
    ),
    Candidate(
        "structural-compliance",
        "structural-compliance",
        (Fitted("terms.structural-compliance.compliance_m_n", "m/N", 0.0, 1e-8, 1e-10),),
        "the actuator rod, its joint to the inner cage and the frame are not rigid: rod and "
        "cage move as two masses on a spring, with a mode that rings at reversals",
        "the actuator LVDT (on the rod) and the position transducer (on the cage) part by "
        "an amount that follows the force; acceleration and force ring at the rod-cage "
        "mode after each reversal; the valves and pressures barely change",
    ),
    Candidate(
        "pressure-sensor-lag",
        "pressure-sensor-lag",
        (Fitted("terms.pressure-sensor-lag.tau_s", "s", 0.0, 5e-3, 5e-5),),
        "the pressure transducers answer with a first-order lag",
        "every pressure channel (and the load made from them) lags by the same time at "
        "the weld frequency, with amplitude and the motion unchanged",
    ),
)


def library() -> tuple[Candidate, ...]:
    """The candidates whose term is registered (:data:`lfwbatch.sim.terms.TERMS`)."""
    return tuple(c for c in CANDIDATES if c.term in TERMS)


def candidate(effect_or_term: str) -> Candidate:
    """The candidate with this effect or term id; a miss names the valid ones."""
    from lfwbatch.errors import LfwError

    for c in library():
        if effect_or_term in (c.effect, c.term):
            return c
    raise LfwError(
        f"unknown candidate {effect_or_term!r}; valid: {', '.join(c.effect for c in library())}"
    )
