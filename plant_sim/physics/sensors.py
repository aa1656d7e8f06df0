"""Sensor models.

`StrutSensors`: the sensors a car's strut has (body and wheel accelerometers, height sensor, two
chamber pressure transducers): what the plant puts on the bus (PLANT_Chassis, PLANT_Actuator of
dbc/suspension.dbc, which names the channel each signal carries, `SensorChannel`). Each part's
LSB is its DBC signal's scale and its rail fits the signal's field: checked at construction
(`StrutBusError`), so the plant never reads more resolution or range than the bus carries.

`Sensors`: full-state "sensors" (true value + bias + white Gaussian noise, saturated to an int16 of
the core's state counts, plant_sim/control/tuning/state_counts.toml, and quantised to them) for the
offline full-state comparison runs only: no car measures x2..x4, and no frame carries them. A
value beyond the field is clipped to it, counted in `Sensors.saturation_counts` and reported with
a warning (once per signal, then counted only): nothing is lost silently.

Noise: every part draws from its own stream (`PartNoise`), keyed by the run's seed and the part's
name, never by its position: a part added to the set leaves every other part's samples as they were.
"""
from __future__ import annotations

import hashlib
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import cantools
import numpy as np

from plant_sim.physics.params import Params, SensorParams

from plant_sim.datafile import load_toml
from plant_sim.dbcfile import load_dbc, sensor_signals
from plant_sim.paths import DBC_PATH, TUNING_DIR

STATE_COUNTS_FILE = TUNING_DIR / "state_counts.toml"
# The full-state channels: (parameter suffix in [sensors], key of state_counts.toml)
CHANNELS: tuple[tuple[str, str], ...] = (
    ("susp_defl", "x1"),  # x1 = zs - zu
    ("body_vel", "x2"),  # x2 = zs'
    ("tire_defl", "x3"),  # x3 = zu - zr
    ("wheel_vel", "x4"),  # x4 = zu'
    ("force", "force"),  # fa = Ap Pl
)
COUNT_BITS = 16          # the core holds each state count in an int16


class StateCountsError(ValueError):
    """state_counts.toml is unusable (names the key)."""


def state_counts(path: str | Path = STATE_COUNTS_FILE) -> dict[str, float]:
    """{x1, x2, x3, x4, force}: one count of each in SI (state_counts.toml)."""
    def build(d: dict) -> dict[str, float]:
        c = d["counts"]
        out = {k: float(c[k]) for _, k in CHANNELS}
        bad = [k for k, v in out.items() if not (math.isfinite(v) and v > 0)]
        if bad:
            raise StateCountsError(f"{path}: [counts] {bad[0]} must be > 0, got {out[bad[0]]!r}")
        if out["x4"] != 2.0 * out["x2"]:
            raise StateCountsError(f"{path}: the core's vrel = x2c - 2 x4c needs x4 = 2 x x2, got "
                                   f"{out['x4']} and {out['x2']}")
        return out
    return load_toml(Path(path), build, StateCountsError)


class Measured(Protocol):
    """What the sensors read of a plant (plant_sim.physics.plant.Plant; tests pass stand-ins)."""

    @property
    def state(self) -> tuple[float, float, float, float]: ...

    @property
    def force(self) -> float: ...


class StrutMeasured(Measured, Protocol):
    """What the strut's sensors read besides: both accelerations and the load pressure."""

    @property
    def sprung_accel(self) -> float: ...

    @property
    def unsprung_accel(self) -> float: ...

    @property
    def p_load(self) -> float: ...


class SensorRangeWarning(UserWarning):
    """A measurement was clipped to its CAN signal's field (the sensor rail)."""


@dataclass(frozen=True)
class Measurement:
    x: np.ndarray  # [zs-zu, zs', zu-zr, zu'], quantised, SI
    force: float  # N, quantised


@dataclass(frozen=True)
class SignalFormat:
    """Scale and raw-integer range (the field) of one DBC signal."""
    name: str
    scale: float
    offset: float
    raw_min: int
    raw_max: int

    @property
    def minimum(self) -> float:
        return self.raw_min * self.scale + self.offset

    @property
    def maximum(self) -> float:
        return self.raw_max * self.scale + self.offset

    def quantise(self, value: float) -> tuple[float, bool]:
        """(value on the signal's grid, clipped?)."""
        raw = round((value - self.offset) / self.scale)
        clipped = False
        if raw > self.raw_max:
            raw, clipped = self.raw_max, True
        elif raw < self.raw_min:
            raw, clipped = self.raw_min, True
        return raw * self.scale + self.offset, clipped


