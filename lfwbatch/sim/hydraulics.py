"""Orifice and chamber laws shared by every hydraulic stage (thesis 4.2.3-4.2.5).

Flows are [m^3/s], pressures gauge [Pa], volumes [m^3].
"""

from __future__ import annotations

import math

import numba as nb


@nb.njit(cache=True, inline="always")
def signed_sqrt(dp: float, dp_reg: float) -> float:
    """sqrt(|dp|)*sign(dp), regularised as dp/(dp^2+dp_reg^2)^(1/4) [Pa^0.5].

    The thesis's orifice equations (8)-(11), (18)-(21), (28)-(31) take sqrt of a pressure drop
    whose sign may change; the regularised form keeps the flow smooth (and the solver's
    Jacobian finite) through zero drop and equals sqrt(|dp|) within 1 % above 7*dp_reg.
    """
    return dp / orifice_root(dp, dp_reg)


@nb.njit(cache=True, inline="always")
def orifice_root(dp: float, dp_reg: float) -> float:
    """(dp^2 + dp_reg^2)^(1/4) [Pa^0.5], the denominator of :func:`signed_sqrt` (two square
    roots: a fractional power is a libm pow call, several times slower)."""
    return math.sqrt(math.sqrt(dp * dp + dp_reg * dp_reg))


@nb.njit(cache=True, inline="always")
def four_way_flows(
    kv: float, opening: float, p1: float, p2: float, ps: float, pr: float, dp_reg: float
) -> tuple[float, float]:
    """Critically centred 4-way metering (eqs 8-11, 18-21, 28-31): (q1 into port 1, q2 out of port 2).

    ``opening`` is the normalised spool position in [-1, 1]; positive connects supply to
    port 1 and port 2 to return, negative the reverse. ``kv`` [m^3/s/Pa^0.5] per land.
    Each land is ``kv*opening*signed_sqrt(drop)``; the two lands share one division.
    """
    if opening >= 0.0:
        d1 = ps - p1
        d2 = p2 - pr
    else:
        d1 = p1 - pr
        d2 = ps - p2
    r1 = orifice_root(d1, dp_reg)
    r2 = orifice_root(d2, dp_reg)
    g = kv * opening / (r1 * r2)
    return g * d1 * r2, g * d2 * r1


@nb.njit(cache=True, inline="always")
def effective_bulk(bulk: float, pressure: float, cav_abs: float, atm: float) -> float:
    """Bulk modulus [Pa] of oil at gauge ``pressure``: ``bulk``, falling linearly with absolute
    pressure below the absolute cavitation pressure ``cav_abs`` (to 1 % at zero), the sheet's
    numerical guard; normal welds never reach it."""
    p_abs = pressure + atm
    if p_abs < cav_abs:
        return bulk * max(p_abs / cav_abs, 0.01)
    return bulk


@nb.njit(cache=True, inline="always")
def chamber_rate(
    bulk: float, volume: float, net_inflow: float, pressure: float, cav_abs: float, atm: float
) -> float:
    """dP/dt of a trapped volume [Pa/s] (eqs 12-15, 22-25, 33-36, 40): B/V * net inflow, with
    the cavitation guard of :func:`effective_bulk`."""
    return effective_bulk(bulk, pressure, cav_abs, atm) / volume * net_inflow


@nb.njit(cache=True, inline="always")
def clip(x: float, limit: float) -> float:
    """Saturate ``x`` to [-limit, limit]."""
    if x > limit:
        return limit
    if x < -limit:
        return -limit
    return x


@nb.njit(cache=True, inline="always")
def end_stop_force(x: float, v: float, half_stroke: float, k: float, c: float) -> float:
    """Restoring force of an end stop beyond +-half_stroke [N] (spring k [N/m], damper c [N s/m])."""
    if x > half_stroke:
        return -k * (x - half_stroke) - c * v
    if x < -half_stroke:
        return -k * (x + half_stroke) - c * v
    return 0.0
