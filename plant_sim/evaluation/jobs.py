"""The evaluation's independent work, one function per kind of job.

Each function is pure in its arguments: it reads the parameter set, the controller design and the
fixed-point core library of the process it runs in (a Dask worker gets the library from
plant_sim.evaluation.cluster, never from a shared file system) and returns a picklable result.
The same arguments give the same result, bit for bit, in any process and in any order: that is
what the store's keys (plant_sim.evaluation.store) and the serial-vs-parallel test rely on.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from plant_sim.control import design
from plant_sim.physics.params import Params, load_params
from plant_sim.physics.roads import from_spec
from . import limits, loops, uncertainty as U

SWEEP_LOOPS = loops.LOOPS + (loops.ROBUST, loops.ORACLE)
TRACK_KEYS = ("rms_force_error_reachable", "rms_force_error_reachable_rel", "reference_unreachable_share",
              "rms_force_error", "rms_force_error_rel", "rms_force_error_unclipped",
              "rms_force_error_undelayed", "rms_force_ref_clipped", "saturation_share",
              "valve_saturation_share", "hf_share", "unstable", "rms_valve_voltage", "detuned", "osc_persists")
RIDE_KEYS = ("rms_sprung_accel", "rms_wk_accel", "rms_susp_travel", "rms_tire_deflection",
             "max_abs_accel", "max_abs_tire_deflection", "max_abs_susp_travel", "sensor_clips",
             "plant_events", "strut_passive_share")
BOUNDARY_PROBE_S = 1.5     # probe length of the boundary bisection (longer than the sweep's)

_CTX: dict[str, tuple[Params, dict[str, Any]]] = {}


def ctx(pset: str) -> tuple[Params, dict[str, Any]]:
    """(params, nominal controller config) of a parameter set, once per process."""
    if pset not in _CTX:
        p = load_params(pset)
        _CTX[pset] = (p, design.controller_config(p))
    return _CTX[pset]


def clean(m: dict) -> dict:
    """JSON-ready copy: numpy scalars to Python, non-finite floats to None."""
    out: dict[str, Any] = {}
    for k, v in m.items():
        if isinstance(v, (bool, np.bool_)):
            out[k] = bool(v)
        elif isinstance(v, (float, np.floating)):
            out[k] = float(v) if math.isfinite(v) else None
        elif isinstance(v, dict):
            out[k] = clean(v)
        else:
            out[k] = v
    return out


def case(pset: str, case_: dict, pi_gains: Sequence[float] | None, road_spec: str, probe_s: float) -> dict:
    """One Monte Carlo case: every sweep loop on the case's road + the stability probes."""
    p, cfg = ctx(pset)
    pt = U.perturb(p, case_)
    road = from_spec(road_spec)
    d = case_["extra_delay"]
    out: dict[str, Any] = dict(case=case_, road=road_spec, predict=U.predict_cfg(pt.actuator, cfg, d),
               predict_no_delay=U.predict_cfg(pt.actuator, cfg, 0), loops={})
    gam, phi = U.plant_gain(pt.actuator)
    out["gamma_eff_N_per_V"] = gam / (1.0 + phi)
    out["inside_declared_range"] = bool(gam / (1.0 + phi) <= cfg["gamma_max_N_per_V"])
    for loop in SWEEP_LOOPS:
        # the sweep measures the force loop: its `tdc` is the law with the scheduler off
        ctl = loops.FORCE_LOOP if loop == "tdc" else loop
        cfg_loop = limits.oracle_config(cfg, p.actuator, pt.actuator) if loop == loops.ORACLE else cfg
        res = loops.drive(pt, road, ctl, cfg_loop, variant=pset, pi_gains=pi_gains,
                          sensor_seed=case_["sensor_seed"], extra_delay=d)
        m = loops.run_metrics(pt, res)
        if loop in ("tdc", "pi", loops.ROBUST):
            pr = loops.probe(pt, ctl, cfg, variant=pset, pi_gains=pi_gains, extra_delay=d,
                             duration=probe_s, sensor_seed=case_["sensor_seed"])
            m["probe"] = pr
            m["unstable"] = bool(pr["unstable"] or m.get("unstable", False))
        if loop == "tdc":    # the bare law (monitor off), which the stability prediction is about
            m["probe_bare"] = loops.probe(pt, loop, cfg, variant=f"{pset}--bare", extra_delay=d,
                                          duration=probe_s, sensor_seed=case_["sensor_seed"])
        out["loops"][loop] = clean({k: m.get(k) for k in TRACK_KEYS + RIDE_KEYS
                                    + ("probe", "probe_bare", "diverged")})
    return out


def drive(pset: str, road_spec: str, loop: str, pi_gains: Sequence[float] | None,
          keep_trace: bool) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """(metrics, the drive's trace or None) of one loop on one road, nominal plant."""
    p, cfg = ctx(pset)
    res = loops.drive(p, from_spec(road_spec), loop, cfg, variant=pset, pi_gains=pi_gains)
    m = loops.run_metrics(p, res)
    return clean({k: m.get(k) for k in TRACK_KEYS + RIDE_KEYS if k in m}), (res if keep_trace else None)


def pi_candidate(pset: str, road_spec: str, kp: float, ki: float) -> float:
    """The PI tuning's objective for one candidate (loops.pi_tracking_error, nominal plant)."""
    p, cfg = ctx(pset)
    return float(loops.pi_tracking_error(p, from_spec(road_spec), cfg, kp, ki))


def boundary_probe(pset: str, key: str, factor: float, delay: int) -> bool:
    """The probe on the bare law (oscillation monitor off: variants.bare), which the written
    condition is about, with one plant factor moved; with the monitor on, the loop de-tunes itself
    instead. True: unstable."""
    p, cfg = ctx(pset)
    pt = U.perturb(p, dict(U.NOMINAL, **{key: factor}))
    return bool(loops.probe(pt, "tdc", cfg, variant=f"{pset}--bare", extra_delay=delay,
                            duration=BOUNDARY_PROBE_S)["unstable"])