def signal_format(db: cantools.database.can.Database, message: str, signal: str) -> SignalFormat:
    sig = db.get_message_by_name(message).get_signal_by_name(signal)
    # Raw range: the signal's field (length, signedness); its minimum/maximum is plausibility.
    bits_lo = -(1 << (sig.length - 1)) if sig.is_signed else 0
    bits_hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
    return SignalFormat(signal, float(sig.scale), float(sig.offset), bits_lo, bits_hi)


def count_formats(path: str | Path = STATE_COUNTS_FILE) -> list[SignalFormat]:
    """The full-state channels' formats: the core's counts, int16 fields."""
    c = state_counts(path)
    half = 1 << (COUNT_BITS - 1)
    return [SignalFormat(key, c[k], 0.0, -half, half - 1) for key, k in CHANNELS]


def part_stream(seed: int, name: str) -> np.random.Generator:
    """The white-noise generator of the part `name` in the run `seed`: the run's seed as entropy, the
    name's SHA-256 as the spawn key (a stable key: Python's hash() is salted per process)."""
    digest = hashlib.sha256(name.encode()).digest()
    key = tuple(int.from_bytes(digest[i:i + 4], "little") for i in range(0, len(digest), 4))
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


class PartNoise:
    """Standard normal samples, one stream per named part (`part_stream`): `.next()` gives one
    sample of each part, in `names` order. Drawn NOISE_BLOCK samples a part at a time (one numpy
    call instead of one per sample: the HIL node measures every 1 ms, ~50x slower under the TCG
    microVM); a Generator fills sequentially, so the values are those of one draw per sample."""

    NOISE_BLOCK = 1000   # samples of noise drawn per part and numpy call

    def __init__(self, seed: int, names: Sequence[str]) -> None:
        self._rngs = [part_stream(seed, n) for n in names]
        self._rows: list[list[float]] = []
        self._pos = 0

    def next(self) -> list[float]:
        if self._pos == len(self._rows):
            self._rows = np.column_stack([g.standard_normal(self.NOISE_BLOCK) for g in self._rngs]).tolist()
            self._pos = 0
        row = self._rows[self._pos]
        self._pos += 1
        return row


class Sensors:
    """`Sensors(params.sensors, seed)`; `.measure(plant) -> Measurement`."""

    def __init__(self, params: SensorParams, seed: int = 0) -> None:
        self.params = params
        self.formats = count_formats()
        self._noise = [getattr(params, "noise_" + key) for key, _ in CHANNELS]
        self._bias = [getattr(params, "bias_" + key) for key, _ in CHANNELS]
        self._noise_draws = PartNoise(seed, [key for key, _ in CHANNELS])
        self.saturation_counts: dict[str, int] = {f.name: 0 for f in self.formats}
        # per channel: (bias, noise sd, offset, scale, raw_min, raw_max) for measure_values
        self._chan = tuple((b, sd, f.offset, f.scale, f.raw_min, f.raw_max)
                           for b, sd, f in zip(self._bias, self._noise, self.formats))

    def quantise(self, values: list[float]) -> list[float]:
        """Saturate + quantise five values (x1..x4, force) to their signals, counting clips."""
        out = []
        for fmt, v in zip(self.formats, values):
            qv, clipped = fmt.quantise(v)
            if clipped:
                if self.saturation_counts[fmt.name] == 0:
                    warnings.warn(
                        f"{fmt.name}: {v:.6g} outside the signal range "
                        f"[{fmt.minimum:g}, {fmt.maximum:g}], clipped (further clips only counted)",
                        SensorRangeWarning, stacklevel=3)
                self.saturation_counts[fmt.name] += 1
            out.append(qv)
        return out

    def measure(self, plant: Measured) -> Measurement:
        q = self.measure_values(plant)
        return Measurement(x=np.array(q[:4]), force=q[4])

    def measure_values(self, plant: Measured) -> list[float]:
        """measure() as five floats [x1, x2, x3, x4, force] (same values, no array: the HIL node's
        per-step path). Clips are counted and warned about as in quantise()."""
        x1, x2, x3, x4 = plant.state
        noise = self._noise_draws.next()
        out = []
        for t, n, (b, sd, off, sc, lo, hi) in zip((x1, x2, x3, x4, plant.force), noise, self._chan):
            v = t + b + sd * n
            raw = round((v - off) / sc)        # SignalFormat.quantise, inlined
            if raw > hi or raw < lo:
                return self._measure_clipped(x1, x2, x3, x4, plant.force, noise)
            out.append(raw * sc + off)
        return out

    def _measure_clipped(self, x1: float, x2: float, x3: float, x4: float, force: float,
                         noise: Sequence[float]) -> list[float]:
        raw = [t + b + s * n for t, b, s, n in zip((x1, x2, x3, x4, force), self._bias,
                                                   self._noise, noise)]
        return self.quantise(raw)


