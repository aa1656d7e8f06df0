"""Sensor-health monitor of the strut's sensors: its thresholds and the generated header
(firmware/generated/sens_config.h for firmware/core/sens.c, docs/sensor-monitor.md).

Per channel of est_meas_t (body accelerometer, wheel accelerometer, height sensor) and the two
chamber pressure transducers, from the strut sensor parts (params.strut_sensors:
params/parts/strut_sensors.toml), the supply pressure (params.actuator.Ps) and
tuning/sensor_monitor.toml:
  stuck      `stuck_repeats` repeats of one reading off the rail. A healthy part at a constant true
             value (noise alone: the worst case) repeats its reading with at most q per period,
             whatever came before: the reading is its low-pass's state, whose innovation (1 - p) x
             the white noise is Gaussian of sd (1 - p) sd_w given any past, and no Gaussian of that
             sd puts more than q = 2 Phi(LSB / (2 (1 - p) sd_w)) - 1 into one LSB's bin. So R
             repeats in a row come with at most q^R; R = ceil(ln P / ln q) for the false-alarm
             probability P per period of sensor_monitor.toml.
  saturated  the reading at the rail (counts >= round(range / LSB) or <= the low rail: -that, 0
             for the 0..range pressures; the part clips there, so a saturated part repeats its
             rail reading) for hold_ms (pressure_hold_ms for the pressures): `sat_repeats` =
             hold_ms / T - 1 repeats of it.
  drift      the estimator's bias estimate of an accelerometer (est_state_t.post b_s, b_u) beyond
             rated worst bias x (1 + margin) for `drift_periods` = hold_ms / T. The height sensor
             has no bias state (its offset is not observable): no drift check. The pressures:
             pA + pB - Ps (a symmetric valve's chambers add up to the supply) beyond the pair's
             rated worst sum offset (both biases of one sign) x (1 + margin), same hold.
  dropout    no check of its own: a lost part reads a constant (0, the all-zero word of a digital
             part, or the rail, an open analog input): stuck or saturated catch it.

    python -m plant_sim.control.sens_monitor --params seed --header firmware/generated/sens_config.h
    python -m plant_sim.control.sens_monitor --params seed          # the thresholds, printed
"""
from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scipy import stats

from plant_sim import console
from plant_sim.datafile import load_toml
from plant_sim.paths import TUNING_DIR
from plant_sim.physics.params import Params, load_params
from plant_sim.physics.sensors import StrutChannel, strut_channels

MONITOR_FILE = TUNING_DIR / "sensor_monitor.toml"
CHANNELS = ("body_accel", "wheel_accel", "height", "pressure_a", "pressure_b")   # SENS_CH_* of sens.h
N_BIAS = 2          # the first two channels have a bias state in the estimator (b_s, b_u)
PRESSURES = CHANNELS[3:]   # checked as a pair for drift (their sum), each for stuck / saturated
INT16_MIN = -(1 << 15)
Q16 = 1 << 16
UINT16_MAX = (1 << 16) - 1
INT16_MAX = (1 << 15) - 1
INT32_MAX = (1 << 31) - 1
PSUM_LEARN_LOG2_MAX = 12   # sens.h SENS_PSUM_LEARN_LOG2_MAX
T_DEFAULT = 1e-3


class SensMonitorError(ValueError):
    """sensor_monitor.toml is unusable or a threshold does not fit the core's types."""


@dataclass(frozen=True)
class MonitorTuning:
    false_alarm_per_period: float
    sat_hold_ms: float
    sat_hold_pressure_ms: float
    drift_margin: float
    drift_hold_ms: float
    pressure_reference_ms: float


def _tuning(d: dict[str, Any]) -> MonitorTuning:
    t = MonitorTuning(float(d["stuck"]["false_alarm_per_period"]), float(d["saturated"]["hold_ms"]),
                      float(d["saturated"]["pressure_hold_ms"]), float(d["drift"]["margin"]),
                      float(d["drift"]["hold_ms"]), float(d["drift"]["pressure_reference_ms"]))
    if not 0.0 < t.false_alarm_per_period < 1.0:
        raise ValueError(f"[stuck].false_alarm_per_period must be in (0, 1), got {t.false_alarm_per_period}")
    for name, v in (("[saturated].hold_ms", t.sat_hold_ms), ("[saturated].pressure_hold_ms", t.sat_hold_pressure_ms),
                    ("[drift].hold_ms", t.drift_hold_ms), ("[drift].pressure_reference_ms", t.pressure_reference_ms)):
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name} must be > 0, got {v}")
    if not (math.isfinite(t.drift_margin) and t.drift_margin >= 0.0):
        raise ValueError(f"[drift].margin must be >= 0, got {t.drift_margin}")
    return t


def load_tuning(path: str | Path = MONITOR_FILE) -> MonitorTuning:
    return load_toml(path, _tuning, SensMonitorError)


def repeat_probability(ch: StrutChannel) -> float:
    """Upper bound of P(reading(k) == reading(k-1) | any past) of a healthy part at a constant true
    value (module docstring)."""
    sd_innov = (1.0 - ch.pole) * ch.sd
    return float(2.0 * stats.norm.cdf(ch.lsb / (2.0 * sd_innov)) - 1.0)


