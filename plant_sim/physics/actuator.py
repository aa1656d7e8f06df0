"""Electro-hydraulic actuator, paper eqs 5-9, and its linearisation (docs/control-law.md).

Nonlinear model used by the plant (Pl = Pa - Pb, load pressure; vrel = zs' - zu'):
    xv  = ksv * ka * v                      valve opening, m   (ka in mA/V, ksv in m/mA; v saturated
                                            to +/-v_max; valve dynamics neglected below 100 Hz, eq 9)
    q   = kv * xv * sqrt(Ps - sgn(xv)*Pl)   orifice flow, m^3/s (eq 5)
    kv  = kq / sqrt(Ps - P0)                so that dq/dxv = kq at the operating load pressure P0:
                                            the printed kq is the linearised flow gain at P0.
    dPl/dt = (4 beta / V) * (q - L*Pl - Ap*kas*vrel)        continuity (eq 6)
    fa  = Ap * Pl                            (eq 8)
Readings (stated because the printed text is ambiguous):
  * compressibility V/(4 beta) with V the total volume of both chambers;
  * eq 7 "zs'-zu' (piston) = kas (zs - zu)" is read as piston displacement = kas * (zs - zu), hence
    piston velocity = kas * (zs' - zu') in the continuity; the force on the masses stays fa = Ap*Pl
    as in eq 8 and the design contract (no kas on the force);
  * kc is the flow-pressure slope of the *linearised* orifice: it is used by linearised() only. The
    nonlinear orifice produces its own slope dq/dPl = -kv*|xv|/(2 sqrt(Ps - sgn(xv) Pl)), which is 0
    at xv = 0 and ~1.3e-11 m^5/(N s) at full opening with Table 1: smaller than the printed kc.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

from plant_sim.physics.params import Actuator, Bypass

# The actuator parameters as the dataclass or as a plain mapping of its field names (what the
# metrics and the design read field by field).
ActuatorLike = Actuator | Mapping[str, float]


def valve_coefficient(act: Actuator) -> float:
    """kv in m^2/s per sqrt(Pa), so q = kv*xv*sqrt(dp) has dq/dxv = kq at dp = Ps - P0."""
    return act.kq / math.sqrt(act.Ps - act.P0)


def valve_opening(act: Actuator, v: float) -> float:
    """m, spool opening for a (saturated) valve voltage v in V."""
    return act.ksv * act.ka * v


def orifice_flow(act: Actuator, xv: float, p_load: float) -> float:
    """m^3/s, eq 5. |p_load| < Ps is guaranteed by the plant's relief limit."""
    if xv >= 0.0:
        return valve_coefficient(act) * xv * math.sqrt(act.Ps - p_load)
    return valve_coefficient(act) * xv * math.sqrt(act.Ps + p_load)


def pressure_rate(act: Actuator, v: float, p_load: float, vrel: float) -> float:
    """Pa/s, continuity eq 6 with v already saturated."""
    q = orifice_flow(act, valve_opening(act, v), p_load)
    return 4.0 * act.beta / act.V * (q - act.leakage * p_load - act.Ap * act.kas * vrel)


def linearised(act: Actuator) -> dict[str, float]:
    """First-order force model dF/dt = -a F + b u - c vrel of docs/control-law.md.

    Keys of the contract: a (1/s), b (N/s per V), c (N/s per m/s), gain_static = b/a (N/V).
    Extra keys (information for the design): a_closed = 4 beta L / V, the nonlinear plant's own
    pressure pole at zero valve opening (no kc there, see module doc), and gain_static_closed =
    b / a_closed, the nonlinear plant's static force per volt at small openings and Pl << Ps.
    """
    k = 4.0 * act.beta / act.V
    a = k * (act.kc + act.leakage)
    b = k * act.Ap * act.kq * act.ksv * act.ka
    c = k * act.Ap * act.Ap * act.kas
    a_closed = k * act.leakage
    return {
        "a": a,
        "b": b,
        "c": c,
        "gain_static": b / a,
        "a_closed": a_closed,
        "gain_static_closed": b / a_closed if a_closed > 0.0 else math.inf,
    }


# ---------------------------------------------------------------------------------------------
# Flow demand against the valve's capacity: the one law the ECU's mode scheduler (generated
# constants, firmware/core/ctl.c) and the sizing check use.
# ---------------------------------------------------------------------------------------------
def valve_flow_capacity(act: Actuator, p_load: float = 0.0) -> float:
    """m^3/s, the most the valve passes: fully open (|v| = v_max) against a load pressure p_load
    (Pa) that opposes the flow, q_max = kv ksv ka v_max sqrt(Ps - p_load) (eq 5 at full opening;
    = kq ksv ka v_max sqrt((Ps - p_load)/(Ps - P0))). The one place the capacity law is written
    (plant_sim.control.sizing uses it); p_load is clipped to [-p_relief, p_relief] like the plant."""
    p = min(max(float(p_load), -act.p_relief), act.p_relief)
    return orifice_flow(act, valve_opening(act, act.v_max), p)


def valve_capacity(act: Actuator) -> float:
    """m^3/s, the valve's largest flow at the operating load pressure P0: valve_flow_capacity(act,
    P0) = kq ksv ka v_max (Table 1: 5.5e-4 m^3/s = 33 L/min), the figure the ECU scheduler uses."""
    return valve_flow_capacity(act, act.P0)


def flow_demand(act: Actuator, vrel: float, force: float) -> float:
    """m^3/s the valve must pass to hold `force` at piston velocity vrel (steady state of the
    continuity eq 6, Pl = force/Ap): the piston's flow Ap kas vrel plus the leakage L force/Ap."""
    return act.Ap * act.kas * vrel + act.leakage * force / act.Ap


def capacity_velocity(act: Actuator) -> float:
    """m/s, the piston velocity whose flow equals the valve's capacity (at zero force)."""
    return valve_capacity(act) / (act.Ap * act.kas)


def open_bypass_damping(act: Actuator, bypass: Bypass) -> float:
    """N s/m, the strut with its bypass fully open and the valve at 0 V: steady continuity with
    q = 0 gives Pl = -Ap kas vrel / (L + Lb), so fa = Ap Pl = -(Ap^2 kas / (L + Lb)) vrel, a damper
    in parallel with the car's bs (15 N s/m by design, docs/plant.md "Bypass valve")."""
    return act.Ap * act.Ap * act.kas / (act.leakage + bypass.flow_coefficient)


def leakage_velocity_per_force(act: Actuator) -> float:
    """m/s per N: flow_demand expressed as piston velocity, vrel + this * force."""
    return act.leakage / (act.Ap * act.Ap * act.kas)


def flow_demand_ratio(act: Actuator, vrel: float, force: float) -> float:
    """|flow_demand| / valve_capacity: above 1 the valve cannot deliver (it saturates)."""
    return abs(flow_demand(act, vrel, force)) / valve_capacity(act)
