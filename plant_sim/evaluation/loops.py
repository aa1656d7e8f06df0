"""Closed-loop drives for the evaluation: one plant (possibly perturbed), one road, one force loop.

Force loops (all driven by the LQR reference r = sat(-K x, +/-F_lim) of the NOMINAL design, at 1 kHz):
  * tdc        the real firmware core (fixed point, plant_sim.control.fxcore), mode TDC, fed with the CAN
               frames of plant_sim.bus.codec exactly as on the rig: the strut's sensor readings, from
               which the core estimates x (est.c); supervisor included (INIT 20 ms);
  * open_loop  the same core in its open-loop mode (static inverse of the linearised actuator with
               the piston-velocity term: the paper's "TDC OFF");
  * pi         plant_sim.control.pi_loop.PIForceLoop (float, tuned on the nominal plant), on the
               full-state measurements (plant_sim.physics.sensors.Sensors), as the golden loops;
  * passive / lqr_ideal   reference runs (valve at 0 V; ideal force actuator), no force loop.

Per control period k:  measure (plant_sim.physics.sensors) -> controller -> plant.step(u(k - extra_delay)).
`extra_delay` (0 or 1) holds the valve command back by whole periods: one more sample of transport
delay than the controller was designed for.
Metrics are taken from k0 = SETTLE samples on (the core's 20 ms qualification and the start
transient are left out for every loop alike).
"""
from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from plant_sim.datafile import load_toml
from plant_sim.sim import metrics
from plant_sim.sim import closed_loop as sim
from plant_sim.bus.flags import FLAG
from plant_sim.control.estimator import estimator_design, time_constants
from plant_sim.control.fxcore import FxCore
from plant_sim.control.golden import GoldenController
from plant_sim.control.pi_loop import PIForceLoop
from plant_sim.physics.params import Params, load_params
from plant_sim.physics.roads import Road, zero
from plant_sim.physics.sensors import SensorRangeWarning, StrutMeasurement
from plant_sim.sim import wk

# The tracking figure every evaluation statistic and target uses: the error over the
# periods where the reference was reachable (plant_sim.sim.metrics.force_tracking), not the
# clipped error, whose band follows the loop's own force when it runs away.
TRACK_KEY = "rms_force_error_reachable"
TRACK_REL_KEY = "rms_force_error_reachable_rel"
SETTLE = 50            # samples left out of every metric (core INIT 20 ms + start transient)
SENSOR_SEED = 7
LOOPS = ("tdc", "open_loop", "pi")
ROBUST = "tdc_robust"  # the core with B_hat sized for the whole sweep box (variants.robust)
# The force loop alone (variants.force_loop: the shipped law with the mode scheduler off): what the
# sweep, the probes and the tracking table measure. `tdc` on a nominal or road drive is the shipped
# controller, which rides passive where the valve cannot deliver and tracks nothing there.
FORCE_LOOP = "tdc_loop"
ORACLE = "tdc_oracle"  # float TDC with B_hat matched to each case's true plant (limits.oracle_config)
STABILITY_FILE = Path(__file__).with_name("stability.toml")


class StabilityRuleError(ValueError):
    """stability.toml is unusable (named key)."""


@dataclass(frozen=True)
class StabilityRule:
    """When a drive or a probe counts as unstable (plant_sim/evaluation/stability.toml)."""
    growth_max: float
    saturation_level: float
    oscillation_rms_min: float
    hf_cut_Hz: float
    hf_share_min: float
    road_hf_share_min: float
    settle_time_constants: float


def load_stability_rule(path: Path = STABILITY_FILE) -> StabilityRule:
    def build(d: dict[str, Any]) -> StabilityRule:
        p, r = d["probe"], d["road"]
        return StabilityRule(float(p["growth_max"]), float(p["saturation_level"]),
                             float(p["oscillation_rms_min"]), float(p["hf_cut_Hz"]),
                             float(p["hf_share_min"]), float(r["hf_share_min"]),
                             float(p["settle_time_constants"]))
    return load_toml(path, build, StabilityRuleError)


RULE = load_stability_rule()
HF_BAND_HZ = RULE.hf_cut_Hz          # instability detector: share of valve-voltage power above this
HF_UNSTABLE = RULE.road_hf_share_min  # ... above this share a road drive is classed as oscillating


