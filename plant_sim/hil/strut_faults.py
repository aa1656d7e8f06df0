"""The HIL campaign's strut-sensor faults (issue 17): stuck, drift, dropout and saturated on one
sensor channel, injected by the plant's StrutSensors (plant_sim.physics.sensors.StrutFault) and
detected by the ECU's sensor monitor (firmware/core/sens.c, docs/sensor-monitor.md).

A campaign fault window (plant_sim.hil.node.Fault: kind, start, end, params) of kind strut_<mode>
names its channel in params, e.g. {"kind": "strut_stuck", "start": 2, "end": 4, "channel":
"body_accel"}; drift takes "rate" (channel units per s; default: the part's rated worst bias per
second), dropout and saturated "value" (StrutFault). The node applies them to its StrutSensors.

What the ECU must do (plant_sim.hil.rig EXPECT): the monitor's verdict makes the inputs invalid,
so the supervisor's existing reaction follows (strut passive on the step, 0 V after the ramp), the
sensor flag of the channel's side is reported, and the verdict is latched until the ECU restarts
(no recovery). Its bounds are the supervisor's existing ones with the monitor's detection latency
(`detect_latency_ms`) in place of the RX timeout.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any, Protocol

from plant_sim.control.estimator import estimator_design
from plant_sim.control.sens_monitor import CHANNELS, N_BIAS, PRESSURES, thresholds
from plant_sim.dbcfile import value_table
from plant_sim.physics.params import Params, load_params, param_sets
from plant_sim.physics.sensors import (STRUT_FAULT_MODES, STRUT_SIGNALS, StrutFault, StrutFaultError,
                                       measured_noise_sd, strut_channels, strut_part)

PREFIX = "strut_"
STRUT_FAULT_KINDS = tuple(PREFIX + m for m in STRUT_FAULT_MODES)
STRUT_FAULT_KEYS = ("channel", "rate", "value")     # beside kind / start / end / duration
# the ECU_Status flag (plant_sim.bus.flags name) each channel's verdict sets: the chassis-side
# parts (body accelerometer, height sensor), the strut's lower-mount part (wheel accelerometer) and
# the chamber pressure transducers (PLANT_Actuator's)
CHANNEL_FLAG = {"body_accel": "CHS_SENSOR", "height": "CHS_SENSOR", "wheel_accel": "ACT_SENSOR",
                "pressure_a": "ACT_SENSOR", "pressure_b": "ACT_SENSOR"}
# ECU_Status's ST_SensMon: the monitor's reason, named by the DBC (NONE, and one per verdict)
SENS_MON = value_table("ECU_Status", "ST_SensMon")


class _FaultWindow(Protocol):
    kind: str
    start: float
    end: float
    params: dict


def strut_fault(kind: str, start: float, end: float, params: Mapping[str, Any], p: Params | None = None) -> StrutFault:
    """The StrutFault of one campaign window; drift's default rate is the rated worst bias per s
    of the channel in parameter set p (seed when None). StrutFaultError names a bad item."""
    if kind not in STRUT_FAULT_KINDS:
        raise StrutFaultError(f"fault kind {kind!r} is not a strut-sensor fault; valid: {', '.join(STRUT_FAULT_KINDS)}")
    bad = sorted(k for k in params if k not in STRUT_FAULT_KEYS)
    if bad:
        raise StrutFaultError(f"fault {kind} has no key {bad[0]!r}; its keys: {', '.join(STRUT_FAULT_KEYS)}")
    if "channel" not in params:
        raise StrutFaultError(f"fault {kind} needs a channel; valid: {', '.join(CHANNELS)}")
    mode = kind[len(PREFIX):]
    ch = str(params["channel"])
    rate = params.get("rate")
    if mode == "drift" and rate is None and ch in STRUT_SIGNALS:   # a bad channel: StrutFault names it
        rate = abs(getattr((p or load_params("seed")).strut_sensors, strut_part(ch) + "_bias"))
    value = params.get("value")
    return StrutFault(ch, mode, float(start), float(end), rate=float(rate or 0.0),
                      value=None if value is None else float(value))


def expected_reason(kind: str, params: Mapping[str, Any], p: Params | None = None) -> str:
    """The ST_SensMon name (the DBC's) a fault's verdict reports: its mode's, a dropout's the
    verdict its constant reading gets (stuck off the rail, saturated at it)."""
    mode = kind[len(PREFIX):]
    if mode == "dropout":
        ch = str(params["channel"])
        th = thresholds(p or load_params("seed"))["channels"][ch]
        part = {c.name: c for c in _channels(p)}[ch]
        counts = round(part.read(float(params.get("value") or 0.0))[0] / part.lsb)
        mode = "saturated" if (counts >= th["rail"] or counts <= th["rail_lo"]) else "stuck"
    names = {v: k for k, v in SENS_MON.items()}
    if mode.upper() not in names:
        raise StrutFaultError(f"ST_SensMon has no value {mode.upper()!r}; the DBC's: {', '.join(SENS_MON.values())}")
    return mode.upper()


def _channels(p: Params | None) -> tuple[Any, ...]:
    from_set = p or load_params("seed")
    return strut_channels(from_set, thresholds(from_set)["T"])


def to_strut_faults(faults: Iterable[_FaultWindow], p: Params | None = None) -> list[StrutFault]:
    """The StrutFault descriptions of a campaign's strut_* windows (others are left out)."""
    return [strut_fault(f.kind, f.start, f.end, f.params, p) for f in faults if f.kind in STRUT_FAULT_KINDS]


def bias_time_constant_s(p: Params) -> float:
    """The estimator's slowest (bias) mode: -T / ln(spectral radius of the error dynamics)."""
    d = estimator_design(p)
    return -float(d["T_s"]) / math.log(float(d["spectral_radius"]))


def drift_crossing_s(p: Params, channel: str, rate: float) -> float:
    """Prediction of the time from a drift's onset until the bias estimate crosses its limit: the
    true bias b0 + r t (b0 the rated worst, already estimated) followed by a first-order tracker of
    the estimator's bias time constant tau, b(t) = b0 + r (t - tau (1 - exp(-t / tau)))."""
    th = thresholds(p)["channels"][channel]
    b0 = abs(getattr(p.strut_sensors, channel + "_bias"))
    tau = bias_time_constant_s(p)
    lim = th["bias_limit"] if rate > 0 else -th["bias_limit"]

    def est(t: float) -> float:
        return b0 + rate * (t - tau * (1.0 - math.exp(-t / tau)))
    lo, hi = 0.0, 1.0
    while (est(hi) - lim) * math.copysign(1.0, rate) < 0.0:
        lo, hi = hi, 2.0 * hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if (est(mid) - lim) * math.copysign(1.0, rate) < 0.0 else (lo, mid)
    return hi


# the pressure sum's noise margin, in its sd: the hold counts periods beyond the limit without a
# break, and the raw sum (no filter between the parts and the check) dips back inside while its
# mean is within a few sd of the limit; 4 sd: a dip within a 1000-period hold <= 1000 Phi(-4) = 3 %
PSUM_NOISE_SD = 4.0


def pressure_drift_crossing_s(p: Params, rate: float) -> float:
    """Onset to the pressure sum staying beyond its limit: one transducer's offset ramps at rate
    (Pa/s) away from the sum's learned reference (the pair's own offsets are in it), the sum
    follows it at once (1 kHz parts), plus PSUM_NOISE_SD sd of the sum's noise (each reading's
    low-passed white noise and its LSB's quantisation). The onset after the reference's window."""
    ps = thresholds(p)["pressure_sum"]
    sd = math.sqrt(sum(measured_noise_sd(c) ** 2 for c in _channels(p) if c.name in PRESSURES))
    return (ps["limit"] + PSUM_NOISE_SD * sd) / abs(rate)


def detect_latency_ms(kind: str, channel: str, p: Params, rate: float | None = None) -> float:
    """Onset to the monitor's verdict, ms: stuck R repeats (R periods: the first stuck reading
    repeats the one before); dropout R + 1 (its first reading is a change) or, read at the rail,
    the saturation's M; saturated M; drift the prediction drift_crossing_s + the hold (accelerometers;
    the pressures: pressure_drift_crossing_s + the hold; the height sensor has no bias state)."""
    th = thresholds(p)
    c = th["channels"][channel]
    T_ms = th["T"] * 1e3
    mode = kind[len(PREFIX):]
    if mode == "stuck":
        return c["stuck_repeats"] * T_ms
    if mode == "dropout":
        return max(c["stuck_repeats"] + 1, c["sat_periods"]) * T_ms
    if mode == "saturated":
        return c["sat_periods"] * T_ms
    if channel in PRESSURES:
        r = abs(p.strut_sensors.pressure_bias) if rate is None else rate
        return 1e3 * pressure_drift_crossing_s(p, r) + th["drift_periods"] * T_ms
    if channel not in CHANNELS[:N_BIAS]:
        raise StrutFaultError(f"drift on {channel}: no bias state, not detected; drift channels: "
                              f"{', '.join((*CHANNELS[:N_BIAS], *PRESSURES))}")
    r = abs(getattr(p.strut_sensors, channel + "_bias")) if rate is None else rate
    return 1e3 * drift_crossing_s(p, channel, r) + th["drift_periods"] * T_ms


def campaign_latency_ms(kind: str) -> float:
    """The largest detect_latency_ms of a kind over every parameter set and the channels it is
    detected on (drift: the accelerometers at the default rate), the figure the campaign's bounds
    use. A pressure drift at its default rate (the rated 0.1 bar per s) takes 4 s, beyond that
    bound: a campaign drifts a pressure at a rate whose detect_latency_ms is within it."""
    chans = CHANNELS[:N_BIAS] if kind == PREFIX + "drift" else CHANNELS
    return max(detect_latency_ms(kind, ch, load_params(s)) for s in param_sets() for ch in chans)
