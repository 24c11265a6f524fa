"""The 4th-stage sub-model (thesis 5.3, 6.4, eqs 28-31): valve A and B flows from a recording.

The thesis isolated the two 4th-stage valves from the full model: the recorded spool
positions ``valve_a_spool_m`` / ``valve_b_spool_m``, the actuator chamber pressures and the
supply and return pressures go through each valve's orifice equations, and the difference
of the flows into chamber C1, ``Q1B - Q1A``, is what grew before the LF60's instability
(figure 48). The orifice law is the model's own (:func:`lfwbatch.sim.hydraulics.four_way_flows`,
signed regularised square roots), so the sub-model and the full model never disagree on it.

Supply pressure: the recording's ``supply_pressure_pa`` where present (it is measured at the
valve manifold), the sheet's otherwise; return pressure: the sheet's. Valve parameters come
from :func:`valve_parameters`, the one place that reads them from the sheet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from lfwbatch.channels import OSCILLATION
from lfwbatch.dsp.analytic import quadrature
from lfwbatch.errors import RecordingError
from lfwbatch.io.phases import detect_phases
from lfwbatch.io.weld import Weld
from lfwbatch.machine import Machine
from lfwbatch.sim.hydraulics import four_way_flows

#: Cubic metres per second in litres per minute.
L_MIN_PER_M3_S = 60_000.0
SPOOL_CHANNELS: dict[str, str] = {"a": "valve_a_spool_m", "b": "valve_b_spool_m"}
PRESSURE_CHANNELS: tuple[str, ...] = ("actuator_p1_pa", "actuator_p2_pa")


@dataclass(frozen=True)
class ValveParameters:
    """What the orifice equations of one 4th-stage valve need.

    ``flow_constant`` k_vf [m^3/s/Pa^0.5] per metering land, ``half_stroke`` S_f [m] (eq 27),
    ``return_pressure`` P_r [Pa], ``regularisation_pressure`` [Pa] of the signed square root.
    """

    flow_constant: float
    half_stroke: float
    return_pressure: float
    regularisation_pressure: float


def valve_parameters(machine: Machine, valve: str) -> ValveParameters:
    """The orifice parameters of valve ``valve`` ("a" or "b") from the machine sheet: the
    ``[fourth_stage]`` values with that valve's own entries (``[fourth_stage.valve_b]``)."""
    if valve not in SPOOL_CHANNELS:
        raise ValueError(f"valve must be 'a' or 'b', got {valve!r}")
    fs = machine.stage("fourth_stage", f"valve_{valve}")
    return ValveParameters(
        flow_constant=fs.flow_constant,
        half_stroke=fs.half_stroke,
        return_pressure=machine.supply.return_pressure,
        regularisation_pressure=machine.fluid.orifice_regularisation_pressure,
    )


@nb.njit(cache=True)
def _flows(
    spool_m: np.ndarray,
    p1: np.ndarray,
    p2: np.ndarray,
    ps: np.ndarray,
    kv: float,
    half_stroke: float,
    pr: float,
    dp_reg: float,
) -> tuple[np.ndarray, np.ndarray]:
    n = spool_m.size
    q1 = np.empty(n)
    q2 = np.empty(n)
    for i in range(n):
        opening = min(max(spool_m[i] / half_stroke, -1.0), 1.0)  # eq 27, saturated
        q1[i], q2[i] = four_way_flows(kv, opening, p1[i], p2[i], ps[i], pr, dp_reg)
    return q1, q2


def valve_flows(
    spool_m: np.ndarray,
    p1_pa: np.ndarray,
    p2_pa: np.ndarray,
    supply_pa: np.ndarray,
    params: ValveParameters,
) -> tuple[np.ndarray, np.ndarray]:
    """(Q1 into C1, Q2 out of C2) [m^3/s] of one valve per sample (eqs 28-31), from its spool
    position [m], the chamber pressures and the supply pressure [Pa, gauge]."""
    arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (spool_m, p1_pa, p2_pa, supply_pa)]
    return _flows(
        *arrays,
        params.flow_constant,
        params.half_stroke,
        params.return_pressure,
        params.regularisation_pressure,
    )


@dataclass(frozen=True)
class FourthStageFlows:
    """Per-sample flows [m^3/s] of valves A and B of one weld (``q1a`` into C1 from A, ...)."""

    q1a: np.ndarray
    q2a: np.ndarray
    q1b: np.ndarray
    q2b: np.ndarray
    supply_from: str  # "recording" or "sheet"

    @property
    def difference(self) -> np.ndarray:
        """Q1B - Q1A [m^3/s] (thesis 6.4)."""
        return self.q1b - self.q1a


