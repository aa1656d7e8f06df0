"""ECU_Status fault flags, read from the DBC: its one-bit signals `ST_Flt<Name>`.

The ECU keeps the flags as one 32-bit fault word (`ecu_fault_flags()`); flag i of that word is
the i-th `ST_Flt*` signal of ECU_Status in start-bit order, and its name is the signal name after
the prefix in upper snake case (`ST_FltCounterGap` -> `COUNTER_GAP`, mask `FLAG["COUNTER_GAP"]`).
The C side is generated from the same rule (`plant_sim.bus.cgen`, `ECU_FAULT_<NAME>` in
firmware/generated/suspension_flags.h), so no flag name or position is written anywhere else.
"""
from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any


from plant_sim.dbcfile import load_dbc
from plant_sim.paths import DBC_PATH

STATUS_MESSAGE = "ECU_Status"
FLAG_PREFIX = "ST_Flt"
WORD_BITS = 32          # the core's fault word is a uint32_t


class FlagError(ValueError):
    """The DBC's fault-flag signals do not fit the fault word, or a word does not fit them."""


@dataclass(frozen=True)
class Flag:
    name: str           # COUNTER_GAP
    signal: str         # ST_FltCounterGap
    bit: int            # position in the fault word
    start: int          # start bit of the signal in ECU_Status
    comment: str        # the DBC's description

    @property
    def mask(self) -> int:
        return 1 << self.bit


def flag_name(signal: str) -> str:
    """`ST_FltCounterGap` -> `COUNTER_GAP`."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", signal[len(FLAG_PREFIX):]).upper()


def load_flags(dbc_path: str | Path = DBC_PATH) -> tuple[Flag, ...]:
    """The fault flags of the DBC, in fault-word order; FlagError when they do not fit it."""
    msg = load_dbc(dbc_path).get_message_by_name(STATUS_MESSAGE)
    sigs = sorted((s for s in msg.signals if s.name.startswith(FLAG_PREFIX)), key=lambda s: s.start)
    if not 0 < len(sigs) <= WORD_BITS:
        raise FlagError(f"{STATUS_MESSAGE}: {len(sigs)} {FLAG_PREFIX}* signals; the fault word holds 1..{WORD_BITS}")
    bad = [s.name for s in sigs if s.length != 1 or s.is_signed or s.byte_order != "little_endian"]
    if bad:
        raise FlagError(f"{STATUS_MESSAGE}: fault flags must be unsigned one-bit Intel signals: {bad}")
    return tuple(Flag(flag_name(s.name), s.name, i, s.start, s.comment or "") for i, s in enumerate(sigs))


FLAGS = load_flags()
FLAG: dict[str, int] = {f.name: f.mask for f in FLAGS}


def word(decoded: Mapping[str, Any], flag_set: Sequence[Flag] = FLAGS) -> int:
    """The fault word of a decoded ECU_Status (its ST_Flt* signals)."""
    return sum(f.mask for f in flag_set if decoded[f.signal])


def signals(fault_word: int, flag_set: Sequence[Flag] = FLAGS) -> dict[str, int]:
    """The ST_Flt* signal values of a fault word (for encoding ECU_Status)."""
    if not 0 <= fault_word < (1 << len(flag_set)):
        raise FlagError(f"fault word {fault_word!r} outside 0..{(1 << len(flag_set)) - 1}")
    return {f.signal: (fault_word >> f.bit) & 1 for f in flag_set}