# --------------------------------------------------------------------------------------------
# The strut's own sensors: what an active-suspension ECU really measures
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StrutMeasurement:
    """One sample of the strut's sensors, SI, as the ECU reads them (after range and LSB)."""
    body_accel: float  # m/s^2, zs'' (+ bias, noise, lag)
    wheel_accel: float  # m/s^2, zu''
    travel: float  # m, x1 = zs - zu (height sensor)
    force: float  # N, Ap (pA - pB) from the two chamber pressure transducers
    pressure_a: float = 0.0  # Pa, chamber A's reading (the fixed-point estimator's input)
    pressure_b: float = 0.0  # Pa, chamber B's

    @property
    def y(self) -> tuple[float, float, float]:
        """The estimator's measurement vector [zs'', zu'', x1]."""
        return (self.body_accel, self.wheel_accel, self.travel)

    @property
    def readings(self) -> tuple[float, ...]:
        """The readings in STRUT_SIGNALS order (what the sensor frames carry)."""
        return (self.body_accel, self.wheel_accel, self.travel, self.pressure_a, self.pressure_b)


@dataclass(frozen=True)
class StrutChannel:
    """One sensor part: bias, white-noise sd per sample, first-order low-pass pole, rail, LSB."""
    name: str
    bias: float
    sd: float
    pole: float  # exp(-2 pi bandwidth T)
    lo: float
    hi: float
    lsb: float

    def read(self, filtered: float) -> tuple[float, bool]:
        """(the quantised, rail-clipped reading of the filtered signal, clipped?)."""
        v = min(max(filtered, self.lo), self.hi)
        q = round(v / self.lsb) * self.lsb if self.lsb > 0.0 else v
        return q, v != filtered


STRUT_SIGNALS = ("body_accel", "wheel_accel", "height", "pressure_a", "pressure_b")


def strut_part(channel: str) -> str:
    """The part a channel reads (its key prefix in params.strut_sensors): both chamber pressures
    are read by the same transducer type."""
    return "pressure" if channel.startswith("pressure") else channel


def strut_channels(params: Params, T: float) -> tuple[StrutChannel, ...]:
    """The parts of `params.strut_sensors`, one per STRUT_SIGNALS channel, at sample period T
    (pressure B: bias of the opposite sign, the worst case for the difference)."""
    s = params.strut_sensors
    out = []
    for name in STRUT_SIGNALS:
        key = strut_part(name)
        bias = getattr(s, key + "_bias") * (-1.0 if name == "pressure_b" else 1.0)
        rng = getattr(s, key + "_range")
        lo = 0.0 if key == "pressure" else -rng
        out.append(StrutChannel(name, bias, getattr(s, key + "_noise") / math.sqrt(2.0 * T),
                                math.exp(-2.0 * math.pi * getattr(s, key + "_bandwidth") * T),
                                lo, rng, getattr(s, key + "_lsb")))
    return tuple(out)


def delagged_noise_sd(ch: StrutChannel) -> float:
    """sd of (reading(k) - p reading(k-1)) / (1 - p), the reading with its low-pass inverted:
    the white noise itself plus the LSB's error, amplified by the inversion."""
    p = ch.pole
    return math.sqrt(ch.sd ** 2 + ch.lsb ** 2 / 12.0 * (1.0 + p * p) / (1.0 - p) ** 2)


