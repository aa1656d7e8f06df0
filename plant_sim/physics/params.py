"""Parameter sets: TOML files in plant_sim/params/ loaded into frozen dataclasses.

A file is refused (ParamsError naming the key) when a table or key is missing or unknown, a value
is not a finite number, or a physical quantity is out of its admissible sign or its physical range
(plant_sim/physics/ranges.toml, named with the range in the message). Nothing is defaulted:
every number the plant uses comes from the file.
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Callable

from plant_sim.paths import PARAMS_DIR
from plant_sim.physics.ranges import outside


class ParamsError(ValueError):
    """A parameter file is malformed; the message names the file and the offending key."""


@dataclass(frozen=True)
class Vehicle:
    ms: float  # kg, sprung mass
    mu: float  # kg, unsprung mass
    bs: float  # N s/m, suspension damping
    bt: float  # N s/m, tyre damping
    ks: float  # N/m, suspension stiffness
    kt: float  # N/m, tyre stiffness
    g: float  # m/s^2, gravity (static tyre load, wheel lift-off)


@dataclass(frozen=True)
class Actuator:
    Ps: float  # Pa, supply pressure
    P0: float  # Pa, operating load pressure (linearisation point, orifice coefficient kv)
    beta: float  # Pa, bulk modulus
    leakage: float  # m^5/(N s), internal leakage coefficient L
    kc: float  # m^5/(N s), linearised orifice flow-pressure coefficient (design model only)
    kq: float  # m^2/s, linearised orifice flow gain
    Ap: float  # m^2, piston area
    V: float  # m^3, total chamber volume (compressibility V/(4 beta))
    ka: float  # mA/V, servo amplifier gain
    ksv: float  # m/mA, valve gain
    kas: float  # -, piston displacement ratio
    v_max: float  # V, valve-voltage saturation
    stroke: float  # m, end-stop at |zs - zu| = stroke (from static equilibrium)
    k_stop: float  # N/m, end-stop contact stiffness
    p_relief: float  # Pa, cross-port relief setting: |Pl| <= p_relief < Ps


@dataclass(frozen=True)
class Bypass:
    """Normally-open bypass valve between the chambers: the strut's passive path."""
    flow_coefficient: float  # m^5/(N s), laminar flow per load pressure of the fully open valve
    open_time: float  # s, full travel closed -> open (de-energised: spring return)
    close_time: float  # s, full travel open -> closed (energised: solenoid pull-in)


@dataclass(frozen=True)
class SensorParams:
    noise_susp_defl: float  # m, std dev per sample
    noise_body_vel: float  # m/s
    noise_tire_defl: float  # m
    noise_wheel_vel: float  # m/s
    noise_force: float  # N
    bias_susp_defl: float  # m
    bias_body_vel: float  # m/s
    bias_tire_defl: float  # m
    bias_wheel_vel: float  # m/s
    bias_force: float  # N


# The sensor parts an active-suspension strut carries (plant_sim.physics.sensors.StrutSensors):
# per channel the white-noise density (unit/sqrt(Hz)), the bias applied in simulation (the part's
# rated worst case), the first-order bandwidth (Hz), the range (+-, or 0..range for the pressures)
# and the quantisation step. Values and sources: the [strut_sensors] table of each parameter file.
STRUT_CHANNELS = ("body_accel", "wheel_accel", "height", "pressure")
STRUT_QUANTITIES = ("noise", "bias", "bandwidth", "range", "lsb")


@dataclass(frozen=True)
class StrutSensorParams:
    body_accel_noise: float  # m/s^2/sqrt(Hz), body (sprung-mass) accelerometer
    body_accel_bias: float  # m/s^2
    body_accel_bandwidth: float  # Hz
    body_accel_range: float  # m/s^2, +-
    body_accel_lsb: float  # m/s^2
    wheel_accel_noise: float  # m/s^2/sqrt(Hz), wheel (unsprung) accelerometer
    wheel_accel_bias: float  # m/s^2
    wheel_accel_bandwidth: float  # Hz
    wheel_accel_range: float  # m/s^2, +-
    wheel_accel_lsb: float  # m/s^2
    height_noise: float  # m/sqrt(Hz), suspension height (travel) sensor, x1 = zs - zu
    height_bias: float  # m
    height_bandwidth: float  # Hz
    height_range: float  # m, +-
    height_lsb: float  # m
    pressure_noise: float  # Pa/sqrt(Hz), each chamber's pressure transducer
    pressure_bias: float  # Pa, chamber A; chamber B gets -bias (worst case for the difference)
    pressure_bandwidth: float  # Hz
    pressure_range: float  # Pa, 0..range (gauge)
    pressure_lsb: float  # Pa


@dataclass(frozen=True)
class Params:
    name: str
    description: str
    vehicle: Vehicle
    actuator: Actuator
    sensors: SensorParams
    path: str
    bypass: Bypass
    strut_sensors: StrutSensorParams


# Admissible ranges. Keys not listed here must be > 0.
def _positive(v: float) -> bool:
    return v > 0.0


def _non_negative(v: float) -> bool:
    return v >= 0.0


def _any(v: float) -> bool:
    return True


