"""The C code of the DBC facts cantools' generator does not emit: the fault word of ECU_Status,
the names of its value tables and the plausibility check of every frame the ECU receives.

`cantools generate_c_source` gives one struct field per ST_Flt* signal; the core keeps the flags
as one 32-bit word. This writes firmware/generated/suspension_flags.{h,c}: an `ECU_FAULT_<NAME>`
mask per flag (the order and names of plant_sim.bus.flags) and the two copies between the word
and the struct fields, so the core never names a flag position; and for each VAL_ table of
ECU_Status an initialiser of its names indexed by value (`<DB>_<SIGNAL>_NAMES`, for the ports'
logs: cantools emits the values as `_CHOICE` macros but not their names).

It also writes firmware/generated/suspension_plausibility.{h,c}: per E2E-protected message the
ECU receives, `<db>_<message>_plausible(msg_p)`, true when every signal whose DBC minimum/maximum
is narrower than its field lies within it (cantools' `*_is_in_range`). The DBC's minimum/maximum
is the plausibility table: a signal added there is checked by the core without a hand edit.

CLI:  python -m plant_sim.bus.cgen --dbc dbc/suspension.dbc --out firmware/generated
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cantools.database.can.c_source import camel_to_snake_case

from plant_sim.bus.flags import STATUS_MESSAGE, Flag, FlagError, load_flags
from plant_sim.dbcfile import load_dbc, value_table
from plant_sim.paths import DBC_PATH

BASENAME = "suspension_flags"
PLAUSIBILITY = "suspension_plausibility"
RECEIVER = "ECU"          # the node whose input validation this is
CRC_SUFFIX = "_CRC"       # an E2E-protected frame: an 8-bit *_CRC signal at bit 0 (plant_sim.bus.codec)


def _comment(text: str) -> str:
    return text.replace("*/", "* /")


def name_tables(dbc_path: Path) -> dict[str, list[str]]:
    """signal -> its VAL_ names by value 0..n-1, for every ECU_Status signal with a value table."""
    tables = {}
    for sig in load_dbc(dbc_path).get_message_by_name(STATUS_MESSAGE).signals:
        if sig.choices:
            table = value_table(STATUS_MESSAGE, sig.name, dbc_path)
            if sorted(table) != list(range(len(table))):
                raise FlagError(f"{STATUS_MESSAGE}.{sig.name}: VAL_ values {sorted(table)} are not 0..n-1")
            tables[sig.name] = [table[v] for v in range(len(table))]
    return tables


def render(flags: Sequence[Flag], tables: dict[str, list[str]], database: str,
           dbc_name: str) -> tuple[str, str]:
    """(header, source) for `database` (cantools' prefix: the DBC file's stem)."""
    struct = f"struct {database}_{camel_to_snake_case(STATUS_MESSAGE)}_t"
    setter = f"{database}_{camel_to_snake_case(STATUS_MESSAGE)}_flags_set"
    getter = f"{database}_{camel_to_snake_case(STATUS_MESSAGE)}_flags_get"
    guard = f"{BASENAME.upper()}_H"
    masks = "\n".join(f"#define ECU_FAULT_{f.name} (0x{f.mask:08X}U)  /* {f.signal} (start bit {f.start}): "
                      f"{_comment(f.comment)} */" for f in flags)
    names = "\n".join(
        f"#define {database.upper()}_{camel_to_snake_case(sig).upper()}_COUNT ({len(t)}U)\n"
        f"#define {database.upper()}_{camel_to_snake_case(sig).upper()}_NAMES "
        "{ " + ", ".join(f'"{n}"' for n in t) + " }" for sig, t in tables.items())
    head = f"""/*
 * {BASENAME}.h - GENERATED from {dbc_name} by plant_sim/bus/cgen.py. Do not edit; `make` regenerates it.
 *
 * The ECU's fault word (uint32_t): bit i is the i-th one-bit ST_Flt* signal of {STATUS_MESSAGE} in
 * start-bit order, latched from one {STATUS_MESSAGE} to the next.
 */
#ifndef {guard}
#define {guard}

#include <stdint.h>
#include "{database}.h"

{masks}

/* Names of the {STATUS_MESSAGE} value tables, indexed by value. */
{names}

/* The ST_Flt* fields of msg_p <- the bits of fault_word. */
void {setter}({struct} *msg_p, uint32_t fault_word);

/* The fault word of an unpacked {STATUS_MESSAGE}. */
uint32_t {getter}(const {struct} *msg_p);