def _periods(ms: float, T: float, name: str) -> int:
    n = math.ceil(round(ms * 1e-3 / T, 9))
    if not 1 <= n <= UINT16_MAX:
        raise SensMonitorError(f"{name} = {ms} ms is {n} periods; the core counts 1..{UINT16_MAX}")
    return n


def thresholds(params: Params, tuning: MonitorTuning | None = None, T: float = T_DEFAULT) -> dict[str, Any]:
    """The monitor's design: per channel q (repeat bound), stuck_repeats, rail and rail_lo (counts),
    sat_periods (the hold) and sat_repeats; per accelerometer bias_limit (SI and Q16.16 counts); the
    pressure pair's psum (Ps) and psum_limit (SI and Q16.16 counts); drift_periods."""
    tu = load_tuning() if tuning is None else tuning
    chans = {c.name: c for c in strut_channels(params, T)}
    s = params.strut_sensors
    out: dict[str, Any] = {"T": T, "false_alarm_per_period": tu.false_alarm_per_period, "channels": {}}
    for name in CHANNELS:
        c = chans[name]
        q = repeat_probability(c)
        reps = math.ceil(math.log(tu.false_alarm_per_period) / math.log(q))
        rail, rail_lo = round(c.hi / c.lsb), round(c.lo / c.lsb)
        if not 1 <= rail <= INT16_MAX or not INT16_MIN <= rail_lo < rail or not 1 <= reps <= UINT16_MAX:
            raise SensMonitorError(f"{name}: rails {rail_lo}..{rail} counts / {reps} repeats do not fit int16 / uint16")
        key, hold = (("[saturated].pressure_hold_ms", tu.sat_hold_pressure_ms) if name in PRESSURES
                     else ("[saturated].hold_ms", tu.sat_hold_ms))
        sat = _periods(hold, T, key)
        if sat < 2:
            raise SensMonitorError(f"{key} = {hold} ms: at least 2 periods (1 repeat)")
        out["channels"][name] = dict(q=q, stuck_repeats=reps, rail=rail, rail_lo=rail_lo, sat_periods=sat,
                                     sat_repeats=sat - 1)
    limits = []
    for name in CHANNELS[:N_BIAS]:
        rated = abs(getattr(s, name + "_bias"))
        lim = rated * (1.0 + tu.drift_margin)
        lim_q16 = round(lim / chans[name].lsb * Q16)
        if not 1 <= lim_q16 <= INT32_MAX:
            raise SensMonitorError(f"{name}: bias limit {lim:g} does not fit Q16.16 counts")
        out["channels"][name].update(bias_rated=rated, bias_limit=lim, bias_limit_q16=lim_q16)
        limits.append(lim_q16)
    lsb_p = chans[PRESSURES[0]].lsb
    ps_sum = params.actuator.Ps
    psum_rated = 2.0 * abs(s.pressure_bias)       # both transducers' rated offsets of one sign
    psum_lim = psum_rated * (1.0 + tu.drift_margin)
    # the ECU does not measure the supply: it learns the sum's reference over its first periods and
    # judges the sum against it; the reference itself must lie in the supply's regulation band
    # (plus the pair's rated offsets), bounds rounded inward (the reference is a whole count)
    band = ps_sum * params.actuator.supply_band + psum_rated
    lo, hi = math.ceil(round((ps_sum - band) / lsb_p, 9)), math.floor(round((ps_sum + band) / lsb_p, 9))
    if not 0 <= lo <= hi <= INT32_MAX:
        raise SensMonitorError(f"pressure sum {ps_sum:g} Pa +- {band:g} Pa: {lo}..{hi} counts, not 0 <= lo <= hi")
    n_ref = _periods(tu.pressure_reference_ms, T, "[drift].pressure_reference_ms")
    learn_log2 = n_ref.bit_length() - 1
    if n_ref != 1 << learn_log2 or learn_log2 > PSUM_LEARN_LOG2_MAX:
        raise SensMonitorError(f"[drift].pressure_reference_ms = {tu.pressure_reference_ms:g} ms is {n_ref} periods; "
                               f"a power of two up to {1 << PSUM_LEARN_LOG2_MAX} (the core divides by shifting)")
    # |sum x 2^n - acc| <= dev_q iff |sum - reference| <= limit (dev_q rounded down: inward)
    dev_q = math.floor(round(psum_lim / lsb_p * n_ref, 9))
    out["pressure_sum"] = dict(psum=ps_sum, rated=psum_rated, limit=psum_lim, lsb=lsb_p, band=band, lo=lo, hi=hi,
                               dev_q=dev_q, learn_log2=learn_log2, reference_periods=n_ref)
    out["drift_periods"] = _periods(tu.drift_hold_ms, T, "[drift].hold_ms")
    return out


