"""The physical ranges of parameter-set keys and road-spec fields (plant_sim/physics/ranges.toml;
the strut sensor parts keep theirs beside each part, plant_sim/params/parts/strut_sensors.toml):
one reader and one check, whose message names the value and the range."""
from __future__ import annotations

import math
import tomllib
from functools import cache

from plant_sim.paths import PHYSICAL_RANGES


@cache
def ranges(section: str) -> dict[str, tuple[float, float]]:
    """{key: (min, max)} of a section of ranges.toml ('params' keys are 'table.key')."""
    data = tomllib.loads(PHYSICAL_RANGES.read_text())[section]
    out = {}
    for key, val in data.items():
        if isinstance(val, dict):
            out.update({f"{key}.{k}": (float(v[0]), float(v[1])) for k, v in val.items()})
        else:
            out[key] = (float(val[0]), float(val[1]))
    return out


def outside(section: str, key: str, value: float) -> str | None:
    """None if `value` is finite and within key's range, else what is wrong, one line."""
    return outside_of(key, value, ranges(section)[key], PHYSICAL_RANGES.name)


def outside_of(key: str, value: float, limits: tuple[float, float], source: str) -> str | None:
    """outside() against `limits` (min, max) kept in the data file `source` (named in the line)."""
    lo, hi = limits
    if math.isfinite(value) and lo <= value <= hi:
        return None
    return f"{key} = {value!r} is outside its physical range [{lo:g}, {hi:g}] ({source})"
