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