#endif /* {guard} */
"""
    sets = "\n".join(f"    msg_p->{camel_to_snake_case(f.signal)} = ((fault_word & ECU_FAULT_{f.name}) != 0U) ? 1U : 0U;"
                     for f in flags)
    gets = "\n".join(f"    if (msg_p->{camel_to_snake_case(f.signal)} != 0U) {{\n"
                     f"        fault_word |= ECU_FAULT_{f.name};\n    }}" for f in flags)
    src = f"""/*
 * {BASENAME}.c - GENERATED from {dbc_name} by plant_sim/bus/cgen.py. Do not edit.
 */
#include "{BASENAME}.h"

void {setter}({struct} *msg_p, uint32_t fault_word)
{{
{sets}
}}

uint32_t {getter}(const {struct} *msg_p)
{{
    uint32_t fault_word = 0U;
{gets}
    return fault_word;
}}
"""
    return head, src


def _field_range(sig: Any) -> tuple[float, float]:
    """The physical range the signal's raw field can carry."""
    lo = -(1 << (sig.length - 1)) if sig.is_signed else 0
    hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
    return lo * sig.scale + sig.offset, hi * sig.scale + sig.offset


def plausibility_signals(message: Any) -> list[Any]:
    """The signals of `message` whose DBC minimum/maximum is narrower than their field."""
    out = []
    for sig in message.signals:
        lo, hi = _field_range(sig)
        tol = abs(sig.scale) * 1e-6
        if (sig.minimum is not None and sig.minimum > lo + tol) or (sig.maximum is not None and sig.maximum < hi - tol):
            out.append(sig)
    return out


def checked_messages(db: Any) -> list[Any]:
    """The E2E-protected messages the ECU receives (the rows of its RX table)."""
    return [m for m in db.messages if RECEIVER in m.receivers
            and any(s.name.endswith(CRC_SUFFIX) and s.start == 0 and s.length == 8 for s in m.signals)]


def render_plausibility(db: Any, database: str, dbc_name: str) -> tuple[str, str]:
    """(header, source) of the plausibility checks of `db` (cantools' prefix `database`)."""
    decls, defs = [], []
    for m in checked_messages(db):
        msg = f"{database}_{camel_to_snake_case(m.name)}"
        sigs = plausibility_signals(m)
        names = ", ".join(s.name for s in sigs) or "none"
        proto = f"bool {msg}_plausible(const struct {msg}_t *msg_p)"
        decls.append(f"/* {m.name}: {names} within the DBC's minimum/maximum. */\n{proto};")
        body = [f"    ok = {msg}_{camel_to_snake_case(s.name)}_is_in_range(msg_p->{camel_to_snake_case(s.name)}) && ok;"
                for s in sigs] if sigs else ["    (void)msg_p;"]
        defs.append(f"{proto}\n{{\n    bool ok = true;\n" + "\n".join(body) + "\n    return ok;\n}\n")
    guard = f"{PLAUSIBILITY.upper()}_H"
    head = f"""/*
 * {PLAUSIBILITY}.h - GENERATED from {dbc_name} by plant_sim/bus/cgen.py. Do not edit; `make` regenerates it.
 *
 * Plausibility of each frame the {RECEIVER} receives: every signal whose minimum/maximum in the DBC
 * is narrower than its field lies within it (the generated *_is_in_range on raw values).
 */
#ifndef {guard}
#define {guard}

#include <stdbool.h>
#include "{database}.h"

{chr(10).join(decls)}

#endif /* {guard} */
"""
    src = f"""/*
 * {PLAUSIBILITY}.c - GENERATED from {dbc_name} by plant_sim/bus/cgen.py. Do not edit.
 */
#include "{PLAUSIBILITY}.h"

{chr(10).join(defs)}"""
    return head, src


def write(dbc_path: Path, out_dir: Path) -> list[Path]:
    dbc_name = f"dbc/{dbc_path.name}"
    texts = {BASENAME: render(load_flags(dbc_path), name_tables(dbc_path), dbc_path.stem, dbc_name),
             PLAUSIBILITY: render_plausibility(load_dbc(dbc_path), dbc_path.stem, dbc_name)}
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for base, (head, src) in texts.items():
        for path, text in ((out_dir / f"{base}.h", head), (out_dir / f"{base}.c", src)):
            path.write_text(text)
            paths.append(path)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m plant_sim.bus.cgen", description=__doc__.splitlines()[0])
    ap.add_argument("--dbc", type=Path, default=DBC_PATH)
    ap.add_argument("--out", type=Path, required=True, help="directory for suspension_flags.{h,c} and suspension_plausibility.{h,c}")
    args = ap.parse_args(argv)
    try:
        for path in write(args.dbc, args.out):
            print(f"cgen: wrote {path}")
    except (FlagError, OSError, KeyError) as exc:
        print(f"cgen: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