class _CoreCtl:
    """FxCore with the attributes the drive loop records; it reads the strut's sensors
    (closed_loop hands it their readings, reads_strut)."""

    reads_strut = True

    def __init__(self, variant: str, mode: str, v_max: float, f_lim: float) -> None:
        self.core = FxCore(variant, mode)
        self.v_lim = v_max - 0.5e-3
        self.f_lim = f_lim - 1e-3
        self.saturated = False
        self.r_saturated = False

    @property
    def detuned(self) -> bool:
        """The oscillation monitor has tripped (ECU_Status fault flag ST_FltDetuned)."""
        return bool(self.core.fault_flags & FLAG["DETUNED"])

    @property
    def osc_persists(self) -> bool:
        """The monitor could not stop the oscillation: the ECU went passive (OSC_PERSISTS)."""
        return bool(self.core.fault_flags & FLAG["OSC_PERSISTS"])

    @property
    def sensor_fault(self) -> bool:
        """The sensor monitor has found a strut part faulty (ST_FltChsSensor / ST_FltActSensor):
        the ECU runs the strut passive, so a drive measures the passive car, not the loop."""
        return bool(self.core.fault_flags & (FLAG["CHS_SENSOR"] | FLAG["ACT_SENSOR"]))

    @property
    def strut_active(self) -> bool:
        """Bypass request: False = the core runs the strut passive (bypass open)."""
        return self.core.strut_active

    def step_strut(self, meas: StrutMeasurement) -> tuple[float, float]:
        r, u = self.core.step(meas)
        self.saturated = abs(u) >= self.v_lim
        self.r_saturated = abs(r) >= self.f_lim
        return r, u


# What make_controller builds: step_strut(readings) -> (r, u) for the core, step(x_meas, force_meas)
# -> (r, u) for the others.
Controller = _CoreCtl | PIForceLoop | GoldenController


def make_controller(loop: str, cfg: dict[str, Any], variant: str = "seed",
                    pi_gains: Sequence[float] | None = None) -> Controller:
    if loop in ("tdc", "open_loop"):
        return _CoreCtl(variant, loop, float(cfg["v_max_V"]), float(cfg["force_limit_N"]))
    if loop == FORCE_LOOP:            # plant_sim.evaluation.variants.force_loop(<set>) built first
        return _CoreCtl(f"{variant}--loop", "tdc", float(cfg["v_max_V"]), float(cfg["force_limit_N"]))
    if loop == "tdc_robust":          # plant_sim.evaluation.variants.robust(<set>) built first
        return _CoreCtl(f"{variant}--robust", "tdc", float(cfg["v_max_V"]), float(cfg["force_limit_N"]))
    if loop == "pi":
        if pi_gains is None:
            raise ValueError("pi loop needs pi_gains=(kp_V_per_N, ki_V_per_Ns)")
        return PIForceLoop(cfg, *pi_gains)
    if loop == ORACLE:                # cfg: limits.oracle_config of the case
        return GoldenController(cfg)
    if loop in ("tdc_golden", "open_loop_golden"):
        return GoldenController(dict(cfg, mode=loop.replace("_golden", "")))
    raise ValueError(f"unknown loop {loop!r}")


def drive(params: Params, road: Road, loop: str, cfg: dict, *, variant: str = "seed",
          pi_gains: Sequence[float] | None = None, sensor_seed: int = SENSOR_SEED, extra_delay: int = 0,
          controller: Controller | None = None) -> dict[str, Any]:
    """One drive (plant_sim.sim.closed_loop with this loop's controller). `params`: the TRUE
    plant (perturbed or not); `cfg`: the nominal controller design (plant_sim.control.design.
    controller_config of the nominal set). Returns per-sample arrays: t, x (n+1, 4), F (n+1),
    accel (n), r, u (commanded), u_applied, v_sat, r_sat, p_sat, events."""
    warnings.simplefilter("ignore", SensorRangeWarning)   # clips are counted in sensor_clips
    ctl = None
    if loop not in ("passive", "lqr_ideal"):
        ctl = controller or make_controller(loop, cfg, variant, pi_gains)
    res = sim.closed_loop(params, road, loop, cfg, sensor_seed=sensor_seed, controller=ctl,
                          extra_delay=extra_delay)
    return dict(res, loop=loop, detuned=getattr(ctl, "detuned", None),
                osc_persists=getattr(ctl, "osc_persists", None), sensor_fault=getattr(ctl, "sensor_fault", None))