def to_fixed(params: Params, tuning: MonitorTuning | None = None, T: float = T_DEFAULT) -> dict[str, Any]:
    """sens_config_t's fields as Python ints (lists for the arrays); drives the golden model too."""
    th = thresholds(params, tuning, T)
    ch = [th["channels"][n] for n in CHANNELS]
    return {"rail": [c["rail"] for c in ch], "rail_lo": [c["rail_lo"] for c in ch],
            "stuck_repeats": [c["stuck_repeats"] for c in ch], "sat_repeats": [c["sat_repeats"] for c in ch],
            "bias_limit_q16": [c["bias_limit_q16"] for c in ch[:N_BIAS]],
            "psum_lo": th["pressure_sum"]["lo"], "psum_hi": th["pressure_sum"]["hi"],
            "psum_dev_q": th["pressure_sum"]["dev_q"], "psum_learn_log2": th["pressure_sum"]["learn_log2"],
            "drift_periods": th["drift_periods"]}


def render(params: Params, tuning: MonitorTuning | None = None) -> str:
    th = thresholds(params, tuning)
    fx = to_fixed(params, tuning)
    body = " \\\n".join(f"    .{k} = " + ("{ " + ", ".join(str(int(x)) for x in v) + " }" if isinstance(v, list) else str(v)) + ","
                        for k, v in fx.items())
    qs = ", ".join(f"{n} {th['channels'][n]['q']:.4f}" for n in CHANNELS)
    return f"""/*
 * sens_config.h - GENERATED by plant_sim/control/sens_monitor.py from the strut sensor parts (plant_sim/params/parts/strut_sensors.toml) of parameter set
 * '{params.name}' and {MONITOR_FILE.name}. Do not edit; `make` regenerates it.
 *
 * sens_config_t of firmware/core/sens.h, channels {', '.join(CHANNELS)}: rail in the parts' counts
 * (round(range / LSB); rail_lo the low one); stuck after stuck_repeats repeats off the rail (repeat
 * bound per period {qs}; false alarm <= {th['false_alarm_per_period']:g} per period and channel at rest);
 * saturated after sat_repeats repeats at the rail; drift after drift_periods with |b_s|, |b_u|
 * (Q16.16 counts) above bias_limit_q16 = rated worst bias x (1 + margin), or with pA + pB outside
 * pA + pB off its reference (the mean of its first 2^psum_learn_log2 fresh values) by more than
 * psum_dev_q (2^-n counts: 2 x rated pressure bias x (1 + margin)), or the reference outside
 * psum_lo..psum_hi (counts: Ps -+ (Ps x supply_band + 2 x rated pressure bias), rounded inward).
 */
#ifndef SENS_CONFIG_H
#define SENS_CONFIG_H

#include "sens.h"

#define SENS_PARAMS_NAME "{params.name}"

#define SENS_CONFIG_INIT {{ \\
{body} \\
}}

#endif /* SENS_CONFIG_H */
"""


def write_header(params: Params, path: str | Path, tuning: MonitorTuning | None = None) -> None:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(render(params, tuning))


def describe(params: Params) -> str:
    th = thresholds(params)
    T_ms = th["T"] * 1e3
    lines = [f"sensor monitor, parameter set {params.name} (false alarm <= {th['false_alarm_per_period']:g} per period and channel)"]
    for n in CHANNELS:
        c = th["channels"][n]
        txt = (f"  {n:<12s} repeat bound q {c['q']:.4f}: stuck after {c['stuck_repeats']} repeats "
               f"({c['stuck_repeats'] * T_ms:g} ms); rails {c['rail_lo']}..{c['rail']} counts, "
               f"saturated after {c['sat_periods'] * T_ms:g} ms")
        if "bias_limit" in c:
            txt += f"; drift: |bias| > {c['bias_limit']:.4g} (rated {c['bias_rated']:.4g}) for {th['drift_periods'] * T_ms:g} ms"
        lines.append(txt)
    ps = th["pressure_sum"]
    lines.append(f"  pressure sum drift: |pA + pB - reference| > {ps['limit'] / 1e5:.3g} bar (rated {ps['rated'] / 1e5:.3g}; "
                 f"the reference the mean of the first {ps['reference_periods'] * T_ms:g} ms, within "
                 f"{ps['psum'] / 1e5:g} -+ {ps['band'] / 1e5:.3g} bar: counts {ps['lo']}..{ps['hi']}) for "
                 f"{th['drift_periods'] * T_ms:g} ms, on both pressure channels")
    return "\n".join(lines)


CLI_ERRORS: tuple[type[Exception], ...] = (SensMonitorError, *console.USER_ERRORS)


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="python -m plant_sim.control.sens_monitor",
                                description="sensor-health monitor thresholds (sens_config.h)")
    ap.add_argument("--params", default="seed", help="parameter set name or TOML path")
    ap.add_argument("--header", metavar="PATH", help="write the header here (else print the thresholds)")
    a = ap.parse_args(argv)
    try:
        params = load_params(a.params)
        if a.header:
            write_header(params, a.header)
        else:
            print(describe(params))
    except CLI_ERRORS as e:
        return console.fail("sens_monitor", e)
    return 0


if __name__ == "__main__":
    sys.exit(main())