def measured_noise_sd(ch: StrutChannel) -> float:
    """sd of a channel's reading about the lagged true value: the white noise through the
    first-order low-pass ((1-p)/(1+p) of its variance) plus the LSB's uniform error."""
    p = ch.pole
    return math.sqrt(ch.sd ** 2 * (1.0 - p) / (1.0 + p) + ch.lsb ** 2 / 12.0)


class StrutBusError(ValueError):
    """The DBC's sensor signals do not match the strut's parts (a channel without its signal, an
    LSB other than the signal's scale, a rail beyond its field)."""


def strut_bus(channels: Sequence[StrutChannel], dbc_path: str | Path = DBC_PATH) -> dict[str, SignalFormat]:
    """{channel name: its DBC signal's format}, each checked against its part: the scale is the
    part's LSB (the reading goes on the bus in the part's counts) and the rail's counts fit the
    field. Raises StrutBusError naming the channel."""
    db = load_dbc(dbc_path)
    on_bus = {ch: (msg, sig) for msg, sig, ch in sensor_signals(dbc_path)}
    names = [c.name for c in channels]
    if sorted(on_bus) != sorted(names):
        raise StrutBusError(f"{dbc_path}: SensorChannel signals {sorted(on_bus)} != the strut's "
                            f"channels {sorted(names)}")
    out = {}
    for c in channels:
        f = signal_format(db, *on_bus[c.name])
        if not math.isclose(f.scale, c.lsb, rel_tol=1e-9) or f.offset != 0.0:
            raise StrutBusError(f"{f.name}: scale {f.scale:g} (offset {f.offset:g}) is not the "
                                f"{c.name} part's LSB {c.lsb:g}")
        if round(c.lo / c.lsb) < f.raw_min or round(c.hi / c.lsb) > f.raw_max:
            raise StrutBusError(f"{f.name}: the {c.name} part's range [{c.lo:g}, {c.hi:g}] does not "
                                f"fit the field [{f.minimum:g}, {f.maximum:g}]")
        out[c.name] = f
    return out


# Faults of a strut sensor part (the HIL campaign's sensor faults, issue 17), as data: what the
# ECU then reads on that channel from the onset on.
#   stuck      the reading frozen at the last one before the onset (an output register that
#              stops updating, a frozen proof mass)
#   drift      the part's offset ramps at `rate` (channel units per s) from the onset: a bias
#              beyond its rating (a cracked mount, a failing reference)
#   dropout    the part lost: the ECU reads a constant `value` (SI; default 0 = the all-zero
#              word of a digital part whose data line is pulled low; an open analog input
#              pulled to 0 V reads the low rail instead: value = the channel's -range)
#   saturated  the reading at the rail of the part's range (`value` > 0: the high rail, < 0 the
#              low one; default high)
STRUT_FAULT_MODES = ("stuck", "drift", "dropout", "saturated")


class StrutFaultError(ValueError):
    """A strut-sensor fault description names an unknown channel or mode or a bad value."""


@dataclass(frozen=True)
class StrutFault:
    """One fault of one strut sensor channel (STRUT_SIGNALS) from `onset` s on (to `end` s,
    default for the rest of the drive)."""
    channel: str
    mode: str
    onset: float
    end: float = math.inf
    rate: float = 0.0          # drift: channel units per s
    value: float | None = None   # dropout: the reading; saturated: its sign picks the rail

    def __post_init__(self) -> None:
        if self.channel not in STRUT_SIGNALS:
            raise StrutFaultError(f"strut fault channel {self.channel!r}; valid: {', '.join(STRUT_SIGNALS)}")
        if self.mode not in STRUT_FAULT_MODES:
            raise StrutFaultError(f"strut fault mode {self.mode!r}; valid: {', '.join(STRUT_FAULT_MODES)}")
        if not (math.isfinite(self.onset) and self.onset >= 0.0 and self.end > self.onset):
            raise StrutFaultError(f"strut fault {self.mode} on {self.channel}: needs 0 <= onset < end, "
                                  f"got {self.onset!r}..{self.end!r}")
        if self.mode == "drift" and not (math.isfinite(self.rate) and self.rate != 0.0):
            raise StrutFaultError(f"strut fault drift on {self.channel}: rate must be finite and "
                                  f"non-zero, got {self.rate!r}")

    def active(self, t: float) -> bool:
        return self.onset <= t < self.end