def hf_share(u: npt.ArrayLike, dt: float, f_cut: float = HF_BAND_HZ) -> float:
    """Share of the (mean-removed) power of u above f_cut: ~0 for road-driven commands, -> 1 for a
    loop oscillating near the Nyquist rate (the signature of a violated TDC bound)."""
    u0 = np.asarray(u, float)
    u0 = u0 - np.mean(u0)
    tot = float(np.sum(u0 * u0))
    if not math.isfinite(tot):
        return 1.0
    if tot <= 0.0:
        return 0.0
    U = np.abs(np.fft.rfft(u0)) ** 2
    f = np.fft.rfftfreq(len(u0), dt)
    return float(np.sum(U[f > f_cut]) / np.sum(U))


def run_metrics(params: Params, res: dict, k0: int = SETTLE) -> dict:
    """Ride, comfort, tracking, saturation and stability figures of a drive from sample k0 on.
    Tracking is plant_sim.sim.metrics.force_tracking (the HIL issue's definition) with the reachable
    band of the TRUE actuator, over the active periods (the bypass closed)."""
    dt = res["dt"]
    x = res["x"][k0 + 1:]
    acc = res["accel"][k0:]
    finite = bool(np.all(np.isfinite(res["F"])))
    # the ride figures, then tracking, saturation and stability flags, counters and plant events
    m: dict[str, Any] = metrics.ride(acc, x[:, 0], x[:, 2]) if finite else dict(
        rms_sprung_accel=math.inf, rms_susp_travel=math.inf, rms_tire_deflection=math.inf)
    m["rms_wk_accel"] = wk.weighted_rms(acc, 1.0 / dt) if finite else math.inf
    m["max_abs_accel"] = float(np.max(np.abs(acc))) if finite else math.inf
    m["max_abs_tire_deflection"] = float(np.max(np.abs(x[:, 2]))) if finite else math.inf
    m["max_abs_susp_travel"] = float(np.max(np.abs(x[:, 0]))) if finite else math.inf
    loop = res["loop"]
    if loop not in ("passive", "lqr_ideal") and finite:
        vrel = res["x"][:, 1] - res["x"][:, 3]
        # over the periods the force loop ran (bypass closed): the scheduler's passive periods
        # track nothing, and their share is strut_passive_share (the scorecard's "passive")
        ft = metrics.force_tracking(params.actuator, res["r"][k0:], res["F"][k0:], vrel[k0:], dt,
                                    active=np.asarray(res["strut_active"], bool)[k0:])
        m.update(ft)
        sat = res["v_sat"][k0:] | res["r_sat"][k0:] | res["p_sat"][k0:]
        m["saturation_share"] = float(np.mean(sat))
        m["valve_saturation_share"] = float(np.mean(res["v_sat"][k0:]))
        m["reference_saturation_share"] = float(np.mean(res["r_sat"][k0:]))
        m["rms_valve_voltage"] = metrics.rms(res["u"][k0:])
        m["hf_share"] = hf_share(res["u"][k0:], dt)
        m["unstable"] = bool(m["hf_share"] > RULE.road_hf_share_min)
    elif loop not in ("passive", "lqr_ideal"):
        m.update(rms_force_error=math.inf, rms_force_error_rel=math.inf, saturation_share=1.0,
                 rms_force_error_reachable=math.inf, rms_force_error_reachable_rel=math.inf,
                 rms_force_error_unclipped=math.inf, reference_unreachable_share=1.0,
                 hf_share=1.0, unstable=True)
    m["diverged"] = not finite
    m["detuned"] = res.get("detuned")
    m["osc_persists"] = res.get("osc_persists")
    m["sensor_clips"] = int(sum(res["sensor_clips"].values()))
    m["plant_events"] = res["events"]
    return m


def pi_tracking_error(params: Params, road: Road, cfg: dict[str, Any], kp: float, ki: float,
                      sensor_seed: int = SENSOR_SEED) -> float:
    """RMS force-tracking error (TRACK_KEY: over the periods where the reference was reachable) of
    the PI loop on `params`: the objective of plant_sim.control.pi_loop.tune."""
    res = drive(params, road, "pi", cfg, pi_gains=(kp, ki), sensor_seed=sensor_seed)
    m = run_metrics(params, res)
    return m[TRACK_KEY] if not m["unstable"] else 1e6


# ------------------------------------------------------------------------------ stability probe
PROBE_S = 1.0