_RULES: dict[str, tuple[Callable[[float], bool], str]] = {
    "actuator.leakage": (_non_negative, ">= 0"),
    "actuator.kc": (_non_negative, ">= 0"),
    "actuator.P0": (_non_negative, ">= 0"),
}
for _f in fields(SensorParams):
    _RULES["sensors." + _f.name] = (
        (_non_negative, ">= 0") if _f.name.startswith("noise_") else (_any, "finite")
    )

for _f in fields(StrutSensorParams):
    if _f.name.endswith(("_noise", "_lsb")):
        _RULES["strut_sensors." + _f.name] = (_non_negative, ">= 0")
    elif _f.name.endswith("_bias"):
        _RULES["strut_sensors." + _f.name] = (_any, "finite")

_TABLES: dict[str, type] = {"vehicle": Vehicle, "actuator": Actuator, "sensors": SensorParams,
                            "bypass": Bypass, "strut_sensors": StrutSensorParams}
_TOP_STRINGS = ("name", "description")
_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _number(where: str, key: str, value: Any) -> float:
    # bool is an int subclass in Python; a true/false is never a physical value.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamsError(f"{where}: key '{key}' must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ParamsError(f"{where}: key '{key}' must be finite, got {value!r}")
    check, text = _RULES.get(key, (_positive, "> 0"))
    if not check(v):
        raise ParamsError(f"{where}: key '{key}' must be {text}, got {value!r}")
    bad = outside("params", key, v)
    if bad:
        raise ParamsError(f"{where}: key {bad}")
    return v


def _table(where: str, data: dict[str, Any], table: str, cls: type) -> Any:
    if table not in data:
        raise ParamsError(f"{where}: missing table '[{table}]'")
    raw = data[table]
    if not isinstance(raw, dict):
        raise ParamsError(f"{where}: key '{table}' must be a table")
    names = [f.name for f in fields(cls)]
    for key in raw:
        if key not in names:
            raise ParamsError(f"{where}: unknown key '{table}.{key}'")
    values = {}
    for key in names:
        if key not in raw:
            raise ParamsError(f"{where}: missing key '{table}.{key}'")
        values[key] = _number(where, f"{table}.{key}", raw[key])
    return cls(**values)


def param_sets() -> list[str]:
    """The names of the parameter sets shipped in plant_sim/params (the valid PARAMS=)."""
    return sorted(p.stem for p in PARAMS_DIR.glob("*.toml"))


def resolve(name_or_path: str | Path) -> Path:
    """A bare name ('seed') means plant_sim/params/<name>.toml; anything else is a path."""
    p = Path(name_or_path)
    if p.suffix == "" and p.parent == Path("."):
        p = PARAMS_DIR / f"{p.name}.toml"
    return p


def load_params(name_or_path: str | Path = "seed") -> Params:
    path = resolve(name_or_path)
    where = str(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        if path.parent == PARAMS_DIR:
            raise ParamsError(f"no parameter set {Path(name_or_path).name!r}; valid: "
                              f"{', '.join(param_sets())}") from None
        raise ParamsError(f"{where}: no such parameter file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParamsError(f"{where}: not valid TOML: {exc}") from None
    for key in data:
        if key not in _TABLES and key not in _TOP_STRINGS:
            raise ParamsError(f"{where}: unknown key '{key}'")
    strings = {}
    for key in _TOP_STRINGS:
        if key not in data:
            raise ParamsError(f"{where}: missing key '{key}'")
        if not isinstance(data[key], str):
            raise ParamsError(f"{where}: key '{key}' must be a string")
        strings[key] = data[key]
    # both strings reach generated C (ctl_config.h comments) and file names: nothing that can end a
    # comment or a line there
    if not _NAME_RE.fullmatch(strings["name"]):
        raise ParamsError(f"{where}: key 'name' must be an identifier ([A-Za-z_][A-Za-z0-9_]*), "
                          f"got {strings['name']!r}")
    if not strings["description"].isprintable() or "*/" in strings["description"]:
        raise ParamsError(f"{where}: key 'description' must be one printable line without '*/', "
                          f"got {strings['description']!r}")
    vehicle = _table(where, data, "vehicle", Vehicle)
    actuator = _table(where, data, "actuator", Actuator)
    sensors = _table(where, data, "sensors", SensorParams)
    bypass = _table(where, data, "bypass", Bypass)
    strut = _table(where, data, "strut_sensors", StrutSensorParams)
    # Cross-key physics: the orifice needs Ps > P0 (kv = kq/sqrt(Ps-P0)); the relief valve keeps
    # |Pl| strictly inside the supply pressure so the orifice root never changes sign.
    if not actuator.P0 < actuator.Ps:
        raise ParamsError(f"{where}: key 'actuator.P0' must be < actuator.Ps")
    if not actuator.p_relief < actuator.Ps:
        raise ParamsError(f"{where}: key 'actuator.p_relief' must be < actuator.Ps")
    return Params(
        name=strings["name"],
        description=strings["description"],
        vehicle=vehicle,
        actuator=actuator,
        sensors=sensors,
        path=where,
        bypass=bypass,
        strut_sensors=strut,
    )