class StrutSensors:
    """`StrutSensors(params, seed, T, faults=())`; `.measure(plant) -> StrutMeasurement`. The true
    values are the plant's (plant.sprung_accel, plant.unsprung_accel, x1, Pl); the chamber
    pressures of a symmetric servo valve are pA,B = (Ps +- Pl)/2. Each low-pass starts at its
    first input. The parts are checked against their DBC signals (strut_bus). `faults`:
    StrutFault descriptions, applied by the sample's time k T (the first measure() is k = 0); the
    noise drawn is the same with or without them, and each channel's part has its own stream
    (PartNoise, keyed by the channel's name)."""

    def __init__(self, params: Params, seed: int = 0, T: float = 1e-3,
                 dbc_path: str | Path = DBC_PATH, faults: Sequence[StrutFault] = ()) -> None:
        self.channels = strut_channels(params, T)
        strut_bus(self.channels, dbc_path)
        self._Ap = params.actuator.Ap
        self._Ps = params.actuator.Ps
        self._T = T
        self._noise_draws = PartNoise(seed, [c.name for c in self.channels])
        self._state: list[float] | None = None
        self._chan = tuple((c.pole, 1.0 - c.pole, c.bias, c.sd, c.lo, c.hi, c.lsb) for c in self.channels)
        self._faults = tuple(faults)
        self._k = 0
        self._last: list[float] = [0.0] * len(self.channels)   # the previous readings (stuck)
        self.saturation_counts: dict[str, int] = {c.name: 0 for c in self.channels}

    def measure(self, plant: StrutMeasured) -> StrutMeasurement:
        out = self.measure_values(plant)
        return StrutMeasurement(out[0], out[1], out[2], self.force(out), *out[3:])   # the rest: STRUT_SIGNALS[3:]

    def force(self, readings: Sequence[float]) -> float:
        """Ap (pA - pB) of a measure_values() reading, N."""
        return self._Ap * (readings[3] - readings[4])

    def measure_values(self, plant: StrutMeasured) -> list[float]:
        """The five readings [body accel, wheel accel, travel, pressure A, pressure B] (SI, on each
        part's LSB grid: STRUT_SIGNALS order), as measure() gives them without the dataclass (the
        HIL node's per-step path)."""
        P = plant.p_load
        t_s = self._k * self._T
        self._k += 1
        true = [plant.sprung_accel, plant.unsprung_accel, plant.state[0],
                0.5 * (self._Ps + P), 0.5 * (self._Ps - P)]
        active = [flt for flt in self._faults if flt.active(t_s)] if self._faults else []
        for flt in active:
            if flt.mode == "drift":     # the part's offset, before its low-pass
                true[STRUT_SIGNALS.index(flt.channel)] += flt.rate * (t_s - flt.onset)
        noise = self._noise_draws.next()
        if self._state is None:
            self._state = [t + ch[2] for t, ch in zip(true, self._chan)]
        st = self._state
        out = []
        for i, (t, w, (pole, gain, bias, sd, lo, hi, lsb)) in enumerate(zip(true, noise, self._chan)):
            f = pole * st[i] + gain * (t + bias + sd * w)
            st[i] = f
            v = lo if f < lo else (hi if f > hi else f)
            if v != f:
                self._clipped(i, f)
            out.append(round(v / lsb) * lsb if lsb > 0.0 else v)
        for flt in active:
            i = STRUT_SIGNALS.index(flt.channel)
            c = self.channels[i]
            if flt.mode == "stuck":
                out[i] = self._last[i]
            elif flt.mode == "dropout":
                out[i] = c.read(0.0 if flt.value is None else flt.value)[0]
            elif flt.mode == "saturated":
                out[i] = c.read(c.lo if (flt.value is not None and flt.value < 0.0) else c.hi)[0]
        if self._faults:   # the previous readings, for a stuck part (a copy: `out` is the caller's)
            self._last = list(out)
        return out

    def _clipped(self, i: int, value: float) -> None:
        c = self.channels[i]
        if self.saturation_counts[c.name] == 0:
            warnings.warn(f"{c.name}: {value:.6g} outside the part's range "
                          f"[{c.lo:g}, {c.hi:g}], clipped (further clips only counted)",
                          SensorRangeWarning, stacklevel=3)
        self.saturation_counts[c.name] += 1
