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
from dataclasses import dataclass, fields, make_dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from plant_sim.paths import PARAMS_DIR, STRUT_SENSORS_FILE
from plant_sim.physics.ranges import outside, outside_of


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
    supply_band: float  # -, the true supply is Ps (1 +- supply_band): its regulation band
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

_TABLES: dict[str, type] = {"vehicle": Vehicle, "actuator": Actuator, "sensors": SensorParams,
                            "bypass": Bypass}
_STRUT_TABLE = "strut_sensors"   # a set's optional overrides of the parts file
_TOP_STRINGS = ("name", "description")
_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _number(where: str, key: str, value: Any,
            rule: tuple[Callable[[float], bool], str] | None = None,
            limits: tuple[tuple[float, float], str] | None = None) -> float:
    """A checked number: `rule` (default _RULES, else > 0) and `limits` ((min, max), the file
    that keeps them; default ranges.toml's)."""
    # bool is an int subclass in Python; a true/false is never a physical value.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamsError(f"{where}: key '{key}' must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ParamsError(f"{where}: key '{key}' must be finite, got {value!r}")
    check, text = rule or _RULES.get(key, (_positive, "> 0"))
    if not check(v):
        raise ParamsError(f"{where}: key '{key}' must be {text}, got {value!r}")
    bad = outside("params", key, v) if limits is None else outside_of(key, v, *limits)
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


# The sensor parts an active-suspension strut carries (plant_sim.physics.sensors.StrutSensors):
# per part the white-noise density (unit/sqrt(Hz)), the bias applied in simulation (the part's
# rated worst case), the first-order bandwidth (Hz), the range (+-, or 0..range for the pressures)
# and the quantisation step. Values, sources and physical ranges: plant_sim/params/parts/
# strut_sensors.toml, one table per part, the same parts on every set; a set's own
# [strut_sensors] overrides a value where its strut differs. The parts are the file's tables:
# a new part needs no code here.
STRUT_QUANTITIES = ("noise", "bias", "bandwidth", "range", "lsb")
_PHYSICAL = "physical"   # a part's subtable of admissible [min, max] per quantity


@dataclass(frozen=True)
class StrutParts:
    """The parts file: its channels (table order) and, per key '<channel>_<quantity>', the value
    and its physical range."""
    path: str
    channels: tuple[str, ...]
    values: dict[str, float]
    limits: dict[str, tuple[float, float]]


def _strut_rule(quantity: str) -> tuple[Callable[[float], bool], str]:
    if quantity in ("noise", "lsb"):
        return _non_negative, ">= 0"
    if quantity == "bias":
        return _any, "finite"
    return _positive, "> 0"


def _limits(where: str, key: str, raw: Any) -> tuple[float, float]:
    if not (isinstance(raw, list) and len(raw) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                    for v in raw) and raw[0] <= raw[1]):
        raise ParamsError(f"{where}: key '{key}' must be [min, max] (finite, min <= max), got {raw!r}")
    return float(raw[0]), float(raw[1])


def load_strut_parts(path: str | Path = STRUT_SENSORS_FILE) -> StrutParts:
    """The strut sensor parts (plant_sim/params/parts/strut_sensors.toml), each value checked
    against its sign rule and its physical range; ParamsError names the file and the key."""
    where = str(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ParamsError(f"{where}: no such strut sensor parts file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParamsError(f"{where}: not valid TOML: {exc}") from None
    if not data:
        raise ParamsError(f"{where}: no part (one table per part: {', '.join(STRUT_QUANTITIES)})")
    values: dict[str, float] = {}
    limits: dict[str, tuple[float, float]] = {}
    for channel, raw in data.items():
        if not (isinstance(raw, dict) and _NAME_RE.fullmatch(channel)):
            raise ParamsError(f"{where}: key '{channel}' must be a table named as an identifier")
        phys = raw.get(_PHYSICAL)
        if not isinstance(phys, dict):
            raise ParamsError(f"{where}: missing table '[{channel}.{_PHYSICAL}]'")
        for table, allowed in ((raw, (*STRUT_QUANTITIES, _PHYSICAL)), (phys, STRUT_QUANTITIES)):
            name = channel if table is raw else f"{channel}.{_PHYSICAL}"
            for key in table:
                if key not in allowed:
                    raise ParamsError(f"{where}: unknown key '{name}.{key}'")
            for key in STRUT_QUANTITIES:
                if key not in table:
                    raise ParamsError(f"{where}: missing key '{name}.{key}'")
        for q in STRUT_QUANTITIES:
            key = f"{channel}_{q}"
            limits[key] = _limits(where, f"{channel}.{_PHYSICAL}.{q}", phys[q])
            values[key] = _number(where, f"strut_sensors.{key}", raw[q], _strut_rule(q),
                                  (limits[key], Path(path).name))
    return StrutParts(where, tuple(data), values, limits)


_STRUT_PARTS = load_strut_parts()
STRUT_CHANNELS = _STRUT_PARTS.channels

if TYPE_CHECKING:
    class StrutSensorParams:
        """The type checker's view of the dataclass made below: a float per part and quantity."""

        def __getattr__(self, name: str) -> float: ...
else:
    # A frozen dataclass, one float field '<channel>_<quantity>' per part and quantity (the
    # parts file's order): params.strut_sensors.body_accel_lsb, dataclasses.replace(...) work as on
    # a hand-written one, and a new part is a new table in the parts file.
    StrutSensorParams = make_dataclass(
        "StrutSensorParams", [(f"{c}_{q}", float) for c in STRUT_CHANNELS for q in STRUT_QUANTITIES],
        frozen=True)
    StrutSensorParams.__module__ = __name__   # pickled by name (the evaluation's workers, store)


def _strut_sensors(where: str, overrides: Any) -> StrutSensorParams:
    """The parts file's values, with a set's [strut_sensors] overrides (each checked as there)."""
    if not isinstance(overrides, dict):
        raise ParamsError(f"{where}: key '{_STRUT_TABLE}' must be a table")
    values = dict(_STRUT_PARTS.values)
    for key, raw in overrides.items():
        if key not in values:
            raise ParamsError(f"{where}: unknown key '{_STRUT_TABLE}.{key}' (parts: "
                              f"{', '.join(STRUT_CHANNELS)}; quantities: {', '.join(STRUT_QUANTITIES)})")
        values[key] = _number(where, f"{_STRUT_TABLE}.{key}", raw,
                              _strut_rule(key.rsplit("_", 1)[1]),
                              (_STRUT_PARTS.limits[key], STRUT_SENSORS_FILE.name))
    return StrutSensorParams(**values)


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
        if key not in _TABLES and key not in _TOP_STRINGS and key != _STRUT_TABLE:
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
    strut = _strut_sensors(where, data.get(_STRUT_TABLE, {}))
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
