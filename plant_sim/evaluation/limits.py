"""What any force loop is up against in the sweep, from numbers the evaluation already has.

* gain_spread: the one-period gain gamma of every case's TRUE actuator at valve null
  (uncertainty.plant_gain) over the nominal plant's. A loop with fixed gains sees kappa = gamma g
  move by the same factor; the written condition allows a band of about 2x (less with one extra
  sample of delay).
* delay_floor: from the nominal TDC drive, over the periods k where r(k) was reachable (inside the
  band of metrics.clipped_reference: the tracking figure's own periods, loops.TRACK_KEY). A loop
  that delivers r exactly but one period late scores RMS(r(k) - r(k-1)) there; one that also
  extrapolates the reference linearly (2 r(k-1) - r(k-2)) scores the RMS second difference.
  Both against the nominal TDC error: what one extra sample of delay costs even a perfect loop.
* oracle_config: the TDC law with B_hat matched to one case's TRUE plant (g scaled by
  gamma_nominal / gamma, the piston term kept in volts). Not realisable - the loop cannot know the
  plant - so what it scores over the sweep (loop `tdc_oracle`, float golden model) bounds what any
  re-tuning or on-line estimate of B_hat could reach.
* error_vs_gain: slope of log(error) over log(gamma / gamma_nominal) of that oracle loop in the cases
  without extra delay (stable ones): how the error floor itself scales with the actuator's gain (sensor noise on
  F and on the piston velocity, and the one-period change of the piston force, go through gamma).
"""
from __future__ import annotations

import math

import numpy as np

from plant_sim.physics.params import Actuator
from plant_sim.sim import metrics
from . import loops, uncertainty as U

QUANTILES = (5, 50, 95)


def gain_spread(nominal: dict, cases: list[dict]) -> dict:
    g0 = nominal["predict"]["gamma_N_per_V"]
    ratio = np.array([c["predict"]["gamma_N_per_V"] / g0 for c in cases])
    out = dict(gamma_nominal_N_per_V=g0, min=float(ratio.min()), max=float(ratio.max()),
               max_over_min=float(ratio.max() / ratio.min()))
    out.update({f"p{q}": float(np.percentile(ratio, q)) for q in QUANTILES})
    return out


def delay_floor(act: Actuator, trace: dict, nominal_error_N: float, k0: int = loops.SETTLE) -> dict:
    n = len(trace["r"])
    vrel = trace["x"][:, 1] - trace["x"][:, 3]
    r = np.asarray(trace["r"][k0:n], float)
    rc = metrics.clipped_reference(act, r, trace["F"][k0:n + 1], vrel[k0:n + 1], trace["dt"])
    reach = rc == r
    late = metrics.rms((r[1:] - r[:-1])[reach[1:]])
    extrapolated = metrics.rms((r[2:] - 2.0 * r[1:-1] + r[:-2])[reach[2:]])
    return dict(one_period_late_N=late, one_period_late_over_nominal=late / nominal_error_N,
                extrapolated_N=extrapolated, extrapolated_over_nominal=extrapolated / nominal_error_N,
                nominal_tdc_error_N=nominal_error_N)


def oracle_config(cfg: dict, nominal_act: Actuator, true_act: Actuator) -> dict:
    """The nominal controller config with B_hat scaled to the true plant's one-period gain (the
    force loop: mode scheduler off, as the sweep's other TDC loops)."""
    f = U.plant_gain(true_act)[0] / U.plant_gain(nominal_act)[0]
    return dict(cfg, mode="tdc", sched_enabled=False, tdc_gain_V_per_N=cfg["tdc_gain_V_per_N"] / f,
                piston_comp_N_per_mps=cfg["piston_comp_N_per_mps"] * f)


def error_vs_gain(nominal: dict, cases: list[dict], loop: str = loops.ORACLE) -> dict:
    g0 = nominal["predict"]["gamma_N_per_V"]
    e0 = nominal["loops"][loop][loops.TRACK_KEY]
    pts = [(c["predict"]["gamma_N_per_V"] / g0, c["loops"][loop][loops.TRACK_KEY]) for c in cases
           if c["case"]["extra_delay"] == 0 and c["loops"][loop].get(loops.TRACK_KEY) is not None
           and not c["loops"][loop].get("unstable")]
    if len(pts) < 3:
        return dict(n=len(pts), slope=None)
    x = np.log([p[0] for p in pts])
    y = np.log([p[1] / e0 for p in pts])
    slope, icpt = np.polyfit(x, y, 1)
    return dict(n=len(pts), slope=float(slope), error_at_gamma_x1=float(e0 * math.exp(icpt)))


def limits(act: Actuator, nominal: dict, nominal_traces: dict, sweep: dict) -> dict:
    """nominal, nominal_traces: run.nominal's section and traces (the nominal drive); sweep: run.sweep's.
    The delay floor compares with the force loop alone (the shipped controller may ride passive)."""
    force = loops.FORCE_LOOP if loops.FORCE_LOOP in nominal["runs"] else "tdc"
    return dict(road=nominal["road"],
                gain_spread=gain_spread(sweep["nominal"], sweep["cases"]),
                delay_floor=delay_floor(act, nominal_traces[force], nominal["runs"][force][loops.TRACK_KEY]),
                error_vs_gain=error_vs_gain(sweep["nominal"], sweep["cases"]))