def supply_pressure(weld: Weld, machine: Machine) -> tuple[np.ndarray, str]:
    """Supply pressure per sample [Pa]: the recording's where it holds finite samples (NaN
    samples take the sheet's value), else the sheet's; and which one was used."""
    sheet = np.full(weld.time_s.size, machine.supply.supply_pressure)
    if weld.has("supply_pressure_pa"):
        recorded = np.asarray(weld["supply_pressure_pa"], dtype=np.float64)
        if np.isfinite(recorded).any():
            return np.where(np.isfinite(recorded), recorded, sheet), "recording"
    return sheet, "sheet"


def fourth_stage_flows(weld: Weld, machine: Machine) -> FourthStageFlows:
    """The sub-model over a whole weld: flows of valve A and B per sample."""
    missing = [c for c in (*SPOOL_CHANNELS.values(), *PRESSURE_CHANNELS) if not weld.has(c)]
    if missing:
        raise RecordingError(
            f"{weld.source or weld.weld_id}: no {', '.join(missing)}; the 4th-stage sub-model "
            "needs both spool positions and both actuator chamber pressures"
        )
    ps, origin = supply_pressure(weld, machine)
    p1, p2 = weld["actuator_p1_pa"], weld["actuator_p2_pa"]
    q1a, q2a = valve_flows(weld["valve_a_spool_m"], p1, p2, ps, valve_parameters(machine, "a"))
    q1b, q2b = valve_flows(weld["valve_b_spool_m"], p1, p2, ps, valve_parameters(machine, "b"))
    return FourthStageFlows(q1a, q2a, q1b, q2b, origin)


@dataclass(frozen=True)
class FlowDifference:
    """Q1B - Q1A of one weld over its ``oscillation`` phase [l/min]: mean and RMS; its
    components in phase and in quadrature with valve A's flow Q1A (:func:`components`);
    the number of finite samples used, and where the supply pressure came from."""

    mean_l_min: float
    rms_l_min: float
    inphase_l_min: float
    quadrature_l_min: float
    samples: int
    supply_from: str


def components(d: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """The components of ``d`` in phase and in quadrature with ``reference`` [unit of d]:
    ``mean(d r) / rms(r)`` with r the reference and with its quadrature H(r) (the imaginary
    part of its analytic signal, :func:`lfwbatch.dsp.analytic.quadrature`). For
    ``d = a r + b H(r)`` they are ``a rms(r)`` and ``b rms(H(r))``, signed.

    Why: the RMS of Q1B - Q1A adds a machine's built-in mismatch and the mismatch that wear
    adds like vectors; where they have opposite signs wear first *lowers* the RMS. The two
    components keep the sign, so the change from a healthy baseline is their distance from
    the baseline's point (:mod:`lfwbatch.predict.trend`), whatever the built-in mismatch.
    """
    quad = quadrature(reference)
    out = []
    for r in (reference, quad):
        rms = float(np.sqrt(np.mean(r * r)))
        out.append(float(np.mean(d * r)) / rms if rms > 0 else 0.0)
    return out[0], out[1]


def flow_difference(weld: Weld, machine: Machine) -> FlowDifference:
    """Mean and RMS of Q1B - Q1A over the weld's ``oscillation`` phase (ramp up to ramp down,
    :mod:`lfwbatch.io.phases`) [l/min]; NaN samples (lost samples) are left out."""
    flows = fourth_stage_flows(weld, machine)
    mask = detect_phases(weld).mask(OSCILLATION, weld.time_s)
    d = flows.difference[mask] * L_MIN_PER_M3_S
    qa = flows.q1a[mask] * L_MIN_PER_M3_S
    finite = np.isfinite(d) & np.isfinite(qa)
    if not finite.any():
        raise RecordingError(
            f"{weld.source or weld.weld_id}: no finite spool or pressure samples in the "
            "oscillation phase; the flow difference cannot be computed"
        )
    # lost samples count as zero in the components (the Hilbert transform needs a grid)
    inphase, quadrature = components(np.where(finite, d, 0.0), np.where(finite, qa, 0.0))
    d = d[finite]
    return FlowDifference(
        mean_l_min=float(np.mean(d)),
        rms_l_min=float(np.sqrt(np.mean(d * d))),
        inphase_l_min=inphase,
        quadrature_l_min=quadrature,
        samples=int(d.size),
        supply_from=flows.supply_from,
    )