@functools.lru_cache(maxsize=None)
def estimator_settle_s(pset: str, rule: StabilityRule = RULE) -> float:
    """How long the core runs at rest before a probe's window: settle_time_constants x the
    slowest time constant of the estimator compiled into the set's core (the bias / offset
    modes, which start from zero: plant_sim.control.estimator.time_constants)."""
    design = estimator_design(load_params(pset))
    return rule.settle_time_constants * time_constants(design)[0]


def probe(params: Params, loop: str, cfg: dict, *, variant: str = "seed",
          pi_gains: Sequence[float] | None = None, extra_delay: int = 0, duration: float = PROBE_S,
          sensor_seed: int = SENSOR_SEED, rule: StabilityRule = RULE) -> dict[str, Any]:
    """Small-signal stability probe: the car at rest on a flat road, the loop driven only by sensor
    noise (the linear regime the written condition is about). A stable loop keeps the valve
    command at noise level; an unstable one grows until the valve saturates, or settles in a
    bounded oscillation near the sample rate (the orifice's gain falls with the pressure swing).
    A loop that closes on the core's state estimate (the core reads the strut's sensors) first
    runs at rest, loop closed, for estimator_settle_s of the nominal set (the estimator learns the
    sensors' biases from zero); the window below is the `duration` after that. Unstable
    (stability.toml [probe]) when any of, over the window:
      * growth = max |u| over the last quarter / max |u| over the second quarter > growth_max;
      * max |u| over the last quarter >= saturation_level x v_max;
      * a sustained near-Nyquist oscillation: over the last quarter, the share of the command's
        power above hf_cut_Hz > hf_share_min and the RMS of its deviation from its mean (the
        oscillation; a static command is none) >= oscillation_rms_min x v_max;
      * the drive diverged (settling included).
    Returns dict(unstable, growth, max_abs_u, oscillation_rms_V, oscillation_hf_share,
    nyquist_oscillation, mean_u_V (the last quarter's mean command), osc_persists, sensor_fault, settle_s):
    osc_persists: the core's monitor gave up and the ECU went passive; sensor_fault: the sensor
    monitor tripped, the ECU went passive and the probe measured nothing (None for loops without
    them)."""
    ctl = make_controller(loop, cfg, variant, pi_gains)
    settle = estimator_settle_s(str(cfg["params"]), rule) if getattr(ctl, "reads_strut", False) else 0.0
    road = zero(settle + duration)
    ks = int(round(settle / road.dt))
    res = drive(params, road, loop, cfg, variant=variant, pi_gains=pi_gains,
                extra_delay=extra_delay, sensor_seed=sensor_seed, controller=ctl)
    u_cmd = np.asarray(res["u"], float)[ks:]
    u = np.abs(u_cmd)
    n = len(u)
    v_max = float(cfg["v_max_V"])
    early = float(np.max(u[n // 4:n // 2])) if n >= 8 else 0.0
    late = float(np.max(u[3 * n // 4:])) if n >= 8 else 0.0
    growth = late / early if early > 0 else (math.inf if late > 0 else 1.0)
    k0 = 0 if ks else SETTLE      # without settling: the core's INIT and the start transient
    umax = float(np.max(u[k0:])) if n > k0 else 0.0
    tail = u_cmd[3 * n // 4:] if n >= 8 else u_cmd
    tail_mean = float(np.mean(tail)) if tail.size else 0.0
    osc_rms = metrics.rms(tail - tail_mean) if tail.size else 0.0
    osc_hf = hf_share(tail, res["dt"], rule.hf_cut_Hz) if tail.size else 0.0
    nyquist = bool(osc_hf > rule.hf_share_min and osc_rms >= rule.oscillation_rms_min * v_max)
    finite = bool(np.all(np.isfinite(res["F"])))
    unstable = (growth > rule.growth_max or late >= rule.saturation_level * v_max or nyquist
                or not finite)
    return dict(unstable=bool(unstable), growth=float(growth), max_abs_u=umax,
                oscillation_rms_V=float(osc_rms) if math.isfinite(osc_rms) else None,
                oscillation_hf_share=float(osc_hf), nyquist_oscillation=nyquist,
                mean_u_V=tail_mean if math.isfinite(tail_mean) else None,
                osc_persists=res.get("osc_persists"), sensor_fault=res.get("sensor_fault"), settle_s=settle)
