"""The DBC as cantools' CAN database: the one loader every module uses (typed, and read once per
file version, not once per user)."""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import cantools
from cantools.database.can import Database

from plant_sim.paths import DBC_PATH


class DbcError(ValueError):
    """The file is not a CAN database (names the file)."""


@lru_cache(maxsize=8)
def _load(path: str, mtime_ns: int) -> Database:
    db = cantools.database.load_file(path)
    if not isinstance(db, Database):
        raise DbcError(f"{path}: not a CAN database (cantools read {type(db).__name__})")
    return db


def load_dbc(path: str | Path = DBC_PATH) -> Database:
    """cantools' database of the DBC at `path` (default: the project's bus contract)."""
    p = Path(path).resolve()
    return _load(str(p), p.stat().st_mtime_ns)


def value_table(message: str, signal: str, path: str | Path = DBC_PATH) -> dict[int, str]:
    """The DBC's VAL_ table of `signal` in `message`, e.g. ST_State: value -> state name."""
    choices = load_dbc(path).get_message_by_name(message).get_signal_by_name(signal).choices
    if not choices:
        raise DbcError(f"{path}: {message}.{signal} has no VAL_ table")
    return {int(k): str(v) for k, v in choices.items()}


SENSOR_ATTRIBUTE = "SensorChannel"   # signal attribute: the plant sensor channel the signal carries


def sensor_signals(path: str | Path = DBC_PATH) -> list[tuple[str, str, str]]:
    """(message, signal, channel) of every signal with a SensorChannel attribute, in DBC order:
    the bus's owner of which signal carries which sensor part (plant_sim.physics.sensors names
    the channels)."""
    out = []
    for m in load_dbc(path).messages:
        for s in m.signals:
            attr = s.dbc.attributes.get(SENSOR_ATTRIBUTE) if s.dbc is not None else None
            if attr is not None and attr.value:
                out.append((m.name, s.name, str(attr.value)))
    return out
